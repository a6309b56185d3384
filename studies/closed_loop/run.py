"""Open loop against closed loop (issue 20): paired differences over seeds, and its three claims.

    python studies/closed_loop/run.py                      # 5 seeds, writes results/
    python studies/closed_loop/run.py --seeds 10           # seeds 0-9
    python studies/closed_loop/run.py --runs 10            # fewer evaluation runs (faster)
    python studies/closed_loop/run.py --report-only        # rebuild REPORT.md from results.csv

For ``optimizer=cem`` and ``optimizer=icem`` (``--optimizers``) on the presets fig1_trace,
fig2_meet, fig9_10_landmarks_trace and fig11_obstacle at ``profile=reduced``, every seed runs
three times:

* ``open_loop``: plan once on the optimizer's budget, execute ``evaluation.runs`` times;
* ``closed_loop`` at its defaults (``conf/execution/closed_loop.yaml``: a replan every 10 s on
  150 rollouts);
* ``open_loop_equal``: open loop whose one plan gets the rollouts one closed-loop execution
  spent (its initial plan plus its share of the replans, ``rollouts + (rollouts_total -
  rollouts) / evaluation.runs`` of the seed's closed-loop row), as ``budget.max_rollouts`` (and
  no iteration limit): the comparison at equal total rollouts.

The open and closed runs of a seed plan the same initial plan (the same optimizer seed) and
every run executes on the same noise (the evaluation seed pair), so the closed-minus-open
differences are paired per seed; the report checks that the two initial plans' costs are
equal.

The jobs run in this process through the app's own :func:`activeslam.experiments.app.run` (the
row is the app's row, columns in ``docs/results.md``), one after the other: no subprocess
start-up and Hydra composition per job, the compiled rollout kernel loaded once, and no
parallel jobs competing for a 2-core machine. Their folders go to ``--jobs-dir`` (a temporary
folder unless given); ``results/results.csv`` keeps the rows, ``results/REPORT.md`` the
statistics.

Statistics: for each preset and metric, the per-seed difference closed - open, its mean and 95%
Student-t interval over the seeds (:func:`activeslam.reporting.report.t_interval`). The claims
(issue 20, item 5):

Each claim is checked against both open-loop references, per optimizer:

* **goal error**: on every preset the closed loop's mean final goal error is at least 30% below
  the open loop's (``1 - mean closed / mean open >= 0.30``) and the paired interval of the
  difference lies below 0;
* **trace**: on every preset the final trace stays within 10% of the open loop's: the upper end
  of the paired interval of the difference is at most ``0.10 x`` the open loop's mean (a
  non-inferiority margin, so an interval that cannot rule out more than 10% does not hold);
* **no collision** on fig11_obstacle: ``collision_rate = 0`` for every closed-loop seed (every
  evaluation run of every seed), reported with the smallest clearance.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

# ruff: noqa: E402 -- run as a script: the repository goes on sys.path first
import numpy as np
import pandas as pd
from hydra import compose, initialize_config_dir

from activeslam.experiments.app import git_commit, run
from activeslam.experiments.registry import CONF_DIR
from activeslam.reporting.report import t_interval

PRESETS = ("fig1_trace", "fig2_meet", "fig9_10_landmarks_trace", "fig11_obstacle")
MODES = ("open_loop", "closed_loop", "open_loop_equal")
#: the open-loop references the closed loop is compared with (the default, equal rollouts)
REFERENCES = ("open_loop", "open_loop_equal")
OPTIMIZERS = ("cem", "icem")
OBSTACLE_PRESET = "fig11_obstacle"
#: the compared metrics: every preset's, then the obstacle preset's
METRICS = ("final_goal_error", "final_trace", "ate", "final_position_rmse")
OBSTACLE_METRICS = ("min_obstacle_clearance", "collision_rate")
COST_COLUMNS = ("replans", "rollouts_total", "compute_s")
GOAL_REDUCTION = 0.30  # issue 20: at least 30% lower mean final goal error
TRACE_MARGIN = 0.10  # issue 20: final trace no more than 10% above the open loop's
RESULTS = Path(__file__).resolve().parent / "results"


def overrides(
    preset: str, optimizer: str, mode: str, seed: int, runs: int | None, budget: int | None = None
) -> list[str]:
    """The app's overrides of one job (``budget``: ``open_loop_equal``'s rollouts)."""
    out = [
        f"experiment={preset}",
        "profile=reduced",
        f"optimizer={optimizer}",
        f"execution={'closed_loop' if mode == 'closed_loop' else 'open_loop'}",
        f"seed={seed}",
        "output.figures=false",
    ]
    if budget is not None:  # the rollouts alone limit it (not the optimizer's own iterations)
        out += [f"budget.max_rollouts={budget}", "optimizer.max_iterations=null"]
    if runs is not None:
        out.append(f"evaluation.runs={runs}")
    return out


def equal_rollouts(closed: dict) -> int:
    """The rollouts one closed-loop execution spent: its initial plan and its share of the
    replans (a closed-loop row's ``rollouts``, ``rollouts_total``, ``evaluation_runs``).
    """
    replans = (closed["rollouts_total"] - closed["rollouts"]) / closed["evaluation_runs"]
    return int(round(closed["rollouts"] + replans))


def run_jobs(
    seeds: list[int], runs: int | None, jobs_dir: Path, optimizers=OPTIMIZERS
) -> pd.DataFrame:
    """Every (preset, optimizer, seed, mode) job through the app's ``run``; one row each."""
    rows, commit = [], git_commit()  # run() outside a Hydra job leaves the row's git_commit empty
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        for preset in PRESETS:
            for optimizer in optimizers:
                for seed in seeds:
                    closed: dict = {}
                    for mode in MODES:  # the closed loop before the run that copies its rollouts
                        budget = equal_rollouts(closed) if mode == "open_loop_equal" else None
                        args = overrides(preset, optimizer, mode, seed, runs, budget)
                        cfg = compose("config", overrides=args)
                        t0 = time.perf_counter()
                        folder = jobs_dir / preset / optimizer / mode / f"seed={seed}"
                        row = run(cfg, folder, verbose=False)
                        row.update(
                            preset=preset, optimizer=optimizer, mode=mode,
                            job_s=time.perf_counter() - t0,
                        )  # fmt: skip
                        row["git_commit"] = commit
                        rows.append(row)
                        if mode == "closed_loop":
                            closed = row
                        print(
                            f"{preset:24s} {optimizer:5s} {mode:15s} seed {seed}: goal error "
                            f"{row['final_goal_error']:.4f} m, trace {row['final_trace']:.5g}, "
                            f"ate {row['ate']:.4f} m, {row['replans']} replans, "
                            f"{row['rollouts']} rollouts, {row['job_s']:.1f} s",
                            flush=True,
                        )
    return pd.DataFrame(rows)


def paired_table(
    df: pd.DataFrame, preset: str, optimizer: str, reference: str = "open_loop"
) -> pd.DataFrame:
    """Per metric: the ``reference`` (open-loop) and closed means, the paired difference closed -
    reference (mean, 95% interval over seeds, n) and the relative change of the means.
    """
    rows = df[(df["preset"] == preset) & (df["optimizer"] == optimizer)]
    metrics = METRICS + (OBSTACLE_METRICS if preset == OBSTACLE_PRESET else ()) + COST_COLUMNS
    out = []
    for metric in metrics:
        wide = rows.pivot(index="seed", columns="mode", values=metric).astype(float)
        wide = wide[[reference, "closed_loop"]].dropna()
        diff = wide["closed_loop"] - wide[reference]
        mean, lo, hi, n = t_interval(diff.to_numpy())
        base = float(wide[reference].mean())
        out.append(
            {
                "metric": metric,
                "open": base,
                "closed": float(wide["closed_loop"].mean()),
                "diff": mean,
                "lo": lo,
                "hi": hi,
                "n": n,
                "relative": mean / base if base else math.nan,
            }
        )
    return pd.DataFrame(out)


def claims(df: pd.DataFrame) -> list[dict]:
    """The issue's three claims, per optimizer and open-loop reference (and per preset where
    they are per preset).
    """
    out = []
    for optimizer in _present(df, "optimizer", OPTIMIZERS):
        for reference in _present(df, "mode", REFERENCES):
            key = {"optimizer": optimizer, "reference": reference}
            for preset in PRESETS:
                table = paired_table(df, preset, optimizer, reference).set_index("metric")
                goal = table.loc["final_goal_error"]
                reduction = 1.0 - goal["closed"] / goal["open"]
                enough = goal["n"] >= 2
                holds = bool(reduction >= GOAL_REDUCTION and goal["hi"] < 0) if enough else None
                out.append(
                    key
                    | {
                        "claim": "goal error at least 30% lower",
                        "preset": preset,
                        "holds": holds,
                        "numbers": (
                            f"{goal['open']:.4f} -> {goal['closed']:.4f} m ({reduction:.0%} "
                            f"lower); difference {goal['diff']:+.4f} m [{goal['lo']:+.4f}, "
                            f"{goal['hi']:+.4f}], n = {int(goal['n'])}"
                        ),
                    }
                )
                trace = table.loc["final_trace"]
                bound = TRACE_MARGIN * trace["open"]
                holds = bool(trace["hi"] <= bound) if trace["n"] >= 2 else None
                out.append(
                    key
                    | {
                        "claim": "final trace at most 10% above",
                        "preset": preset,
                        "holds": holds,
                        "numbers": (
                            f"{trace['open']:.5g} -> {trace['closed']:.5g} "
                            f"({trace['relative']:+.1%}); difference {trace['diff']:+.3g} "
                            f"[{trace['lo']:+.3g}, {trace['hi']:+.3g}] against the margin "
                            f"{bound:.3g}, n = {int(trace['n'])}"
                        ),
                    }
                )
        mine = df[(df["preset"] == OBSTACLE_PRESET) & (df["optimizer"] == optimizer)]
        closed = mine[mine["mode"] == "closed_loop"]
        rates = closed["collision_rate"].astype(float)
        opened = mine.loc[mine["mode"] == "open_loop", "min_obstacle_clearance"].min()
        out.append(
            {
                "optimizer": optimizer,
                "reference": "-",
                "claim": "no collision",
                "preset": OBSTACLE_PRESET,
                "holds": bool(len(rates) > 0 and rates.notna().all() and (rates == 0).all()),
                "numbers": (
                    f"collision_rate {rates.max():.3g} at most over {len(rates)} seeds x "
                    f"{int(closed['evaluation_runs'].max())} runs; smallest clearance "
                    f"{closed['min_obstacle_clearance'].min():.3f} m (open loop {opened:.3f} m)"
                ),
            }
        )
    return out


def _present(df: pd.DataFrame, column: str, order: tuple[str, ...]) -> list[str]:
    """The values of ``column`` that ``df`` has, in ``order``."""
    have = set(df[column].unique())
    return [v for v in order if v in have]


def _verdict(holds: bool | None) -> str:
    return {True: "holds", False: "does not hold", None: "undetermined"}[holds]


def _g(x: float) -> str:
    return "nan" if not np.isfinite(x) else f"{x:.4g}"


def report(df: pd.DataFrame, note: str = "") -> str:
    """REPORT.md's text."""
    seeds = sorted(int(s) for s in df["seed"].unique())
    runs = sorted(int(r) for r in df["evaluation_runs"].dropna().unique())
    commits = sorted({str(c) for c in df.get("git_commit", pd.Series([""])) if c})
    optimizers = _present(df, "optimizer", OPTIMIZERS)
    references = _present(df, "mode", REFERENCES)
    lines = [
        "# Closed loop against open loop (issue 20)",
        "",
        "Written by `python studies/closed_loop/run.py` (its docstring says what it runs and how "
        "the claims are decided).",
        "",
        f"* {', '.join(f'`optimizer={o}`' for o in optimizers)}, `profile=reduced` (dt = 0.25 "
        f"s), seeds {seeds[0]}-{seeds[-1]} ({len(seeds)}), `evaluation.runs` = "
        f"{', '.join(map(str, runs))} per job.",
        "* closed loop at its defaults (`conf/execution/closed_loop.yaml`): a replan every 10 s "
        "of the executed run, 150 rollouts each; the initial plan on the optimizer's own budget "
        "(3000 rollouts).",
        "* references: `open_loop` (the same initial plan, executed open loop) and "
        "`open_loop_equal` (open loop, its one plan given the rollouts one closed-loop "
        "execution spent: equal total rollouts).",
        "* paired per seed: the same evaluation noise in every mode; differences are closed - "
        "open, mean and 95% Student-t interval over seeds.",
        f"* code: {', '.join(commits) if commits else 'unknown commit'}.",
    ]
    if note:
        lines += ["", note]
    same = []
    for (_, _), rows in df.groupby(["preset", "optimizer"]):
        wide = rows.pivot(index="seed", columns="mode", values="plan_cost")
        same.append(bool(np.allclose(wide["open_loop"], wide["closed_loop"], rtol=0, atol=0)))
    lines += [
        "",
        "Pairing check: the initial plan's cost is equal in open and closed loop on every seed "
        f"of every preset and optimizer: {'yes' if all(same) else 'NO (the rows are not paired)'}.",
        "",
        "## Claims",
        "",
        "| optimizer | against | claim | preset | verdict | numbers |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    found = claims(df)
    for c in found:
        lines.append(
            f"| {c['optimizer']} | {c['reference']} | {c['claim']} | {c['preset']} | "
            f"{_verdict(c['holds'])} | {c['numbers']} |"
        )
    lines.append("")
    for optimizer in optimizers:
        for reference in references:
            for name in ("goal error at least 30% lower", "final trace at most 10% above"):
                verdicts = [
                    c["holds"]
                    for c in found
                    if c["claim"] == name
                    and c["optimizer"] == optimizer
                    and c["reference"] == reference
                ]
                overall = False if False in verdicts else (None if None in verdicts else True)
                lines.append(
                    f"* **{optimizer}, against {reference}: {name}, on every preset: "
                    f"{_verdict(overall)}.**"
                )
    lines += ["", "## Paired differences per preset", ""]
    for optimizer in optimizers:
        for reference in references:
            for preset in PRESETS:
                table = paired_table(df, preset, optimizer, reference)
                lines += [
                    f"### {preset}, {optimizer}, closed loop against {reference}",
                    "",
                    f"| metric | {reference} | closed loop | closed - open | 95% interval | n |",
                    "| --- | --- | --- | --- | --- | --- |",
                ]
                for r in table.itertuples():
                    lines.append(
                        f"| {r.metric} | {_g(r.open)} | {_g(r.closed)} | {_g(r.diff)} | "
                        f"[{_g(r.lo)}, {_g(r.hi)}] | {r.n} |"
                    )
                lines.append("")
    missing = [o for o in OPTIMIZERS if o not in optimizers]
    missing += [m for m in REFERENCES if m not in references]
    if missing or len(seeds) < 10:
        lines += ["## Not measured here", ""]
        if missing:
            lines.append(f"* {', '.join(f'`{m}`' for m in missing)}: the issue asks for them;")
        if len(seeds) < 10:
            lines.append("* 10 seeds (the issue's count): `--seeds 10` runs them.")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python studies/closed_loop/run.py",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 (default 5)")
    ap.add_argument("--runs", type=int, default=None, help="evaluation.runs (default: profile)")
    ap.add_argument("--out", type=Path, default=RESULTS, help="REPORT.md and results.csv here")
    ap.add_argument("--jobs-dir", type=Path, default=None, help="the jobs' folders (temporary)")
    ap.add_argument("--report-only", action="store_true", help="rebuild from OUT/results.csv")
    ap.add_argument("--note", default="", help="a paragraph added to the report's setup")
    ap.add_argument(
        "--optimizers",
        default=",".join(OPTIMIZERS),
        help=f"comma-separated optimizer options (default {','.join(OPTIMIZERS)})",
    )
    args = ap.parse_args(argv)
    if args.seeds < 2:
        ap.error("--seeds: expected at least 2 (an interval needs two seeds)")
    args.out.mkdir(parents=True, exist_ok=True)
    if args.report_only:
        df = pd.read_csv(args.out / "results.csv")
    else:
        seeds = list(range(args.seeds))
        optimizers = tuple(o.strip() for o in args.optimizers.split(",") if o.strip())
        if unknown := [o for o in optimizers if o not in OPTIMIZERS]:
            ap.error(f"--optimizers: expected some of {', '.join(OPTIMIZERS)}, got {unknown}")
        if args.jobs_dir is None:
            with tempfile.TemporaryDirectory(prefix="closed_loop_") as tmp:
                df = run_jobs(seeds, args.runs, Path(tmp), optimizers)
        else:
            df = run_jobs(seeds, args.runs, args.jobs_dir, optimizers)
        bad = df[df["status"] != "ok"]
        if len(bad):
            print(f"error: {len(bad)} jobs did not end ok", file=sys.stderr)
        keep = ["preset", "optimizer", "mode", "seed", "status", "job_s", *df.columns]
        df = df[list(dict.fromkeys(keep))]
        df.to_csv(args.out / "results.csv", index=False)
    text = report(df, args.note)
    (args.out / "REPORT.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
