"""Belief-rollout throughput: straightforward dense loop vs batched numpy vs the compiled kernel.

Run from the repository root::

    python benchmarks/bench_rollout.py              # the issue-10 table (about a minute)
    python benchmarks/bench_rollout.py --quick      # tiny sizes, seconds (run by the test suite)
    python benchmarks/bench_rollout.py --repeats 5 --threads 2
    python benchmarks/bench_rollout.py --against main   # + the kernel of a git revision, ratio
    python benchmarks/bench_rollout.py --against main --kernels-only --repeats 9   # that alone

What is timed: :func:`activeslam.rollout.simulate.simulate` of K plans over T steps in the
noise-free (planning) mode -- true/estimated trajectory, sightings on the truth, one predict and
every visible sighting's update per step, and the accumulated costs -- for

* **(a) dense loop**: a straightforward per-sample EKF written with plain numpy on dense ``n x n``
  matrices (``F P F^T + Q``, ``K = P H^T S^-1``, ``P - K H P``), one sample after the other, with
  the index arrays and noise matrices built once outside the loop (no needless overhead). Timed
  on a few of the K samples and scaled; its final covariance is checked against the kernel's.
* **(b) batched numpy**: ``simulate(..., backend="numpy")``, the reference path (the structured
  :mod:`activeslam.estimators.ekf` over all K samples at once);
* **(c) kernel**: ``simulate(..., backend="numba")`` (:mod:`activeslam.rollout.kernel`), parallel
  over samples on ``NUMBA_NUM_THREADS`` threads (``--threads``, default 2).

The UKF rows run :class:`activeslam.estimators.ukf.UKF` with its default local sigma points (the
kernel and the numpy reference of the same filter); "(b) numpy" of the classic full-sigma-point UKF
(``local=False``, ``O(n^3)`` per sighting) is printed below the table for scale, timed on a few
steps. The dense loop is an EKF and has no UKF row.

* **(d) landed** (``--against REV``): the kernel module ``activeslam/rollout/kernel.py`` as it
  is at the git revision ``REV``, loaded from ``git show`` (cached, with its numba cache, under
  the temporary directory), timed on the same inputs in the same run, the repeats alternating
  with (c)'s; "c/d" is the ratio of the best rates (> 1: today's kernel is faster). Both are
  called through their ``simulate_batch``, so the ratio is the kernels' alone.

All of them run in the same process, on the same plans, with BLAS on one thread. Ratios are taken
within the same run. Each configuration is repeated (``--repeats``) and the best and the spread
of the kernel's rate are printed; other processes on the machine slow every number down (the
load average is printed at start and end).

Compute floor: a sighting needs about ``9 n^2`` flops (the update of the ``n x n`` covariance
and its products), the predict about ``8 R n``; at the dense matmul rate measured here on one
thread (a 512 x 512 ``dgemm``) times the number of threads, that gives the floor time per
sample-step, and "floor" is the kernel's measured rate as a fraction of the rate at the floor.

Compile: the kernel's first-call compile time is measured in a fresh process with an empty
numba cache directory, and the cached-load time in a second fresh process using that cache
(both include importing numpy and the package).

Scenario: as ``benchmarks/bench_estimators.py``: each plan drives a smooth curving path (speed
1 m/s, sinusoidal turn rate with per-plan amplitude and phase) through landmarks scattered along
the nominal paths; the sensing range is calibrated so that each robot sees about ``--sightings``
landmarks per step.
"""

from __future__ import annotations

import argparse
import os
import sys

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="tiny sizes (K=8, L=5, T=20), one repeat, no compile subprocesses",
    )
    p.add_argument("--K", type=int, default=None, help="plans (default 200)")
    p.add_argument("--L", type=int, default=None, help="landmarks (default 20)")
    p.add_argument("--steps", type=int, default=None, help="time steps T (default 1000)")
    p.add_argument(
        "--sightings",
        type=float,
        default=3.0,
        help="target mean landmark sightings per robot per step (sets sensing range)",
    )
    p.add_argument(
        "--dense-samples", type=int, default=None, help="samples the dense loop runs (default 6)"
    )
    p.add_argument("--repeats", type=int, default=None, help="kernel repeats (default 5)")
    p.add_argument("--threads", type=int, default=2, help="NUMBA_NUM_THREADS (default 2)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--kernels-only",
        action="store_true",
        help="time the kernel(s) alone: no dense loop, numpy, compile subprocesses or targets",
    )
    p.add_argument(
        "--against",
        default=None,
        metavar="REV",
        help="also time the kernel of this git revision (e.g. main) on the same inputs",
    )
    args = p.parse_args(argv)
    q = args.quick
    args.K = args.K or (8 if q else 200)
    args.L = args.L or (5 if q else 20)
    args.steps = args.steps or (20 if q else 1000)
    args.dense_samples = args.dense_samples or (2 if q else 6)
    args.repeats = args.repeats or (1 if q else 5)
    return args


ARGS = _parse_args() if __name__ == "__main__" else None
if ARGS is not None:
    for _v in _THREAD_VARS:
        os.environ[_v] = "1"
    os.environ["NUMBA_NUM_THREADS"] = str(ARGS.threads)

# ruff: noqa: E402 -- the thread variables must be set before numpy / numba are imported, and the
# repository put on sys.path before activeslam is
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from activeslam.core.types import Belief
from activeslam.estimators.ekf import EKF, JosephEKF
from activeslam.estimators.ukf import UKF
from activeslam.model.system import System
from activeslam.rollout.simulate import _KERNELS, simulate

TARGETS = {
    "kernel_1robot": 1_000_000,
    "vs_dense": 100.0,
    "kernel_2robots": 400_000,
    "ukf_over_ekf": 5.0,
}


# ------------------------------------------------------------------------------ scenario
def _controls(n_robots: int, steps: int, dt: float, K: int, rng=None) -> np.ndarray:
    """Controls ``(K, steps, R, 2)``: speed 1 m/s and a sinusoidal turn rate, perturbed per plan
    when ``rng`` is given.
    """
    t = np.arange(steps) * dt
    period = steps * dt / 1.5
    shape = (K, n_robots)
    noise = (
        (lambda s: np.zeros(shape)) if rng is None else (lambda s: s * rng.standard_normal(shape))
    )
    amp = 0.6 * (1.0 + noise(0.25))
    phase = noise(0.3) + np.pi * np.arange(n_robots)
    omega = amp[:, None] * np.sin(2 * np.pi * t[None, :, None] / period + phase[:, None])
    speed = np.broadcast_to((1.0 + noise(0.05))[:, None], omega.shape)
    return np.ascontiguousarray(np.stack([speed, omega], axis=-1))


def _positions(system: System, x0: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """Noise-free robot positions ``(K, steps, R, 2)``."""
    K, steps = controls.shape[:2]
    x = np.tile(x0, (K, 1))
    out = np.empty((K, steps, system.n_robots, 2))
    for s in range(steps):
        x = system.motion(x, controls[:, s])
        out[:, s] = x[:, : 3 * system.n_robots].reshape(K, -1, 3)[..., :2]
    return out


def build(n_robots: int, n_landmarks: int, K: int, steps: int, sightings: float, seed: int):
    """``(system, x0, prior_cov, controls (K, T, R, 2))`` with a calibrated sensing range."""
    rng = np.random.default_rng([seed, n_robots, n_landmarks, steps])
    dt = 0.1
    starts = np.array([[0.0, 2.5 * r, 0.0] for r in range(n_robots)])

    def make(landmarks, sensing_range=1.0):
        return System(
            n_robots=n_robots,
            landmarks=landmarks,
            dt=dt,
            wheel_base=0.5,
            wheel_noise_density=0.05 * np.sqrt(dt),
            measurement_noise_std=0.1,
            sensing_range=sensing_range,
        )

    bare = make(np.zeros((0, 2)))
    nominal = _positions(bare, bare.stack_state(starts), _controls(n_robots, steps, dt, 1))
    pick_t = rng.integers(0, steps, n_landmarks)
    pick_r = rng.integers(0, n_robots, n_landmarks)
    landmarks = nominal[0, pick_t, pick_r] + rng.uniform(-3.0, 3.0, (n_landmarks, 2))
    controls = _controls(n_robots, steps, dt, K, rng)
    sys0 = make(landmarks)
    pos = _positions(sys0, sys0.stack_state(starts), controls)
    d = np.linalg.norm(pos[..., None, :] - landmarks, axis=-1)  # (K, T, R, L)
    q = min(sightings / max(n_landmarks, 1), 1.0)
    system = make(landmarks, float(np.quantile(d, q)))
    prior_cov = np.diag(
        np.concatenate([np.tile([1e-4, 1e-4, 1e-5], n_robots), np.full(2 * n_landmarks, 1.0)])
    )
    return system, system.stack_state(starts), prior_cov, controls


# ------------------------------------------------------------------- (a) the dense loop
def dense_loop(system: System, x0: np.ndarray, P0: np.ndarray, u: np.ndarray, joseph: bool):
    """One sample, noise-free: dense ``n x n`` EKF, written plainly. ``u (T, R, 2)``.

    Returns the final covariance. Static index arrays, ``R_j``, ``I`` are built once.
    """
    n, R = system.n, system.n_robots
    dt, alpha = system.dt, system.wheel_base
    var = system.wheel_increment_var
    pairs = system.pairs
    tgt = np.array([system.target_index(t) for t in pairs[:, 1]])
    obs = 3 * pairs[:, 0]
    Rj = [system.measurement_noise(j) for j in range(len(pairs))]
    range2 = system.sensing_range**2
    eye = np.eye(n)
    x = x0.copy()
    P = P0.copy()
    F = np.eye(n)
    Q = np.zeros((n, n))
    H = np.zeros((2, n))
    for s in range(u.shape[0]):
        for r in range(R):
            V, om = u[s, r]
            c, sn = np.cos(x[3 * r + 2]), np.sin(x[3 * r + 2])
            F[3 * r, 3 * r + 2] = -V * sn * dt
            F[3 * r + 1, 3 * r + 2] = V * c * dt
            g = np.array([[0.5 * c, 0.5 * c], [0.5 * sn, 0.5 * sn], [1 / alpha, -1 / alpha]])
            Q[3 * r : 3 * r + 3, 3 * r : 3 * r + 3] = (g * var[r]) @ g.T
            x[3 * r] += V * c * dt
            x[3 * r + 1] += V * sn * dt
            x[3 * r + 2] += om * dt
        P = F @ P @ F.T + Q
        dxy = x[tgt[:, None] + [0, 1]] - x[obs[:, None] + [0, 1]]
        for j in np.flatnonzero((dxy**2).sum(axis=1) <= range2):
            o, t = obs[j], tgt[j]
            c, sn = np.cos(x[o + 2]), np.sin(x[o + 2])
            dx, dy = dxy[j]
            H[:] = 0.0
            H[0, [o, o + 1, o + 2, t, t + 1]] = [-c, -sn, -sn * dx + c * dy, c, sn]
            H[1, [o, o + 1, o + 2, t, t + 1]] = [sn, -c, -(c * dx + sn * dy), -sn, c]
            PHt = P @ H.T
            S = H @ PHt + Rj[j]
            Kg = PHt @ np.linalg.inv(S)
            if joseph:
                A = eye - Kg @ H
                P = A @ P @ A.T + Kg @ Rj[j] @ Kg.T
            else:
                P = P - Kg @ PHt.T
                P = 0.5 * (P + P.T)
    return P


# --------------------------------------------------------------------------------- pieces
def matmul_rate(size: int = 512, repeats: int = 5) -> float:
    """Dense ``dgemm`` flops/s on one BLAS thread (best of ``repeats``)."""
    a = np.random.default_rng(0).standard_normal((size, size))
    b = a.T.copy()
    a @ b
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - t0)
    return 2.0 * size**3 / best


def compile_times(threads: int) -> tuple[float, float]:
    """(first-call compile, cached load) seconds, each in a fresh process, fresh cache dir."""
    code = (
        "import time; t0 = time.perf_counter(); import sys; sys.path.insert(0, REPO); "
        "import numpy as np; from activeslam.rollout.simulate import simulate; "
        "from activeslam.model.system import System; from activeslam.estimators.ekf import EKF; "
        "s = System(1, [[1.0, 0.0]], 0.1, 0.5, 0.05, 0.1, 3.0); "
        "simulate(s, EKF(), s.stack_state([[0, 0, 0]]), np.eye(5) * 0.01, "
        "np.ones((2, 3, 1, 2)), backend='numba'); print(time.perf_counter() - t0)"
    ).replace("REPO", repr(str(REPO)))
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    out = []
    with tempfile.TemporaryDirectory() as cache:
        env["NUMBA_CACHE_DIR"] = cache
        for _ in range(2):
            res = subprocess.run(
                [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
            )
            out.append(float(res.stdout.strip().splitlines()[-1]))
    return out[0], out[1]


def landed_kernel(rev: str):
    """The module ``activeslam/rollout/kernel.py`` at git revision ``rev``, imported from a copy
    in the temporary directory (kept, so numba's cache next to it survives between runs).
    """
    import importlib.util

    sha = subprocess.run(
        ["git", "rev-parse", "--short=12", rev],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    source = subprocess.run(
        ["git", "show", f"{sha}:activeslam/rollout/kernel.py"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    folder = Path(tempfile.gettempdir()) / "activeslam-bench-kernels"
    folder.mkdir(exist_ok=True)
    path = folder / f"kernel_{sha}.py"
    if not path.exists() or path.read_text() != source:
        path.write_text(source)
    name = f"landed_kernel_{sha}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # numba's cache finds the module of a cached function by name
    spec.loader.exec_module(module)
    module.REVISION = sha
    return module


def _kernel_args(system: System, est, x0, P0, controls) -> tuple:
    """The arguments of ``simulate_batch`` for a noise-free rollout, as ``simulate`` builds them."""
    prior = Belief.tile(x0, P0, controls.shape[0])
    sense = system.sensing_steps(controls.shape[1])
    mode = _KERNELS[type(est)]
    return (system, mode, est, prior.mean.copy(), prior, controls, None, (), sense, False)


def _rel(a, b) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def _time(fn, repeats: int, cpu: list | None = None) -> list[float]:
    """Wall times of ``repeats`` calls; the process CPU times (all threads) go to ``cpu``."""
    times = []
    for _ in range(repeats):
        c0 = time.process_time()
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
        if cpu is not None:
            cpu.append(time.process_time() - c0)
    return times


def bench(est, R: int, args, dense: bool, rate1: float, landed=None) -> dict:
    system, x0, P0, controls = build(R, args.L, args.K, args.steps, args.sightings, args.seed)
    K, T = controls.shape[:2]
    joseph = isinstance(est, JosephEKF)

    def run(backend):
        return simulate(system, est, x0, P0, controls, None, backend=backend)

    run("numba")  # compile or load from the cache, outside the timers
    cpu = []
    landed_times = []
    if landed is None:
        kernel_times = _time(lambda: run("numba"), args.repeats, cpu)
    else:
        from activeslam.rollout.kernel import simulate_batch

        kargs = _kernel_args(system, est, x0, P0, controls)
        old = landed.simulate_batch(*kargs)
        new = simulate_batch(*kargs)
        assert _rel(new.final_belief.cov, old.final_belief.cov) <= 1e-12
        kernel_times = []
        for _ in range(args.repeats):  # alternating, so that a change of load hits both
            kernel_times += _time(lambda: simulate_batch(*kargs), 1, cpu)
            landed_times += _time(lambda: landed.simulate_batch(*kargs), 1)
    out_c = run("numba")
    t0 = time.perf_counter()
    out_b = out_c if args.kernels_only else run("numpy")
    t_b = np.nan if args.kernels_only else time.perf_counter() - t0
    sight = (out_b.landmark_sightings + out_b.robot_sightings).mean() / T
    row = {
        "est": type(est).__name__,
        "R": R,
        "n": system.n,
        "K": K,
        "T": T,
        "sight": sight,
        "kernel": K * T / min(kernel_times),
        "kernel_worst": K * T / max(kernel_times),
        "kernel_core": K * T / min(cpu),
        "numpy": K * T / t_b,
        "dense": np.nan,
        "rel_numpy": max(
            _rel(out_c.final_belief.cov, out_b.final_belief.cov),
            _rel(out_c.information_gain, out_b.information_gain),
        ),
        "rel_dense": np.nan,
        "landed": K * T / min(landed_times) if landed_times else np.nan,
    }
    if dense and not args.kernels_only:
        samples = np.linspace(0, K - 1, min(args.dense_samples, K)).round().astype(int)
        t0 = time.perf_counter()
        Ps = [dense_loop(system, x0, P0, controls[k], joseph) for k in samples]
        row["dense"] = len(samples) * T / (time.perf_counter() - t0)
        row["rel_dense"] = _rel(np.array(Ps), out_c.final_belief.cov[samples])
    n = system.n
    flops = 9 * n * n * sight + 8 * R * n
    row["floor"] = row["kernel"] / (args.threads * rate1 / flops)
    return row


def main(args) -> int:
    import platform

    load0 = os.getloadavg() if hasattr(os, "getloadavg") else (np.nan,) * 3
    print("Belief-rollout throughput (noise-free planning rollout), sample-steps per second")
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, {os.cpu_count()} CPUs, "
        f"BLAS threads 1, NUMBA_NUM_THREADS={args.threads}; K={args.K}, L={args.L}, "
        f"T={args.steps}, ~{args.sightings:g} landmark sightings per robot-step"
    )
    print("load average at start: " + " ".join(f"{x:.2f}" for x in load0))
    rate1 = matmul_rate(256 if args.quick else 512)
    print(f"dense matmul rate, 1 thread: {rate1 / 1e9:.1f} GFlop/s")
    if not (args.quick or args.kernels_only):
        first, cached = compile_times(args.threads)
        print(
            f"kernel first call in a fresh process: {first:.1f} s with an empty cache "
            f"(compile), {cached:.2f} s from the on-disk cache (both include the imports)"
        )
    landed = None
    if args.against:
        landed = landed_kernel(args.against)
        print(f"(d) landed: the kernel of {args.against} ({landed.REVISION}), alternating with (c)")
    print()
    hdr = (
        f"{'estimator':<10} {'R':>1} {'n':>3} {'sight':>5} {'(a) dense':>10} {'(b) numpy':>10} "
        f"{'(c) kernel':>11} {'spread':>17} {'per core-s':>10} {'c/a':>7} {'c/b':>6} {'floor':>6} "
        f"{'|dP| vs b':>9} {'vs a':>8}" + (f" {'(d) landed':>11} {'c/d':>6}" if landed else "")
    )
    print(hdr)
    rows = []
    for est, R, dense in (
        (EKF(), 1, True),
        (JosephEKF(), 1, True),
        (UKF(), 1, False),
        (EKF(), 2, False),
        (JosephEKF(), 2, False),
        (UKF(), 2, False),
    ):
        r = bench(est, R, args, dense, rate1, landed)
        rows.append(r)
        print(
            f"{r['est']:<10} {r['R']:>1} {r['n']:>3} {r['sight']:>5.2f} {r['dense']:>10.0f} "
            f"{r['numpy']:>10.0f} {r['kernel']:>11.0f} "
            f"{r['kernel_worst']:>8.0f}-{r['kernel']:<8.0f} {r['kernel_core']:>10.0f} "
            f"{r['kernel'] / r['dense']:>6.0f}x {r['kernel'] / r['numpy']:>5.1f}x "
            f"{r['floor']:>6.2f} {r['rel_numpy']:>9.1e} {r['rel_dense']:>8.1e}"
            + (f" {r['landed']:>11.0f} {r['kernel'] / r['landed']:>5.3f}x" if landed else ""),
            flush=True,
        )
    load1 = os.getloadavg() if hasattr(os, "getloadavg") else (np.nan,) * 3
    print("load average at end: " + " ".join(f"{x:.2f}" for x in load1))
    print(
        "columns: sight = mean sightings per sample-step; spread = worst-best kernel rate over "
        f"{args.repeats} repeats; per core-s = kernel sample-steps per CPU-second of the process "
        "(all threads; less sensitive to other load than the wall-clock rates); "
        "floor = kernel rate / rate at the compute floor "
        "(9 n^2 flops per sighting + 8 R n per predict, at the 1-thread matmul rate x threads); "
        "|dP| = max |P_kernel - P_other| / max |P_other| on the final covariances"
    )
    if args.kernels_only:
        return 0
    classic = {}
    for R in (1, 2):
        system, x0, P0, controls = build(
            R, args.L, min(args.K, 20), args.steps, args.sightings, args.seed
        )
        steps = min(args.steps, 10 if args.quick else 40)
        t0 = time.perf_counter()
        simulate(system, UKF(local=False), x0, P0, controls[:, :steps], None, backend="numpy")
        classic[R] = controls.shape[0] * steps / (time.perf_counter() - t0)
    print(
        f"classic full-sigma-point UKF (local=False), numpy, first steps only: "
        f"{classic[1]:.0f}/s (1 robot), {classic[2]:.0f}/s (2 robots)"
    )
    one, two = rows[0], rows[3]
    ratios = [rows[0]["kernel"] / rows[2]["kernel"], rows[3]["kernel"] / rows[5]["kernel"]]

    def ok(good):
        return "met" if good else "NOT met"

    print("targets (ratios within this run):")
    print(
        f"  EKF kernel, 1 robot: {one['kernel']:,.0f}/s vs >= {TARGETS['kernel_1robot']:,} "
        f"({ok(one['kernel'] >= TARGETS['kernel_1robot'])})"
    )
    print(
        f"  EKF kernel / dense loop: {one['kernel'] / one['dense']:.0f}x vs >= "
        f"{TARGETS['vs_dense']:.0f}x ({ok(one['kernel'] / one['dense'] >= TARGETS['vs_dense'])})"
    )
    print(
        f"  EKF kernel, 2 robots: {two['kernel']:,.0f}/s vs >= {TARGETS['kernel_2robots']:,} "
        f"({ok(two['kernel'] >= TARGETS['kernel_2robots'])})"
    )
    print(
        f"  UKF kernel time / EKF kernel time: {ratios[0]:.2f}x (1 robot), "
        f"{ratios[1]:.2f}x (2 robots) vs <= {TARGETS['ukf_over_ekf']:g}x "
        f"({ok(max(ratios) <= TARGETS['ukf_over_ekf'])})"
    )
    if args.quick:
        print("  (--quick: tiny sizes, the targets refer to the default sizes)")
    return 0


if __name__ == "__main__":
    sys.exit(main(ARGS))
