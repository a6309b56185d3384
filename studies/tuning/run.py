"""Equal-budget tuning of each sampler's own hyperparameters, through the sweep machinery.

    python studies/tuning/run.py                          # every sampler of grids.yaml
    python studies/tuning/run.py --optimizers cem,icem --seeds 3 --out DIR

So that no planner wins through its defaults, each sampler's grid (``studies/tuning/grids.yaml``)
runs as Hydra multiruns (``python -m activeslam -m ... optimizer.KEY=v1,v2 seed=...``), one per
tuning preset, all at one rollout budget (``--budget``, the comparison's 1000 by default, the
same for every sampler), ``profile=reduced``. The tuning presets and seeds are disjoint from the
ones the optimizer comparison reports (``studies/paper/experiments.py``: the trace presets,
seeds 0-19): the w = 0 presets of three scenarios, seeds 100-102. A configuration's score is its
``plan_cost`` (the objective the optimizer minimised) ranked among the grid's configurations
within each (preset, seed), averaged over them: ranks, because the presets' costs differ in
scale. The lowest mean rank wins, the first in the grid's order on a tie. A failed job ranks
last.

Writes ``OUT/tuned.yaml`` (``{optimizer: {key: value}}``: what ``python studies/paper/run.py
optimizers --tuned OUT/tuned.yaml`` runs beside the defaults), ``OUT/REPORT.md`` (every
configuration's mean rank and mean cost per preset) and ``OUT/results.csv`` (every job's row).
"""

from __future__ import annotations

import argparse
import itertools
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

REPO = Path(__file__).resolve().parents[2]
GRIDS = Path(__file__).with_name("grids.yaml")
#: presets and seeds the comparison never reports (its presets are the trace-weighted ones)
TUNING_PRESETS = ("fig1_no_trace", "fig4_6_no_landmarks_no_trace", "fig8_landmarks_no_trace")
TUNING_SEEDS = (100, 101, 102)
#: the comparison's budget at the reduced profile (studies/paper/experiments.DEFAULT_BUDGET)
BUDGET = 1000
#: the evaluation is not what is tuned (plan_cost is): few noisy executions, no figures
JOB_OVERRIDES = ("profile=reduced", "evaluation.runs=2", "output.figures=false", "resume=true")


def _value(v) -> str:
    return "null" if v is None else str(v)


def configurations(grid: dict) -> list[dict]:
    """Every combination of the grid's values, in the grid's order."""
    keys = list(grid)
    return [dict(zip(keys, values, strict=True)) for values in itertools.product(*grid.values())]


def sweep_command(option: str, grid: dict, preset: str, seeds, budget: int, folder: Path):
    return [
        sys.executable,
        "-m",
        "activeslam",
        "-m",
        f"experiment={preset}",
        f"optimizer={option}",
        *JOB_OVERRIDES,
        f"budget.max_rollouts={budget}",
        *(f"optimizer.{k}={','.join(_value(v) for v in vals)}" for k, vals in grid.items()),
        f"seed={','.join(str(s) for s in seeds)}",
        f"hydra.sweep.dir={folder}",
    ]


def _same(a, b) -> bool:
    if a is None or (isinstance(a, float) and np.isnan(a)):
        return b is None
    if isinstance(b, (int, float)) and not isinstance(b, bool):
        return isinstance(a, (int, float, np.number)) and float(a) == float(b)
    return a == b


def config_index(table: pd.DataFrame, grid: dict) -> pd.Series:
    """Each row's configuration: its index in :func:`configurations` (-1: none matches)."""
    configs = configurations(grid)

    def which(row) -> int:
        for i, c in enumerate(configs):
            if all(_same(row[f"cfg.optimizer.{k}"], v) for k, v in c.items()):
                return i
        return -1

    return table.apply(which, axis=1)


def rank(table: pd.DataFrame, grid: dict) -> pd.DataFrame:
    """Mean rank of each configuration over (preset, seed), in the grid's order: plan_cost
    ranked within each (preset, seed), a failed or non-finite job last.
    """
    cost = pd.to_numeric(table["plan_cost"], errors="coerce")
    ok = np.isfinite(cost) & (table["status"] == "ok")
    table = table.assign(score=cost.where(ok, np.inf), config=config_index(table, grid))
    table["rank"] = table.groupby(["preset", "seed"])["score"].rank(method="average")
    out = table.groupby("config").agg(
        mean_rank=("rank", "mean"), mean_cost=("score", "mean"), n=("rank", "size")
    )
    return out.reindex(range(len(configurations(grid))))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--optimizers", default=None, help="comma list (default: every grid)")
    ap.add_argument("--seeds", type=int, default=len(TUNING_SEEDS))
    ap.add_argument("--budget", type=int, default=BUDGET)
    ap.add_argument("--out", type=Path, default=REPO / "outputs" / "tuning")
    args = ap.parse_args(argv)
    grids = yaml.safe_load(GRIDS.read_text())
    chosen = args.optimizers.split(",") if args.optimizers else list(grids)
    unknown = [o for o in chosen if o not in grids]
    if unknown:
        print(f"error: --optimizers: {unknown} have no grid in {GRIDS.name}", file=sys.stderr)
        return 2
    seeds = list(range(TUNING_SEEDS[0], TUNING_SEEDS[0] + args.seeds))
    sys.path.insert(0, str(REPO))
    from activeslam.reporting.report import load_results

    tuned, lines, rows = {}, ["# Equal-budget tuning", ""], []
    lines += [
        f"Budget {args.budget} rollouts for every sampler, `profile=reduced`; presets "
        f"{', '.join(TUNING_PRESETS)}; seeds {', '.join(str(s) for s in seeds)}. Score: the "
        "mean rank of `plan_cost` within each (preset, seed); lower is better.",
        "",
    ]
    for option in chosen:
        grid = grids[option]
        frames = []
        for preset in TUNING_PRESETS:
            folder = args.out / option / preset
            cmd = sweep_command(option, grid, preset, seeds, args.budget, folder)
            print(" ".join(cmd[2:]), flush=True)
            subprocess.run(cmd, cwd=REPO, check=False, stdout=subprocess.DEVNULL)
            frames.append(load_results(folder).assign(preset=preset))
        table = pd.concat(frames, ignore_index=True)
        missing = [k for k in grid if f"cfg.optimizer.{k}" not in table]
        if missing:
            print(f"error: {option}: the sweep rows lack cfg.optimizer.{missing}", file=sys.stderr)
            return 1
        ranked = rank(table, grid)
        configs = configurations(grid)
        best = int(ranked["mean_rank"].fillna(np.inf).to_numpy().argmin())  # first on a tie
        tuned[option] = configs[best]
        lines += [f"## {option}", "", "| " + " | ".join(grid) + " | mean rank | mean cost | n |"]
        lines += ["| " + " | ".join("---" for _ in range(len(grid) + 3)) + " |"]
        for i, r in ranked.iterrows():
            cells = [_value(v) for v in configs[int(i)].values()]
            mark = " (tuned)" if i == best else ""
            n = 0 if np.isnan(r.n) else int(r.n)
            lines.append(
                f"| {' | '.join(cells)} | {r.mean_rank:.2f}{mark} | {r.mean_cost:.4f} | {n} |"
            )
        lines.append("")
        rows.append(table.assign(optimizer_option=option))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "tuned.yaml").write_text(yaml.safe_dump(tuned, sort_keys=False))
    (args.out / "REPORT.md").write_text("\n".join(lines) + "\n")
    pd.concat(rows, ignore_index=True).to_csv(args.out / "results.csv", index=False)
    print(f"wrote {args.out / 'tuned.yaml'}, REPORT.md, results.csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
