"""Optimizers at equal compute: every optimizer, same scenarios, same rollout budget, 5 seeds.

    python studies/compare_optimizers.py --budget 2000 --seeds 0 1 2 3 4 \\
        --scenarios single_robot two_robot_landmarks --out studies/out/compare_optimizers

Each (scenario, optimizer, seed) is one app run (``activeslam.app.run``) with
``optimizer.max_rollouts = budget`` and no iteration cap, scored by the same Monte Carlo
evaluation. Writes ``results.parquet`` (one row per run, failures included as rows),
``summary.md`` (final cost mean / std / min / max and wall time per optimizer and scenario) and
``final_cost.png``.
"""

from __future__ import annotations

import argparse
import sys
import traceback
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd
from hydra import compose, initialize_config_dir

from activeslam.app import CONF_DIR, run
from activeslam.results import make_row, write_row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--budget", type=int, default=2000, help="rollouts per run")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--scenarios", nargs="+", default=["single_robot", "two_robot_landmarks"])
    ap.add_argument("--optimizers", nargs="+",
                    default=sorted(p.stem for p in (CONF_DIR / "optimizer").glob("*.yaml")))
    ap.add_argument("--runs", type=int, default=20, help="Monte Carlo evaluation runs")
    ap.add_argument("--out", type=Path, default=Path("studies/out/compare_optimizers"))
    ap.add_argument("overrides", nargs="*", help="extra Hydra overrides for every run")
    args = ap.parse_args(argv)

    rows = []
    args.out.mkdir(parents=True, exist_ok=True)
    for scenario in args.scenarios:
        for optimizer in args.optimizers:
            for seed in args.seeds:
                overrides = [f"scenario={scenario}", f"optimizer={optimizer}", f"seed={seed}",
                             f"optimizer.max_rollouts={args.budget}",
                             "optimizer.max_iterations=null", f"evaluation.runs={args.runs}",
                             "output.figures=false", *args.overrides]
                job = args.out / "runs" / f"{scenario}_{optimizer}_{seed}"
                with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
                    cfg = compose("config", overrides=overrides)
                try:
                    row = run(cfg, job, verbose=False)
                except Exception as exc:  # a failed job is a row, not a gap
                    traceback.print_exc()
                    row = make_row({}, {"scenario": scenario, "optimizer": optimizer},
                                   error=f"{type(exc).__name__}: {exc}")
                    row["seed"] = seed
                    write_row(row, job / "result.parquet")
                rows.append(row)
                print(f"{scenario:22s} {optimizer:8s} seed {seed}: status {row['status']}  "
                      f"cost {row['cost_total']:.6g}  wall {row['wall_time_s']:.1f}s  "
                      f"rollouts {row['rollouts']}", flush=True)
    table = pd.DataFrame(rows)
    table.to_parquet(args.out / "results.parquet", index=False)
    ok = table[table["status"] == "ok"]
    summary = ok.groupby(["scenario", "optimizer"]).agg(
        cost_mean=("cost_total", "mean"), cost_std=("cost_total", "std"),
        cost_min=("cost_total", "min"), cost_max=("cost_total", "max"),
        goal_error=("final_goal_error", "mean"), final_trace=("final_trace", "mean"),
        rollouts=("rollouts", "mean"), wall_time_s=("wall_time_s", "mean"),
        runs=("seed", "count"))
    text = (f"# Optimizers at a common budget of {args.budget} rollouts, seeds {args.seeds}\n\n"
            f"Monte Carlo evaluation: {args.runs} runs. Failed runs: "
            f"{int((table['status'] != 'ok').sum())}.\n\n```\n{summary.to_string()}\n```\n")
    (args.out / "summary.md").write_text(text)
    print(text)
    fig, axes = plt.subplots(1, len(args.scenarios), figsize=(5 * len(args.scenarios), 4),
                             squeeze=False)
    for ax, scenario in zip(axes[0], args.scenarios, strict=True):
        sub = ok[ok["scenario"] == scenario]
        data = [sub[sub["optimizer"] == o]["cost_total"].values for o in args.optimizers]
        ax.boxplot(data, tick_labels=args.optimizers)
        ax.set_yscale("log")
        ax.set_title(f"{scenario} ({args.budget} rollouts)")
        ax.set_ylabel("Monte Carlo cost of the best plan")
    fig.tight_layout()
    fig.savefig(args.out / "final_cost.png", dpi=110)
    print(f"wrote {args.out / 'results.parquet'}, {args.out / 'summary.md'}, "
          f"{args.out / 'final_cost.png'}")
    return 0 if (table["status"] == "ok").all() else 1


if __name__ == "__main__":
    sys.exit(main())
