"""Throughput of the batched estimators against a straightforward per-sample dense loop.

Run from the repository root::

    python benchmarks/bench_estimators.py            # full table (a few minutes)
    python benchmarks/bench_estimators.py --quick    # well under a minute
    python benchmarks/bench_estimators.py --K 200 --L 20 --robots 1 --estimators ekf

What is timed: a rollout of ``steps`` time steps over K sampled trajectories, each step one
``predict`` and one ``update`` with all of that step's visible sightings (``estimator.step``).
The true states, controls and measurements are simulated once beforehand with a fixed seed, and
the *same* pre-built inputs are fed to

* **batched**: the registered estimator (``conf/estimator/*.yaml``, instantiated with
  ``hydra.utils.instantiate``) on all K samples at once, and
* **per-sample dense**: the same estimator class built with ``structured=False`` (the textbook
  dense ``n x n`` products, where the class has that switch; otherwise the estimator as
  configured, e.g. the UKF) run on one trajectory at a time (K = 1). It is timed on a subset of
  the K samples and scaled to sample-steps per second; its result on that subset is checked
  against the batched result.

Scenario: each sample's robots drive a smooth curving path (constant speed, sinusoidal turn
rate with per-sample amplitude and phase, like a population of candidate plans) through a field
of landmarks scattered along the nominal paths. The sensing range is calibrated on the true
trajectories so that each robot sees about ``--sightings`` landmarks per step on average; the
table reports the measured mean number of sightings (landmark and robot-robot) per sample-step.

Both sides run in the same process with the same BLAS/OpenMP thread settings (printed): by
default ``OMP_NUM_THREADS``/``OPENBLAS_NUM_THREADS``/``MKL_NUM_THREADS`` = 1, set before numpy is
imported (``--threads N`` to change, ``--threads 0`` to keep the environment's). One thread is
the fair default: the batched path is elementwise numpy and many small matrix products that a
BLAS does not spread over threads anyway, while the per-sample loop's ``n x n`` products can get
much *slower* with a multi-threaded BLAS (measured on a busy 2-core machine at n = 83: 870 ->
73 sample-steps/s), which would flatter the ratio.

Headline target (the "Foundation" issue): the batched standard EKF at K = 200, L = 20, one robot
must reach at least 10x the sample-steps per second of the per-sample dense loop.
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
        help="small table: K=100, L in {10, 20}, fewer steps, plus the headline row",
    )
    p.add_argument("--K", type=int, nargs="+", default=None, help="batch sizes (default 100 500)")
    p.add_argument(
        "--L", type=int, nargs="+", default=None, help="numbers of landmarks (default 10 20 40)"
    )
    p.add_argument("--robots", type=int, nargs="+", default=None, help="robot counts (default 1 2)")
    p.add_argument(
        "--estimators",
        nargs="+",
        default=None,
        help="names (YAML stems in conf/estimator/) to run (default: all registered)",
    )
    p.add_argument("--steps", type=int, default=None, help="time steps per rollout (default 30)")
    p.add_argument(
        "--dense-samples",
        type=int,
        default=None,
        help="samples the per-sample dense loop runs (default 12)",
    )
    p.add_argument(
        "--sightings",
        type=float,
        default=3.0,
        help="target mean landmark sightings per robot per step (sets sensing range)",
    )
    p.add_argument(
        "--repeats",
        type=int,
        default=None,
        help="timed repeats (batched and dense alternately); the best of each is kept (default 5)",
    )
    p.add_argument(
        "--budget",
        type=float,
        default=None,
        help="stop repeating a configuration after this many seconds (default 6)",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="exit with status 1 when the headline target is not met",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--threads",
        type=int,
        default=1,
        help="set OMP/OPENBLAS/MKL_NUM_THREADS to this before numpy is imported "
        "(default 1, for both sides; 0 leaves the environment's setting)",
    )
    p.add_argument("--no-headline", action="store_true", help="skip the headline target row")
    args = p.parse_args(argv)
    if args.quick:
        args.K = args.K or [100]
        args.L = args.L or [10, 20]
        args.steps = args.steps or 25
        args.dense_samples = args.dense_samples or 8
        args.repeats = args.repeats or 3
        args.budget = args.budget or 1.5
    args.K = args.K or [100, 500]
    args.L = args.L or [10, 20, 40]
    args.robots = args.robots or [1, 2]
    args.steps = args.steps or 30
    args.dense_samples = args.dense_samples or 12
    args.repeats = args.repeats or 5
    args.budget = args.budget or 6.0
    return args


ARGS = _parse_args() if __name__ == "__main__" else None
if ARGS is not None and ARGS.threads > 0:
    for _v in _THREAD_VARS:
        os.environ[_v] = str(ARGS.threads)

# ruff: noqa: E402 -- the thread variables must be set before numpy (and BLAS) is imported
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from activeslam.estimators.base import Belief, Measurements
from activeslam.model.system import System

REPO = Path(__file__).resolve().parents[1]
HEADLINE = {"estimator": "ekf", "K": 200, "L": 20, "robots": 1, "target": 10.0}


# ---------------------------------------------------------------------------- estimators
def registered_estimators() -> tuple[dict, str]:
    """``{name: (batched_factory, dense_factory)}`` and where they came from.

    From ``conf/estimator/*.yaml`` (``hydra.utils.instantiate``) when those exist; otherwise the
    EKF/JosephEKF classes directly (and the UKF if ``activeslam.estimators.ukf`` imports).
    """
    import inspect

    paths = sorted((REPO / "conf" / "estimator").glob("*.yaml"))
    out = {}
    if paths:
        from hydra.utils import get_class, instantiate
        from omegaconf import OmegaConf

        for path in paths:
            cfg = OmegaConf.load(path)
            cls = get_class(cfg._target_)
            has_switch = "structured" in inspect.signature(cls).parameters

            def batched(cfg=cfg):
                return instantiate(cfg)

            def dense(cfg=cfg, has_switch=has_switch):
                return instantiate(cfg, structured=False) if has_switch else instantiate(cfg)

            out[path.stem] = (batched, dense)
        return out, f"conf/estimator/*.yaml ({len(paths)} files)"

    from activeslam.estimators.ekf import EKF, JosephEKF

    out["ekf"] = (EKF, lambda: EKF(structured=False))
    out["joseph_ekf"] = (JosephEKF, lambda: JosephEKF(structured=False))
    try:
        from activeslam.estimators.ukf import UKF
    except ImportError:
        pass
    else:
        out["ukf"] = (UKF, UKF)
    return out, "fallback: activeslam.estimators.ekf classes (no conf/estimator/*.yaml found)"


# ------------------------------------------------------------------------------ scenario
@dataclass
class Scenario:
    system: System
    prior: Belief
    controls: list  # per step, (K, R, 2)
    measurements: list  # per step, Measurements over K samples
    mean_sightings: float  # per sample-step, landmark + robot sightings
    mean_robot_sightings: float


def _controls(n_robots: int, steps: int, dt: float, K: int, rng=None) -> np.ndarray:
    """Controls ``(steps, K, R, 2)``: constant speed 1 m/s and a sinusoidal turn rate.

    ``rng=None`` gives the nominal plan; otherwise each sample's amplitude, phase and speed are
    perturbed, like a population of candidate plans around it.
    """
    t = np.arange(steps) * dt
    period = steps * dt / 1.5
    shape = (K, n_robots)
    noise = (
        (lambda s: np.zeros(shape)) if rng is None else (lambda s: s * rng.standard_normal(shape))
    )
    amp = 0.6 * (1.0 + noise(0.25))
    phase = noise(0.3) + np.pi * np.arange(n_robots)
    omega = amp[None] * np.sin(2 * np.pi * t[:, None, None] / period + phase[None])
    speed = np.broadcast_to(1.0 + noise(0.05), omega.shape)
    return np.stack([speed, omega], axis=-1)


def _positions(system: System, starts: np.ndarray, controls: np.ndarray, rng=None):
    """Robot positions ``(steps, K, R, 2)`` and states ``(steps, K, n)`` along ``controls``
    (with wheel noise when ``rng`` is given).
    """
    x = np.tile(system.stack_state(starts), (controls.shape[1], 1))
    states = []
    for u in controls:
        x = system.motion(x, u) if rng is None else system.sample_motion(x, u, rng)
        states.append(x)
    states = np.array(states)
    R = system.n_robots
    return states[:, :, : 3 * R].reshape(*states.shape[:2], R, 3)[..., :2], states


def build_scenario(
    n_robots: int, n_landmarks: int, K: int, steps: int, sightings: float, seed: int
) -> Scenario:
    """Pre-simulate K true trajectories and their measurements (fixed seed).

    The landmark field, the sensing range and the prior depend on ``(seed, R, L, steps)`` only,
    so rows that differ in K share them.
    """
    field_rng = np.random.default_rng([seed, n_robots, n_landmarks, steps])
    sample_rng = np.random.default_rng([seed, n_robots, n_landmarks, steps, K])
    dt = 0.1
    starts = np.array([[0.0, 2.5 * r, 0.0] for r in range(n_robots)])

    def make_system(landmarks, sensing_range=1.0):
        return System(
            n_robots=n_robots,
            landmarks=landmarks,
            dt=dt,
            wheel_base=0.5,
            wheel_noise_density=0.05 * np.sqrt(dt),
            measurement_noise_std=0.1,
            sensing_range=sensing_range,
        )

    # landmarks scattered (+-3 m) around points of the nominal paths
    nominal, _ = _positions(
        make_system(np.zeros((0, 2))), starts, _controls(n_robots, steps, dt, 1)
    )
    pick_t = field_rng.integers(0, steps, n_landmarks)
    pick_r = field_rng.integers(0, n_robots, n_landmarks)
    landmarks = nominal[pick_t, 0, pick_r] + field_rng.uniform(-3.0, 3.0, (n_landmarks, 2))

    # sensing range: on 256 perturbed noise-free plans, mean landmark sightings per robot-step
    # = `sightings`
    calib, _ = _positions(
        make_system(landmarks), starts, _controls(n_robots, steps, dt, 256, field_rng)
    )
    d = np.linalg.norm(calib[..., None, :] - landmarks, axis=-1)  # (steps, 256, R, L)
    q = min(sightings / max(n_landmarks, 1), 1.0)
    system = make_system(landmarks, float(np.quantile(d, q)) if n_landmarks else 3.0)

    # prior: robots known well, landmarks to +-1 m (estimated landmarks = truth + noise)
    prior_cov = np.diag(
        np.concatenate([np.tile([1e-4, 1e-4, 1e-5], n_robots), np.full(2 * n_landmarks, 1.0)])
    )
    prior_mean = system.stack_state(starts, landmarks + field_rng.standard_normal(landmarks.shape))
    prior = Belief.tile(prior_mean, prior_cov, K)

    # the K true trajectories (perturbed plans, wheel noise) and their measurements
    controls = _controls(n_robots, steps, dt, K, sample_rng)
    _, truth = _positions(system, starts, controls, sample_rng)
    meas = [system.sample_measurements(x, sample_rng) for x in truth]
    vis = np.array([m.visible for m in meas])  # (steps, K, J)
    robot_cols = system.pairs[:, 1] < n_robots
    return Scenario(
        system,
        prior,
        list(controls),
        meas,
        float(vis.sum(axis=-1).mean()),
        float(vis[..., robot_cols].sum(-1).mean()),
    )


# -------------------------------------------------------------------------------- timing
def run_rollout(estimator, scenario: Scenario, controls, measurements, prior: Belief) -> Belief:
    belief = prior
    system = scenario.system
    for u, z in zip(controls, measurements, strict=True):
        belief = estimator.step(belief, system, u, z)
    return belief


def _slice_inputs(scenario: Scenario, samples: np.ndarray) -> list:
    """One-trajectory (K = 1) inputs for each of ``samples``, built outside the timers."""
    jobs = []
    for k in samples:
        sl = slice(int(k), int(k) + 1)
        jobs.append(
            (
                [u[sl] for u in scenario.controls],
                [Measurements(m.z[sl], m.visible[sl]) for m in scenario.measurements],
                Belief(scenario.prior.mean[sl], scenario.prior.cov[sl]),
            )
        )
    return jobs


def time_batched(estimator, scenario: Scenario) -> tuple[float, Belief]:
    t0 = time.perf_counter()
    out = run_rollout(estimator, scenario, scenario.controls, scenario.measurements, scenario.prior)
    return time.perf_counter() - t0, out


def time_per_sample(estimator, scenario: Scenario, jobs: list) -> tuple[float, Belief]:
    """One trajectory at a time (K = 1), one after the other."""
    t0 = time.perf_counter()
    outs = [run_rollout(estimator, scenario, *job) for job in jobs]
    elapsed = time.perf_counter() - t0
    return elapsed, Belief(
        np.concatenate([b.mean for b in outs]), np.concatenate([b.cov for b in outs])
    )


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def bench_one(name: str, factories, R: int, L: int, K: int, args) -> dict:
    """Time one configuration: batched and per-sample dense on the same pre-simulated inputs.

    The two are timed alternately, ``args.repeats`` times (fewer once ``args.budget`` seconds
    are spent), keeping the best time of each, so that a burst of load on the machine hits
    both alike.
    """
    scenario = build_scenario(R, L, K, args.steps, args.sightings, args.seed)
    batched, dense = factories[0](), factories[1]()
    n_sub = min(args.dense_samples, K)
    samples = np.linspace(0, K - 1, n_sub).round().astype(int)
    jobs = _slice_inputs(scenario, samples)
    # warm-up (imports, caches) on two steps
    run_rollout(batched, scenario, scenario.controls[:2], scenario.measurements[:2], scenario.prior)
    controls, measurements, prior = jobs[0]
    run_rollout(dense, scenario, controls[:2], measurements[:2], prior)
    t_b = t_d = np.inf
    spent = 0.0
    for _ in range(args.repeats):
        tb, out_b = time_batched(batched, scenario)
        td, out_d = time_per_sample(dense, scenario, jobs)
        t_b, t_d, spent = min(t_b, tb), min(t_d, td), spent + tb + td
        if spent > args.budget:
            break
    rate_b = K * args.steps / t_b
    rate_d = n_sub * args.steps / t_d
    return {
        "estimator": name,
        "R": R,
        "L": L,
        "n": scenario.system.n,
        "K": K,
        "steps": args.steps,
        "sightings": scenario.mean_sightings,
        "robot_sightings": scenario.mean_robot_sightings,
        "sensing_range": scenario.system.sensing_range,
        "batched": rate_b,
        "dense": rate_d,
        "ratio": rate_b / rate_d,
        "dense_samples": n_sub,
        "cov_rel": _rel(out_b.cov[samples], out_d.cov),
    }


# --------------------------------------------------------------------------------- report
# (key, header, width, format)
COLUMNS = [
    ("estimator", "estimator", 11, "{:<11}"),
    ("R", "R", 2, "{:>2}"),
    ("L", "L", 3, "{:>3}"),
    ("n", "n", 3, "{:>3}"),
    ("K", "K", 4, "{:>4}"),
    ("sensing_range", "range", 5, "{:>5.2f}"),
    ("sightings", "sight/step", 10, "{:>10.2f}"),
    ("robot_sightings", "(robots)", 8, "{:>8.2f}"),
    ("batched", "batched/s", 10, "{:>10.0f}"),
    ("dense", "dense/s", 8, "{:>8.0f}"),
    ("ratio", "ratio", 7, "{:>6.1f}x"),
    ("cov_rel", "|dP|/|P|", 9, "{:>9.1e}"),
]


def _header() -> str:
    return "  ".join(h.ljust(w) if k == "estimator" else h.rjust(w) for k, h, w, _ in COLUMNS)


def _row(r: dict) -> str:
    return "  ".join(fmt.format(r[k]) for k, _, _, fmt in COLUMNS)


def environment_lines() -> list[str]:
    import platform

    threads = ", ".join(f"{v}={os.environ.get(v, '(unset)')}" for v in _THREAD_VARS)
    lines = [
        (
            f"python {platform.python_version()}, numpy {np.__version__}, "
            f"{os.cpu_count()} CPUs; {threads} (unset: the BLAS default, usually all cores)"
        )
    ]
    if hasattr(os, "getloadavg"):
        lines.append(
            "load average at start (other processes skew timings): "
            + " ".join(f"{x:.2f}" for x in os.getloadavg())
        )
    return lines


def main(args) -> int:
    factories, source = registered_estimators()
    names = args.estimators or list(factories)
    unknown = [n for n in names if n not in factories]
    if unknown:
        print(f"unknown estimators {unknown}; registered: {list(factories)}", file=sys.stderr)
        return 2
    print(
        "Estimator throughput in sample-steps per second; one step = predict + every visible "
        "sighting's update"
    )
    for line in environment_lines():
        print(line)
    print(f"estimators: {source}")
    print(
        f"steps={args.steps} per rollout, seed={args.seed}; best of up to {args.repeats} "
        f"alternating repeats (at most ~{args.budget:g} s per configuration)"
    )
    print(
        "columns: range = sensing range (m), calibrated for ~"
        f"{args.sightings:g} landmark sightings per robot-step; sight/step = mean sightings per "
        "sample-step (robots = of them robot-robot);"
    )
    print(
        "  batched/s = the estimator on all K samples at once; dense/s = same class with "
        f"structured=False (UKF: as configured) on {args.dense_samples} of the samples, one "
        "trajectory at a time (K=1);"
    )
    print(
        "  ratio = batched/s / dense/s; |dP|/|P| = batched vs one-at-a-time final covariance "
        "on those samples (Frobenius)"
    )
    print()
    print(_header())
    t_start = time.perf_counter()
    for name in names:
        for R in args.robots:
            for L in args.L:
                for K in args.K:
                    print(_row(bench_one(name, factories[name], R, L, K, args)), flush=True)
    status = 0
    if not args.no_headline:
        h = HEADLINE
        if h["estimator"] not in factories:
            print(f"\nheadline: estimator {h['estimator']!r} not registered", file=sys.stderr)
            return 2
        print(
            f"\nHeadline target: batched numpy {h['estimator']} (standard EKF), K={h['K']}, "
            f"L={h['L']}, {h['robots']} robot >= {h['target']:.0f}x the per-sample dense loop "
            f"({os.cpu_count()} CPUs)"
        )
        print(_header())
        r = bench_one(h["estimator"], factories[h["estimator"]], h["robots"], h["L"], h["K"], args)
        print(_row(r))
        met = r["ratio"] >= h["target"]
        print(
            f"headline: {r['ratio']:.1f}x vs target {h['target']:.0f}x -> "
            f"{'TARGET MET' if met else 'TARGET NOT MET'}"
        )
        status = 1 if (args.strict and not met) else 0
    print(f"\n(total {time.perf_counter() - t_start:.0f} s)")
    return status


if __name__ == "__main__":
    sys.exit(main(ARGS))
