r"""Planners against random draws at equal budget: mean plan cost +- 95% CI over seeds.

    python benchmarks/compare_planners.py     # the paper presets, seeds 100-109, 1000 rollouts
    python benchmarks/compare_planners.py --budget 1000 --seeds 200 201 202 \
        --experiments fig1_trace fig11_obstacle --methods random cem cem_paper pi2 scp
    python benchmarks/compare_planners.py --scenarios single_robot   # a scenario's own weights

By default the runs use the paper's experiment presets (``experiment=<preset>``: the scenario
with the cost weights of ``conf/experiment/``), one per paper scenario (:data:`PRESETS`);
``--scenarios`` runs scenarios with the cost YAML's weights instead.

Each (preset, method, seed) builds the app's problem from the YAMLs in ``conf/`` (at
``profile=reduced``: ``dt = 0.25``, the same duration in seconds) and runs the optimizer
through ``activeslam.optimizers.runner.minimize`` with the shared ``budget.max_rollouts``; the
same seeds for every method. The score is the cost of the plan the optimizer returns on the
planning problem (the deterministic belief rollout every method optimises), so the comparison
is of search, not of evaluation noise.

Printed per scenario: for each method, the mean cost with a Student-t 95% interval over the
seeds; and, paired on the seeds, the mean difference from ``random`` with its 95% interval
(negative: better than random), the number of seeds on which the method beat random, and
"clear" when the whole interval of the difference is below zero. The same for the Monte Carlo
``cost_total`` of the returned plan (``evaluation.runs`` noisy executions with the fixed
evaluation seed, as the app scores a run; ``--no-monte-carlo`` skips it). With ``--out`` the
per-run rows (cost, cost_total, rollouts, iterations, starts, status, final std ratio) are
written as CSV and the table next to it (``.txt``).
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

from activeslam.experiments.app import CONF_DIR, build
from activeslam.optimizers.runner import minimize
from activeslam.planning.evaluation import evaluate_plan, evaluation_seed

#: one trace preset per paper scenario (the weights of the paper's trace experiments)
PRESETS = (
    "fig1_trace",
    "fig2_meet",
    "fig5_7_no_landmarks_trace",
    "fig9_10_landmarks_trace",
    "fig11_obstacle",
)


def run_one(
    case: str,
    method: str,
    seed: int,
    budget: int,
    extra=(),
    preset: bool = True,
    monte_carlo: bool = True,
) -> dict:
    """One run; ``case`` is an experiment preset (``preset``) or a scenario name. With
    ``monte_carlo`` the returned plan is also executed ``evaluation.runs`` times under noise
    (the profile's runs, on the noise of (``evaluation.seed``, ``seed``): the same noise for every
    method at one seed), as the
    app scores it: ``cost_total`` is their mean cost.
    """
    choice = f"experiment={case}" if preset else f"scenario={case}"
    overrides = [choice, f"optimizer={method}", "profile=reduced", f"seed={seed}", *extra]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    _, problem, optimizer, _ = build(cfg)
    scenario = f"{cfg.scenario.name} ({case})" if preset else case
    t0 = time.perf_counter()
    result = minimize(
        optimizer, problem, np.random.default_rng(seed), budget={"max_rollouts": budget}
    )
    wall = time.perf_counter() - t0
    hist = result.history
    # the sampling searches' spread (a column of theirs, not a common one): NaN for the others
    std_ratio = (
        float(hist["std_norm"].iloc[-1] / hist["std_norm"].iloc[0])
        if len(hist) and "std_norm" in hist
        else np.nan
    )
    mc = np.nan
    if monte_carlo:
        metrics, _ = evaluate_plan(
            problem,
            result.theta,
            int(cfg.evaluation.runs),
            evaluation_seed(cfg.evaluation.seed, seed),
        )
        mc = float(metrics["cost_total"])
    return {
        "scenario": scenario,
        "method": method,
        "seed": seed,
        "cost": result.cost,
        "cost_total": mc,
        "rollouts": result.rollouts,
        "iterations": result.iterations,
        "starts": int(result.info.get("starts", 1)),
        "status": result.status,
        "std_ratio": std_ratio,
        "wall_time_s": wall,
    }


def interval(x: np.ndarray) -> tuple[float, float]:
    """Mean and the half-width of its Student-t 95% interval."""
    x = np.asarray(x, float)
    if x.size < 2:
        return float(x.mean()), float("nan")
    return float(x.mean()), float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))


def report(rows: pd.DataFrame, baseline: str = "random") -> str:
    """Per scenario and method: mean +- 95% interval of the plan cost (and of the Monte Carlo
    ``cost_total`` when measured), the paired difference from ``baseline`` with its interval,
    the wins, and whether the win is clear (the interval of the difference below zero).
    """
    lines = []
    measures = ["cost"] + (["cost_total"] if rows["cost_total"].notna().any() else [])
    for scenario, block in rows.groupby("scenario", sort=False):
        lines.append(
            f"\n## {scenario}  (budget {int(block['rollouts'].max())} rollouts max, "
            f"{block['seed'].nunique()} seeds)"
        )
        for measure in measures:
            label = "plan cost" if measure == "cost" else "Monte Carlo cost_total"
            lines.append(
                f"{label + ':':24s}{'mean':>10s} {'+-95%':>9s}   "
                f"{'diff vs ' + baseline:>15s} {'+-95%':>9s}  wins  clear  starts  iters"
            )
            base = block[block["method"] == baseline].set_index("seed")[measure]
            for method, sub in block.groupby("method", sort=False):
                mean, half = interval(sub[measure])
                values = sub.set_index("seed")[measure]
                common = values.index.intersection(base.index)
                if method != baseline and len(common):
                    d = values[common] - base[common]
                    dm, dh = interval(d)
                    wins = f"{int((d < 0).sum())}/{len(d)}"
                    clear = "yes" if dm + dh < 0 else "no"
                    diff = f"{dm:15.4g} {dh:9.3g}"
                else:
                    diff, wins, clear = f"{'':15s} {'':9s}", "", ""
                lines.append(
                    f"  {method:22s}{mean:10.5g} {half:9.3g}   {diff}  {wins:>5s} "
                    f"{clear:>5s}  {sub['starts'].mean():6.1f} "
                    f"{sub['iterations'].mean():6.1f}"
                )
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument(
        "--budget", type=int, default=1000, help="rollouts per run (budget.max_rollouts)"
    )
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(100, 110)))
    ap.add_argument(
        "--experiments",
        nargs="+",
        default=list(PRESETS),
        help="experiment presets (default: one trace preset per paper scenario)",
    )
    ap.add_argument(
        "--scenarios",
        nargs="+",
        default=None,
        help="scenarios with the cost YAML's weights, instead of --experiments",
    )
    ap.add_argument("--methods", nargs="+", default=["random", "cem", "cem_paper", "pi2"])
    ap.add_argument("--out", type=Path, default=None, help="write the per-run rows here (CSV)")
    ap.add_argument(
        "--no-monte-carlo",
        action="store_true",
        help="skip the noisy executions of each returned plan (cost_total)",
    )
    ap.add_argument("overrides", nargs="*", help="extra Hydra overrides for every run")
    args = ap.parse_args(argv)
    rows = []
    preset = args.scenarios is None
    for case in args.experiments if preset else args.scenarios:
        for method in args.methods:
            for seed in args.seeds:
                row = run_one(
                    case, method, seed, args.budget, args.overrides, preset, not args.no_monte_carlo
                )
                scenario = row["scenario"]
                rows.append(row)
                print(
                    f"{scenario:22s} {method:10s} seed {seed}: cost {row['cost']:.5g} "
                    f"({row['iterations']} it, {row['status']}, {row['wall_time_s']:.1f}s)",
                    flush=True,
                )
    table = pd.DataFrame(rows)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(args.out, index=False)
    text = report(table)
    print(text)
    if args.out is not None:
        args.out.with_suffix(".txt").write_text(
            f"python benchmarks/compare_planners.py {' '.join(argv or sys.argv[1:])}\n{text}\n"
        )


if __name__ == "__main__":
    main()
