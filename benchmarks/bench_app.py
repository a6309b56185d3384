"""Whole-run time, CPU time and peak memory of the app's jobs, and where the time goes.

Run from the repository root::

    python benchmarks/bench_app.py                 # main job and fig9_10, 3 runs each
    python benchmarks/bench_app.py --repeats 5 --profile
    python benchmarks/bench_app.py --quick         # profile=reduced, 1 run (seconds; tests)

Each job is the command a user types (``python -m activeslam [overrides]``), run as a fresh
subprocess on ``--threads`` numba threads and one BLAS thread (the main job's default scale:
``conf/config.yaml``; ``experiment=fig9_10_landmarks_trace`` at the paper profile), its output in
a temporary folder. Printed per job: the wall time (median and best of ``--repeats``), the CPU
time of the process (user + system, from ``wait4``'s ``rusage``) and its peak resident memory
(``ru_maxrss``), against the targets. Other processes on the machine slow the wall time down (the
load average is printed at start and end); the CPU time is less sensitive to them.

``--profile`` runs each job once more under ``cProfile`` and splits its time into phases, by the
cumulative time of the functions that begin each phase:

* imports: importing :mod:`activeslam.experiments.app` (hydra, pandas, matplotlib, ...);
* config: Hydra's composition of the config;
* optimizer: the optimizer's ``run``, split into its rollouts
  (:func:`activeslam.rollout.simulate.simulate` -- of which the compiled kernel, and numba loading
  its cached machine code on the first call), the plan-to-controls map
  (:meth:`activeslam.model.controls.PiecewiseAcceleration.controls`), and the rest (sampling,
  bookkeeping, cost);
* Monte Carlo evaluation of the best plan;
* writing files and figures.

cProfile's own overhead inflates the Python-heavy phases; the shares, not the sums, are the point.
"""

from __future__ import annotations

import argparse
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
JOBS = {"main": [], "fig9_10": ["experiment=fig9_10_landmarks_trace"]}
#: wall-time targets, s (issue 10), on 2 cores
TARGETS = {"main": 4.0, "fig9_10": 6.0}


def _env(threads: int) -> dict:
    env = dict(
        os.environ,
        OMP_NUM_THREADS="1",
        OPENBLAS_NUM_THREADS="1",
        MKL_NUM_THREADS="1",
        NUMBA_NUM_THREADS=str(threads),
    )
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _spawn(overrides, out, env):
    """Run with ``os.wait4`` so that the CPU time and peak RSS are this child's alone."""
    cmd = [sys.executable, "-m", "activeslam", *overrides, f"hydra.run.dir={out}"]
    t0 = time.perf_counter()
    with open(out.parent / f"{out.name}.log", "w") as log:
        proc = subprocess.Popen(cmd, env=env, cwd=REPO, stdout=log, stderr=subprocess.STDOUT)
        _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    code = os.waitstatus_to_exitcode(status)
    if code:
        text = (out.parent / f"{out.name}.log").read_text()
        raise RuntimeError(f"{' '.join(cmd)} exited {code}:\n{text[-3000:]}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0


#: (label, file path suffix, function name) of the function that begins each phase
PHASES = (
    ("imports (activeslam.experiments.app)", "activeslam/experiments/app.py", "<module>"),
    ("config composition", "hydra/_internal/hydra.py", "compose_config"),
    ("optimizer run", "optimizers/base.py", "run"),
    ("  rollouts (simulate)", "activeslam/rollout/simulate.py", "simulate"),
    ("    compiled kernel", "activeslam/rollout/kernel.py", "rollout_block"),
    ("    numba cache load", "numba/core/caching.py", "load_overload"),
    ("  plan -> controls", "activeslam/model/controls.py", "controls"),
    ("Monte Carlo evaluation", "activeslam/planning/evaluation.py", "evaluate_plan"),
    ("writing files + figures", "activeslam/experiments/app.py", "_write_artifacts"),
    ("  figures (layout + savefig)", "activeslam/reporting/plotting.py", "_save"),
)


def _phase_times(prof: Path) -> dict:
    stats = pstats.Stats(str(prof)).stats
    out = {}
    for label, suffix, func in PHASES:
        out[label] = sum(
            v[3] for (path, _, name), v in stats.items() if name == func and path.endswith(suffix)
        )
    out["total (cProfile)"] = max(v[3] for v in stats.values())
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=2, help="NUMBA_NUM_THREADS (default 2)")
    p.add_argument("--profile", action="store_true", help="also split each job's time")
    p.add_argument(
        "--quick",
        action="store_true",
        help="profile=reduced, one run each, no profile (a smoke test)",
    )
    args = p.parse_args(argv)
    repeats = 1 if args.quick else args.repeats
    extra = ["profile=reduced", "evaluation.runs=5", "output.figures=false"] if args.quick else []
    env = _env(args.threads)
    load0 = os.getloadavg()
    print(
        f"Whole-run benchmark: python -m activeslam, NUMBA_NUM_THREADS={args.threads}, BLAS "
        f"threads 1, {os.cpu_count()} CPUs, {repeats} run(s) per job"
        f"{' (--quick: profile=reduced, 5 evaluation runs, no figures)' if args.quick else ''}"
    )
    print("load average at start: " + " ".join(f"{x:.2f}" for x in load0))
    # warm the numba cache so that no timed run compiles
    with tempfile.TemporaryDirectory() as tmp:
        _spawn(
            ["profile=reduced", "evaluation.runs=2", "output.figures=false"],
            Path(tmp) / "warm",
            env,
        )
    print(
        f"\n{'job':<9} {'wall median':>11} {'wall best':>9} {'cpu median':>10} "
        f"{'peak RSS':>9} {'target':>7}"
    )
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, overrides in JOBS.items():
            runs = [
                _spawn([*overrides, *extra], Path(tmp) / f"{name}{i}", env) for i in range(repeats)
            ]
            walls = sorted(r[0] for r in runs)
            cpus = sorted(r[1] for r in runs)
            rss = max(r[2] for r in runs)
            med = walls[len(walls) // 2]
            results[name] = med
            target = f"< {TARGETS[name]:g}s"
            verdict = "" if args.quick else ("met" if med < TARGETS[name] else "NOT met")
            print(
                f"{name:<9} {med:>10.2f}s {walls[0]:>8.2f}s {cpus[len(cpus) // 2]:>9.2f}s "
                f"{rss:>6.0f} MiB {target:>7} {verdict}",
                flush=True,
            )
        if args.profile and not args.quick:
            print(
                "\nwhere the time goes (one run each under cProfile, s; nested rows are parts "
                "of the row above)"
            )
            table = {}
            for name, overrides in JOBS.items():
                prof = Path(tmp) / f"{name}.prof"
                cmd = [
                    sys.executable,
                    "-m",
                    "cProfile",
                    "-o",
                    str(prof),
                    "-m",
                    "activeslam",
                    *overrides,
                    f"hydra.run.dir={Path(tmp) / (name + '_prof')}",
                ]
                subprocess.run(cmd, env=env, cwd=REPO, check=True, capture_output=True)
                table[name] = _phase_times(prof)
            labels = [phase[0] for phase in PHASES] + ["total (cProfile)"]
            print(f"{'phase':<30}" + "".join(f"{n:>10}" for n in JOBS))
            for label in labels:
                print(f"{label:<30}" + "".join(f"{table[n][label]:>10.2f}" for n in JOBS))
    load1 = os.getloadavg()
    print("load average at end: " + " ".join(f"{x:.2f}" for x in load1))
    if max(load0[0], load1[0]) > 1.5:
        print("note: the machine was loaded by other processes: the wall times are upper bounds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
