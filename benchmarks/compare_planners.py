"""Planners against random draws at equal budget: mean plan cost +- 95% CI over seeds.

    python benchmarks/compare_planners.py            # every scenario, seeds 100-109, 1000 rollouts
    python benchmarks/compare_planners.py --budget 1000 --seeds 100 101 102 \\
        --scenarios two_robot_landmarks single_robot --methods random cem cem_paper pi2 scp

Each (scenario, method, seed) builds the app's problem from the YAMLs in ``conf/`` (at
``profile=reduced``: ``dt = 0.25``, the same duration in seconds) and runs the optimizer through ``Optimizer.run`` with the shared
``budget.max_rollouts``; the same seeds for every method. The score is the cost of the plan the
optimizer returns on the planning problem (the deterministic belief rollout every method
optimises), so the comparison is of search, not of evaluation noise.

Printed per scenario: for each method, the mean cost with a Student-t 95% interval over the
seeds; and, paired on the seeds, the mean difference from ``random`` with its 95% interval
(negative: better than random) and the number of seeds on which the method beat random. With
``--out`` the per-run rows (cost, rollouts, iterations, status, final std ratio) are written as
CSV.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from hydra import compose, initialize_config_dir
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from activeslam.app import CONF_DIR, build  # noqa: E402

def run_one(scenario: str, method: str, seed: int, budget: int, extra=()) -> dict:
    overrides = [f"scenario={scenario}", f"optimizer={method}", "profile=reduced",
                 f"seed={seed}", *extra]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    _, problem, optimizer, _ = build(cfg)
    t0 = time.perf_counter()
    result = optimizer.run(problem, np.random.default_rng(seed),
                           budget={"max_rollouts": budget})
    hist = result.history
    std_ratio = float(hist["std_norm"].iloc[-1] / hist["std_norm"].iloc[0]) if len(hist) else 1.0
    return {"scenario": scenario, "method": method, "seed": seed, "cost": result.cost,
            "rollouts": result.rollouts, "iterations": result.iterations,
            "status": result.status, "std_ratio": std_ratio,
            "wall_time_s": time.perf_counter() - t0}


def interval(x: np.ndarray) -> tuple[float, float]:
    """Mean and the half-width of its Student-t 95% interval."""
    x = np.asarray(x, float)
    if x.size < 2:
        return float(x.mean()), float("nan")
    return float(x.mean()), float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) /
                                  np.sqrt(x.size))


def report(rows: pd.DataFrame, baseline: str = "random") -> str:
    lines = []
    for scenario, block in rows.groupby("scenario", sort=False):
        lines.append(f"\n## {scenario}  (budget {int(block['rollouts'].max())} rollouts max, "
                     f"{block['seed'].nunique()} seeds)")
        lines.append(f"{'method':12s} {'mean cost':>12s} {'+-95%':>9s}   {'diff vs ' + baseline:>14s} "
                     f"{'+-95%':>9s}  wins  iters  std_ratio")
        base = block[block["method"] == baseline].set_index("seed")["cost"]
        for method, sub in block.groupby("method", sort=False):
            mean, half = interval(sub["cost"])
            costs = sub.set_index("seed")["cost"]
            common = costs.index.intersection(base.index)
            if method != baseline and len(common):
                d = costs[common] - base[common]
                dm, dh = interval(d)
                wins = f"{int((d < 0).sum())}/{len(d)}"
                diff = f"{dm:14.1f} {dh:9.1f}"
            else:
                diff, wins = f"{'':14s} {'':9s}", "   "
            lines.append(f"{method:12s} {mean:12.1f} {half:9.1f}   {diff}  {wins:>4s}  "
                         f"{sub['iterations'].mean():5.1f}  {sub['std_ratio'].mean():8.2f}")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--budget", type=int, default=1000, help="rollouts per run (budget.max_rollouts)")
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(100, 110)))
    ap.add_argument("--scenarios", nargs="+",
                    default=sorted(p.stem for p in (CONF_DIR / "scenario").glob("*.yaml")))
    ap.add_argument("--methods", nargs="+", default=["random", "cem", "cem_paper", "pi2"])
    ap.add_argument("--out", type=Path, default=None, help="write the per-run rows here (CSV)")
    ap.add_argument("overrides", nargs="*", help="extra Hydra overrides for every run")
    args = ap.parse_args(argv)
    rows = []
    for scenario in args.scenarios:
        for method in args.methods:
            for seed in args.seeds:
                row = run_one(scenario, method, seed, args.budget, args.overrides)
                rows.append(row)
                print(f"{scenario:22s} {method:10s} seed {seed}: cost {row['cost']:.1f} "
                      f"({row['iterations']} it, {row['status']}, {row['wall_time_s']:.1f}s)",
                      flush=True)
    table = pd.DataFrame(rows)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(args.out, index=False)
    print(report(table))


if __name__ == "__main__":
    main()
