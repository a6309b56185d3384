"""Ablation report of a sweep: ``python -m activeslam.report DIR`` writes ``DIR/report.md``.

Input: the sweep's table ``DIR/results.parquet`` (one row per job,
:mod:`activeslam.reporting.results` plus the sweep columns ``status``, ``error_type``,
``overrides``, ``run_dir``, ``job``), or, when the table is absent, the rows of the job folders
below ``DIR`` (:func:`load_results`; a job folder with a ``.hydra/`` record but no
``result.parquet`` is a ``missing`` job).

Output (``--out``, default ``DIR``): ``report.md``, the same report as one self-contained
page ``report.html`` (:mod:`activeslam.reporting.html`), the tables ``comparisons.csv``,
``curves.csv``, ``targets.csv`` and ``profiles.csv``, and the figures in ``report_figures/``:

* **What was used and left out.** The jobs that are not ok, the non-finite values of each
  metric among the ok jobs, the jobs without a history, each comparison table's reference and
  how many comparisons its Holm correction covers.

* **Factors.** A factor is a column whose value varies across the ok rows: one of the group
  choices (``scenario``, ``estimator``, ``cost``, ``optimizer``) or a ``cfg.<key>`` value that is
  not already fixed by the group choices (``cfg.optimizer.population`` changes with
  ``optimizer=cem,casadi`` but is no factor of its own there; it is one in
  ``optimizer.population=10,20``). ``seed`` is the replication, never a factor. ``--factors``
  names them instead (``cost.w_trace`` is short for ``cfg.cost.w_trace``).
* **Factor tables.** For each factor level, the mean and a 95% confidence interval over seeds
  of each metric. The interval is Student's t on the *seed means*: for each seed the metric is
  first averaged over the level's rows of that seed (the other factors' levels), then
  ``mean +- t_{0.975, n-1} s / sqrt(n)`` over the ``n`` seeds. Seeds are the independent
  replications (each seeds the optimizer), while rows of one seed share that seed, so the
  seed is the unit. With one seed the table says ``n=1`` and gives no interval.
* **NEES.** A row's ``nees`` is the mean over its ``M = evaluation_runs`` Monte Carlo runs of
  the final-state NEES, each chi-square with ``n = nees_dof`` degrees of freedom for a
  consistent filter, so ``M * nees ~ chi2(M n)``: the two-sided 95% band of one row is
  ``chi2.ppf([0.025, 0.975], M n) / M`` (Bar-Shalom et al., *Estimation with Applications to
  Tracking and Navigation*, sec. 5.4). The table gives ``n``, that band and how many rows fall
  inside it.
* **Paired comparisons against a reference** (:mod:`activeslam.reporting.compare`). A problem
  (the scenario, or the experiment preset where presets vary) is a stratum, never pooled: the
  factor tables are per problem, and each level of a factor is compared with the factor's
  reference level (``--reference optimizer=cem``; default ``random`` for the optimizer when
  present, else the first level) within one problem and one combination of the other factors'
  levels, over the seeds: n, the mean difference with its Student-t 95% interval, the paired
  t-test and Wilcoxon p-values, the Holm-adjusted p-value over the table's comparisons, wins,
  ties and losses. The rows are also written to ``comparisons.csv``.
* **Budget curves.** Best cost against rollouts from each job's ``history.parquet``, one panel
  per problem, one line per optimizer (and the other factors): the mean over seeds with its
  Student-t 95% interval on a common log-spaced rollout grid
  (:func:`activeslam.reporting.compare.budget_curves`), also in ``curves.csv``. A job's
  best-so-far comes from its history rows only: held between rows and after its last one,
  undefined before its first.
* **Rollouts to target, data and performance profiles** (:mod:`activeslam.reporting.profiles`).
  From the same histories: per problem and optimizer the expected rollouts (ERT, with a
  bootstrap interval over seeds) to close 50% and 90% of the gap from the problem's floor to
  its best known cost (``targets.csv``); across two or more problems, More & Wild's data
  profiles and Dolan & More's performance profiles at those targets (``profiles.csv``). A
  problem there is the problem columns and every factor that is no optimizer setting.
* **Plan overlays.** Per scenario, the noise-free best plans (``trajectory.npz``) of the runs
  on one map, one colour per level of ``--overlay`` (default: the first factor other than
  ``scenario``); each level's lowest-cost run bold, the others thin.
* **Failures.** Every row whose status is not ``ok``: status, error type, message, overrides.

Bad input (no table and no job rows, an unknown factor or metric) is an error naming the
argument, exit status 2, and nothing is written. The report itself is written to a temporary
folder and moved into place at the end, so a crash never leaves half a report.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike
from omegaconf import OmegaConf
from scipy import stats

from activeslam.reporting import compare as cmp
from activeslam.reporting import profiles
from activeslam.reporting.compare import level as _level
from activeslam.reporting.compare import sort_key as _sort_key
from activeslam.reporting.html import markdown_to_html
from activeslam.reporting.results import GROUPS

#: metrics of the factor tables, in this order, with their meaning for the reader
TABLE_METRICS = {
    "cost_total": "Monte Carlo mean of the planning cost (goal + uncertainty + control)",
    "final_goal_error": "distance of the final position to the target, m (mean over runs/robots)",
    "final_trace": "trace of the final covariance (robots and landmarks)",
    "final_position_rmse": "RMS error of the estimated final robot positions, m",
    "nees": "normalised estimation error squared of the final state (see the NEES section)",
    "landmark_sightings": "robot-to-landmark sightings per run",
    "robot_sightings": "robot-to-robot sightings per run",
    "rollouts": "belief rollouts the optimizer spent (its compute budget)",
    "wall_time_s": "optimizer wall time, s",
}
#: columns that say how or when a job ran, never what was compared
BOOKKEEPING = {
    "run_dir",
    "started_at",
    "job",
    "overrides",
    "experiment",
    "status",
    "error",
    "error_type",
    "seed",
    "config_hash",
    "activeslam_version",
    "git_commit",
    "finished_at",
}
#: top-level config keys that change how a job runs or what it draws, not its result
RUN_KEYS = {"hydra", "resume", "threads", "output"}
CONFIDENCE = 0.95
#: budget-curve panels (one per problem) side by side before the next row
PANELS_PER_ROW = 2
#: a factor level drawn in the overlays: at most this many runs per level
OVERLAY_RUNS = 10
FIGURES = "report_figures"
COMPARISONS = "comparisons.csv"
CURVES = "curves.csv"
TARGETS_CSV = "targets.csv"
PROFILES = "profiles.csv"
HTML = "report.html"
#: the tables written next to report.md
TABLES = (COMPARISONS, CURVES, TARGETS_CSV, PROFILES)
PALETTE = (
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:red",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:gray",
    "tab:olive",
    "tab:cyan",
)


class ReportError(ValueError):
    """Bad input to the report; the message names the argument."""


# ---------------------------------------------------------------------------------- loading
def load_results(sweep_dir: Path | str) -> pd.DataFrame:
    """The sweep's table: ``DIR/results.parquet``, or else the job folders' rows.

    Without the table, every ``result.parquet`` below ``DIR`` is one row (its folder becomes
    ``run_dir`` and ``job`` where the row lacks them), and every folder holding a ``.hydra/``
    record but no ``result.parquet`` is a ``status = missing`` row with the overrides Hydra
    recorded. Rows of different optimizers may carry different columns: the union is kept.

    Raises:
        ReportError: ``DIR`` is not a folder, or holds neither a table nor any job row.
    """
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise ReportError(f"DIR: {sweep_dir} is not a folder")
    table = sweep_dir / "results.parquet"
    if table.is_file():
        return pd.read_parquet(table)
    rows = []
    for path in sorted(sweep_dir.rglob("result.parquet")):
        frame = pd.read_parquet(path)
        for column, value in (
            ("run_dir", str(path.parent)),
            ("job", str(path.parent.relative_to(sweep_dir))),
        ):
            if column not in frame or frame[column].fillna("").astype(str).eq("").all():
                frame[column] = value  # a row written outside Hydra knows no folder of its own
        if "overrides" not in frame:
            frame["overrides"] = _hydra_overrides(path.parent)
        rows.append(frame)
    done = {Path(p).parent for p in sweep_dir.rglob("result.parquet")}
    for hydra_dir in sorted(sweep_dir.rglob(".hydra")):
        job_dir = hydra_dir.parent
        if job_dir not in done and (hydra_dir / "overrides.yaml").is_file():
            rows.append(
                pd.DataFrame(
                    [
                        {
                            "status": "missing",
                            "error": "the job left no result.parquet",
                            "error_type": "",
                            "overrides": _hydra_overrides(job_dir),
                            "run_dir": str(job_dir),
                            "job": str(job_dir.relative_to(sweep_dir)),
                        }
                    ]
                )
            )
    if not rows:
        raise ReportError(
            f"DIR: {sweep_dir} has no results.parquet and no job folder with a "
            "result.parquet (run `python -m activeslam.collect DIR` or point at "
            "a sweep folder)"
        )
    rows = [r.astype(object) for r in rows]
    return pd.concat(rows, ignore_index=True, sort=False)


def _hydra_overrides(job_dir: Path) -> str:
    """The job's command-line overrides as Hydra recorded them, space-separated."""
    path = job_dir / ".hydra" / "overrides.yaml"
    try:
        overrides = OmegaConf.to_container(OmegaConf.load(path)) if path.is_file() else []
    except Exception:  # noqa: BLE001 (an unreadable record only loses the overrides text)
        return ""
    return " ".join(str(o) for o in overrides) if isinstance(overrides, list) else ""


def job_folder(row: pd.Series, sweep_dir: Path) -> Path:
    """A row's job folder: its ``run_dir``, or ``DIR/<job>`` when the sweep folder was moved."""
    run_dir = Path(str(row.get("run_dir", "") or ""))
    if str(run_dir) and run_dir.is_dir():
        return run_dir
    return Path(sweep_dir) / str(row.get("job", "") or "")


# -------------------------------------------------------------------------------- factors
def _levels(ok: pd.DataFrame, factor: str) -> list[str]:
    return sorted(ok[factor].map(_level).unique(), key=_sort_key)


def detect_factors(ok: pd.DataFrame) -> list[str]:
    """Varied columns of the ok rows: group choices first, then ``cfg.*`` values that the
    varied group choices do not already determine (see the module docstring).
    """
    groups = [g for g in GROUPS if g in ok and ok[g].map(_level).nunique() > 1]
    factors = list(groups)
    keys = ok[groups].map(_level) if groups else None
    for column in sorted(c for c in ok.columns if c.startswith("cfg.")):
        if column.split(".", 1)[1].split(".")[0] in RUN_KEYS:
            continue
        values = ok[column].map(_level)
        if values.nunique() <= 1:
            continue
        if keys is not None:
            within = values.groupby([keys[g] for g in groups]).nunique()
            if (within <= 1).all():
                continue  # fixed by the group choices (e.g. cfg.optimizer.* with optimizer)
        factors.append(column)
    return factors


def resolve_factors(table: pd.DataFrame, names: str | None) -> list[str]:
    """``--factors a,b`` -> column names; ``None``: detected. Raises ``ReportError``."""
    ok = table[table["status"] == "ok"]
    if names is None:
        return detect_factors(ok)
    out = []
    for name in (n.strip() for n in names.split(",")):
        if not name:
            continue
        column = name if name in table else f"cfg.{name}"
        if name == "seed":
            raise ReportError(
                "--factors: 'seed' is the replication over which intervals are taken, not a factor"
            )
        if column not in table or column in BOOKKEEPING:
            known = [g for g in GROUPS if g in table] + sorted(
                c[4:] for c in table.columns if c.startswith("cfg.")
            )
            raise ReportError(
                f"--factors: unknown column {name!r}; choose among "
                f"{', '.join(known[:40])}{' ...' if len(known) > 40 else ''}"
            )
        out.append(column)
    if not out:
        raise ReportError("--factors: expected a comma-separated list of column names")
    return out


def _short(level: str, width: int = 40) -> str:
    """A level as a table header shows it (a JSON list can be long); identity keeps it whole."""
    return level if len(level) <= width else level[: width - 3] + "..."


def _label(factor: str) -> str:
    return factor.removeprefix("cfg.")


# ---------------------------------------------------------------------------------- stats
def t_interval(values: ArrayLike) -> tuple[float, float, float, int]:
    """``(mean, lower, upper, n)`` of the finite values: Student-t, 95%; NaN bounds if n < 2."""
    x = np.asarray(values, float)
    x = x[np.isfinite(x)]
    n = x.size
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    mean = float(x.mean())
    if n < 2:
        return mean, math.nan, math.nan, 1
    half = float(stats.t.ppf(0.5 + CONFIDENCE / 2, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return mean, mean - half, mean + half, n


def seed_means(rows: pd.DataFrame, metric: str) -> pd.Series:
    """Mean of ``metric`` per seed over ``rows`` (finite values only)."""
    values = pd.to_numeric(rows[metric], errors="coerce").astype(float)
    values = values.where(np.isfinite(values))
    return values.groupby(rows["seed"].map(_level)).mean().dropna()


def nees_band(dof: float, runs: float) -> tuple[float, float]:
    """Two-sided 95% band of the mean NEES over ``runs`` runs of a ``dof``-dimensional state."""
    k = float(dof) * float(runs)
    lo, hi = stats.chi2.ppf([0.5 - CONFIDENCE / 2, 0.5 + CONFIDENCE / 2], k)
    return float(lo / runs), float(hi / runs)


def _fmt(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x != 0 and (abs(x) >= 1e5 or abs(x) < 1e-3):
        return f"{x:.3e}"
    return f"{x:.4g}"


def _cell(values: ArrayLike) -> str:
    """``mean [lower, upper] (n=..)`` of seed means, with a note of non-finite values."""
    mean, lo, hi, n = t_interval(values)
    if n == 0:
        return "n/a"
    if n == 1:
        return f"{_fmt(mean)} (n=1)"
    return f"{_fmt(mean)} [{_fmt(lo)}, {_fmt(hi)}] (n={n})"


def _md_escape(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(_md_escape(h) for h in header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(_md_escape(c) for c in row) + " |" for row in rows]
    return out


# -------------------------------------------------------------------------------- sections
def factor_table(ok: pd.DataFrame, factor: str, metrics: list[str]) -> list[str]:
    """Markdown lines: per level of ``factor``, each metric's mean over seeds with its interval.

    Each level's cells are computed from that level's rows only; infinite values are left out
    and counted, and a first row gives the rows (and seeds) per level.
    """
    levels = _levels(ok, factor)
    level_of = ok[factor].map(_level)
    header = ["metric"] + [f"{_label(factor)} = {_short(lv)}" for lv in levels]
    rows = []
    for metric in metrics:
        if metric not in ok:
            continue
        cells = []
        for lv in levels:
            sel = ok[level_of == lv]
            cell = _cell(seed_means(sel, metric))
            raw = pd.to_numeric(sel[metric], errors="coerce").astype(float)
            n_inf = int(np.isinf(raw).sum())
            if n_inf:
                cell += f"; {n_inf} row(s) inf, left out"
            cells.append(cell)
        rows.append([metric] + cells)
    counts = ["rows (seeds)"] + [
        f"{int((level_of == lv).sum())} ({ok[level_of == lv]['seed'].nunique()})" for lv in levels
    ]
    return _table(header, [counts] + rows)


def nees_section(ok: pd.DataFrame, factors: list[str]) -> list[str]:
    """Markdown lines: the NEES per combination of ``factors`` against its 95% chi-square band.

    Each row's band comes from its ``nees_dof`` and ``evaluation_runs``; the table gives the
    mean over seeds, the expected ``n`` and how many rows fall inside their band.
    """
    if "nees" not in ok or "nees_dof" not in ok or "evaluation_runs" not in ok:
        return ["The table has no `nees` / `nees_dof` / `evaluation_runs` columns."]
    nees = pd.to_numeric(ok["nees"], errors="coerce").astype(float)
    dof = pd.to_numeric(ok["nees_dof"], errors="coerce").astype(float)
    runs = pd.to_numeric(ok["evaluation_runs"], errors="coerce").astype(float)
    bands = [
        nees_band(d, m)
        if np.isfinite(d) and np.isfinite(m) and m > 0 and d > 0
        else (math.nan, math.nan)
        for d, m in zip(dof, runs, strict=True)
    ]
    lo = np.array([b[0] for b in bands])
    hi = np.array([b[1] for b in bands])
    inside = (nees >= lo) & (nees <= hi)
    keys = [ok[f].map(_level) for f in factors] if factors else [pd.Series("all", ok.index)]
    frame = pd.DataFrame(
        {
            "nees": nees,
            "dof": dof,
            "runs": runs,
            "lo": lo,
            "hi": hi,
            "inside": inside,
            "valid": np.isfinite(nees) & np.isfinite(lo),
        }
    )
    header = [_label(f) for f in factors] if factors else ["rows"]
    header += [
        "NEES mean over seeds [95% t]",
        "expected n",
        "95% chi2 band of one row",
        "rows inside band",
    ]
    out_rows = []
    for key, group in frame.groupby(keys, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        sub = ok.loc[group.index]
        d = group["dof"].dropna().unique()
        band = "n/a"
        if group["valid"].any():
            band = f"[{_fmt(group['lo'].min())}, {_fmt(group['hi'].max())}]"
            if group["runs"].nunique() > 1:
                band += " (runs differ: widest)"
        out_rows.append(
            [
                *key,
                _cell(seed_means(sub, "nees")),
                ", ".join(_fmt(float(v)) for v in d) or "n/a",
                band,
                f"{int(group['inside'].sum())}/{int(group['valid'].sum())}",
            ]
        )
    return _table(header, out_rows)


def comparisons_section(
    ok: pd.DataFrame,
    factors: list[str],
    metrics: list[str],
    references: dict[str, str],
    csv: Path,
    used: list[str] | None = None,
) -> list[str]:
    """Markdown lines of the comparisons against each factor's reference, per problem; the
    rows go to ``csv`` (:data:`activeslam.reporting.compare.COLUMNS` after the strata). One
    line per table (its reference, the comparisons its Holm correction covers, the seed
    values it left out) is appended to ``used``.
    """
    problems = cmp.problem_columns(ok)
    md = [
        (
            "Each level of a factor is compared with the factor's reference level within one "
            "problem"
            + (f" ({', '.join(f'`{c}`' for c in problems)})" if problems else "")
            + " and one combination of the other factors' levels; the unit is the seed, so n "
            "is the number of seeds where both values are finite. `level - reference`: the "
            "mean paired difference with its 95% Student-t interval, the paired t-test and "
            "Wilcoxon signed-rank p-values (Wilcoxon from 6 pairs on), the t-test p-value "
            "Holm-adjusted over the comparisons of the table, and wins/ties/losses (a win: "
            "the level is lower, better for costs, errors and traces). Problems are never "
            "compared with each other, and no comparison pools them."
        ),
        "",
    ]
    frames = []
    for factor in factors:
        if factor in problems:
            continue  # a stratum: scenario A against scenario B means nothing
        levels = _levels(ok, factor)
        if len(levels) < 2:
            continue
        ref = references.get(factor) or cmp.default_reference(factor, levels)
        how = "chosen with --reference" if factor in references else "the default"
        for metric in metrics:
            if metric not in ok:
                continue
            tab = cmp.compare(ok, factor, factors, metric, ref)
            if tab.empty:
                continue
            frames.append(tab)
            strata = [c for c in tab.columns if c not in (*cmp.COLUMNS, cmp.LEFT_OUT)]
            family = int(np.isfinite(tab["p_holm"].to_numpy(float)).sum())
            dropped = int(tab["left_out"].sum())
            if used is not None:
                used.append(
                    f"`{_label(factor)}` on `{metric}`: reference `{ref}` ({how}); "
                    f"{len(tab)} comparison(s), the Holm correction covering the {family} "
                    f"with a p-value; {dropped} seed value(s) left out (non-finite or missing)."
                )
            md += [
                f"### {_label(factor)}: {metric}, against {ref}",
                "",
                f"Reference `{_label(factor)} = {ref}` ({how}); the Holm correction covers "
                f"{family} comparison(s)"
                + (f"; {dropped} seed value(s) left out (non-finite or missing)" if dropped else "")
                + ".",
                "",
            ]
            md += _table(
                [
                    *(_label(c) for c in strata),
                    "level - reference",
                    "n",
                    "mean difference [95% t]",
                    "t-test p",
                    "Wilcoxon p",
                    "Holm p",
                    "wins / ties / losses",
                ],
                [
                    [
                        *(str(r[c]) for c in strata),
                        f"{r['level']} - {r['reference']}",
                        str(r["n"]),
                        _fmt(r["mean_diff"])
                        + (
                            f" [{_fmt(r['ci_low'])}, {_fmt(r['ci_high'])}]"
                            if np.isfinite(r["ci_low"])
                            else ""
                        ),
                        _fmt(r["p_t"]),
                        _fmt(r["p_wilcoxon"]) if r["n"] >= cmp.WILCOXON_MIN else "n/a (n < 6)",
                        _fmt(r["p_holm"]),
                        f"{r['wins']} / {r['ties']} / {r['losses']}",
                    ]
                    for _, r in tab.iterrows()
                ],
            ) + [""]
    if not frames:
        md += ["No factor has two levels with ok jobs: nothing to compare.", ""]
    table = (
        pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=list(cmp.COLUMNS))
    )
    strata = [c for c in table.columns if c not in (*cmp.COLUMNS, cmp.LEFT_OUT)]
    table[[*strata, *cmp.COLUMNS]].to_csv(csv, index=False)
    return md


def solver_factors(factors: Sequence[str]) -> list[str]:
    """The factors that define a solver: the optimizer and its own settings (``optimizer.*``,
    ``budget.*``); every other factor is part of the problem (a cost weight, an estimator).
    """
    extra = [f for f in factors if f.startswith(("cfg.optimizer.", "cfg.budget."))]
    return ["optimizer", *(f for f in extra if f != "optimizer")]


def problem_strata(ok: pd.DataFrame, factors: Sequence[str]) -> list[str]:
    """The columns that name a problem of the budget curves and profiles: the varying problem
    columns (or ``scenario``), then the factors that are no solver factor.
    """
    problems = cmp.problem_columns(ok) or (["scenario"] if "scenario" in ok else [])
    solvers = solver_factors(factors)
    return [*problems, *(f for f in factors if f not in problems and f not in solvers)]


def read_histories(
    ok: pd.DataFrame, factors: Sequence[str], sweep_dir: Path, notes: list[str]
) -> tuple[list[str], list[str], list[profiles.Run]]:
    """``(problem columns, solver columns, runs)``: every ok job's ``history.parquet``
    (``rollouts``, ``best``) as a :class:`~activeslam.reporting.profiles.Run`; the jobs without
    a usable history are named in ``notes``.
    """
    strata = problem_strata(ok, factors)
    solvers = [f for f in solver_factors(factors) if f in ok]
    runs, missing = [], []
    for _, row in ok.iterrows():
        hist_path = job_folder(row, sweep_dir) / "history.parquet"
        try:
            hist = pd.read_parquet(hist_path, columns=["rollouts", "best"])
        except (OSError, ValueError, KeyError):
            missing.append(str(row.get("job", row.get("run_dir", "?"))))
            continue
        hist = hist.dropna()
        if hist.empty:
            missing.append(str(row.get("job", "?")))
            continue
        runs.append(
            profiles.Run(
                tuple(_level(row.get(c, "-")) for c in strata),
                tuple(_level(row.get(c, "-")) for c in solvers),
                _level(row.get("seed")),
                hist["rollouts"].to_numpy(float),
                hist["best"].to_numpy(float),
            )
        )
    if missing:
        notes.append(
            f"Budget curves, rollouts-to-target and profiles: no usable `history.parquet` for "
            f"{len(missing)} ok job(s), left out: "
            f"{', '.join(missing[:10])}{' ...' if len(missing) > 10 else ''}."
        )
    return strata, solvers, runs


def _where(columns: Sequence[str], key: Sequence[str]) -> str:
    return ", ".join(f"{_label(c)} = {v}" for c, v in zip(columns, key, strict=True)) or "all"


def _solver_label(columns: Sequence[str], key: Sequence[str]) -> str:
    return ", ".join(f"{_label(c)}={v}" for c, v in zip(columns, key, strict=True)) or "all runs"


def convergence_figure(
    strata: list[str],
    solvers: list[str],
    runs: list[profiles.Run],
    path: Path,
    csv: Path | None = None,
) -> Path | None:
    """Budget curves: the mean best cost so far against rollouts with its 95% interval over
    seeds (:func:`activeslam.reporting.compare.budget_curves`), one panel per problem, one line
    per solver (the optimizer and its own factors), log-scaled rollouts; the numbers go to
    ``csv`` (``curves.csv``: the problem columns, the solver columns other than the optimizer,
    then :data:`activeslam.reporting.compare.CURVE_COLUMNS`).
    """
    import matplotlib.pyplot as plt

    extra = [c for c in solvers if c != "optimizer"]
    columns = [*strata, *extra, *cmp.CURVE_COLUMNS]
    groups: dict[tuple[tuple[str, ...], tuple[str, ...]], list[Any]] = {}
    for run in runs:
        groups.setdefault((run.problem, run.solver), []).append((run.rollouts, run.best))
    if not groups:
        if csv is not None:
            pd.DataFrame(columns=columns).to_csv(csv, index=False)
        return None
    keys = sorted({k for k, _ in groups})
    labels = sorted({s for _, s in groups}, key=lambda s: [_sort_key(v) for v in s])
    ncols = min(len(keys), PANELS_PER_ROW)
    nrows = -(-len(keys) // ncols)
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(6 * ncols, 4.5 * nrows), squeeze=False, layout="constrained"
    )
    for ax in axes.flat[len(keys) :]:
        ax.set_visible(False)
    tables = []
    for ax, key in zip(axes.flat, keys, strict=False):
        positive = True
        for i, solver in enumerate(labels):
            if (key, solver) not in groups:
                continue
            curve = cmp.budget_curves(groups[key, solver])
            named = dict(zip(solvers, solver, strict=True))
            tables.append(curve.assign(**dict(zip(strata, key, strict=True)), **named))
            color = PALETTE[i % len(PALETTE)]
            n = len(groups[key, solver])
            ax.plot(
                curve["rollouts"],
                curve["mean_best"],
                color=color,
                lw=1.8,
                label=f"{_solver_label(solvers, solver)} ({n} runs)",
            )
            if n > 1:
                ax.fill_between(
                    curve["rollouts"],
                    curve["ci_low"],
                    curve["ci_high"],
                    color=color,
                    alpha=0.2,
                    lw=0,
                )
            finite = curve[["mean_best", "ci_low"]].to_numpy(float)
            finite = finite[np.isfinite(finite)]
            positive &= bool(finite.size == 0 or finite.min() > 0)
        if positive:
            ax.set_yscale("log")
        ax.set_xscale("log")
        ax.set_title(_where(strata, key), fontsize=9)
        ax.set_xlabel("rollouts (log)")
        ax.set_ylabel("best planning cost so far" + (" (log)" if positive else ""))
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    if csv is not None:
        pd.concat(tables, ignore_index=True)[columns].to_csv(csv, index=False)
    return path


def _ert_text(row: pd.Series) -> str:
    """``ERT [low, high] (k/n reached)``."""
    if row["reached"] == 0:
        return f"not reached (0/{row['n']})"
    text = _fmt(row["ert"])
    if np.isfinite(row["ci_low"]):
        text += f" [{_fmt(row['ci_low'])}, {_fmt(row['ci_high'])}]"
    return text + f" ({row['reached']}/{row['n']} reached)"


def targets_section(
    strata: list[str], solvers: list[str], runs: list[profiles.Run], csv: Path
) -> list[str]:
    """Markdown lines: rollouts-to-target per problem and solver
    (:func:`activeslam.reporting.profiles.rollouts_to_target`); the rows go to ``csv``.
    """
    table = profiles.rollouts_to_target(runs)
    columns = [*strata, *solvers, *profiles.TARGET_COLUMNS]
    if table.empty:
        pd.DataFrame(columns=columns).to_csv(csv, index=False)
        return ["No problem with a gap between its floor and its best known cost.", ""]
    flat = table.drop(columns=["problem", "solver"])
    flat[strata] = pd.DataFrame(table["problem"].tolist(), index=table.index)
    flat[solvers] = pd.DataFrame(table["solver"].tolist(), index=table.index)
    flat[columns].to_csv(csv, index=False)
    md = []
    for key, sub in table.groupby("problem", sort=True):
        first = sub.iloc[0]
        md += [
            f"### {_where(strata, key)}",
            "",
            f"Floor {_fmt(first['floor'])} (the worst first history row), best known "
            f"{_fmt(first['best_known'])}; targets: "
            + ", ".join(
                f"{t:.0%} of the gap = {_fmt(c)}"
                for t, c in sub.groupby("target")["target_cost"].first().items()
            )
            + ".",
            "",
        ]
        rows = []
        for solver, by in sub.groupby("solver", sort=False):
            cells = {t: _ert_text(r) for t, (_, r) in zip(by["target"], by.iterrows(), strict=True)}
            rows.append(
                [_solver_label(solvers, solver)] + [cells.get(t, "n/a") for t in profiles.TARGETS]
            )
        md += _table(
            ["solver"]
            + [f"rollouts to {t:.0%} of the gap: ERT [95% bootstrap]" for t in profiles.TARGETS],
            rows,
        ) + [""]
    return md


def profiles_figure(
    solvers: list[str],
    runs: list[profiles.Run],
    path: Path,
    csv: Path,
) -> tuple[Path | None, str]:
    """Data and performance profiles across the problems (a 2 x targets grid), the numbers in
    ``csv`` (the solver columns, then :data:`activeslam.reporting.profiles.PROFILE_COLUMNS`).
    Returns ``(figure or None, why there is none)``: profiles need two or more problems and
    two or more solvers.
    """
    import matplotlib.pyplot as plt

    table = profiles.profiles(runs)
    problems = {r.problem for r in runs}
    solver_keys = sorted({r.solver for r in runs}, key=lambda s: [_sort_key(v) for v in s])
    why = ""
    if len(problems) < 2:
        why = f"the sweep has {len(problems)} problem(s) with a history; profiles need two or more"
    elif len(solver_keys) < 2:
        why = "one solver ran; profiles compare two or more"
    elif table.empty:
        why = "no problem has a gap between its floor and its best known cost"
    if why:
        pd.DataFrame(columns=[*solvers, *profiles.PROFILE_COLUMNS]).to_csv(csv, index=False)
        return None, why
    flat = table.drop(columns=["solver"])
    flat[solvers] = pd.DataFrame(table["solver"].tolist(), index=table.index)
    flat[[*solvers, *profiles.PROFILE_COLUMNS]].to_csv(csv, index=False)
    targets = sorted(set(table["target"]))
    fig, axes = plt.subplots(
        2, len(targets), figsize=(5.5 * len(targets), 8), squeeze=False, layout="constrained"
    )
    for row, (name, xlabel) in enumerate(
        (("data", "rollouts (log)"), ("performance", "ratio to the fastest, tau (log)"))
    ):
        for col, target in enumerate(targets):
            ax = axes[row, col]
            sub = table[(table["profile"] == name) & (table["target"] == target)]
            for i, solver in enumerate(solver_keys):
                line = sub[sub["solver"] == solver]
                if line.empty:
                    continue
                ax.step(
                    line["x"],
                    line["fraction"],
                    where="post",
                    color=PALETTE[i % len(PALETTE)],
                    lw=1.8,
                    label=_solver_label(solvers, solver),
                )
            ax.set_xscale("log")
            ax.set_ylim(-0.02, 1.02)
            ax.set_xlabel(xlabel)
            ax.set_ylabel(
                "share of problems solved"
                if name == "data"
                else "share of problems within tau of the fastest"
            )
            ax.set_title(
                f"{name} profile, target: {target:.0%} of the gap "
                f"({int(sub['problems'].max()) if len(sub) else 0} problems)",
                fontsize=9,
            )
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=7, loc="upper left")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path, ""


def overlay_figures(
    ok: pd.DataFrame, factor: str | None, out_dir: Path, rel: str, notes: list[str], sweep_dir: Path
) -> list[tuple[str, str]]:
    """One plan-overlay PNG per scenario; returns ``(scenario, relative path)``."""
    from activeslam.reporting import plotting

    out = []
    missing = []
    scen_col = ok["scenario"].map(_level) if "scenario" in ok else pd.Series("-", ok.index)
    for scen in sorted(scen_col.unique(), key=_sort_key):
        rows = ok[scen_col == scen]
        levels = _levels(rows, factor) if factor else ["all runs"]
        level_of = rows[factor].map(_level) if factor else pd.Series("all runs", rows.index)
        plans: list[Any] = []
        base: dict[str, Any] | None = None
        for i, lv in enumerate(levels):
            sel = rows[level_of == lv]
            cost = pd.to_numeric(sel.get("cost_total"), errors="coerce").astype(float)
            sel = sel.assign(_c=cost.fillna(np.inf)).sort_values("_c").head(OVERLAY_RUNS)
            poses = []
            for _, row in sel.iterrows():
                path = job_folder(row, sweep_dir) / "trajectory.npz"
                try:
                    with np.load(path) as npz:
                        poses.append(np.asarray(npz["nominal_poses"], float))
                        if base is None:
                            base = {
                                k: np.asarray(npz[k], float)
                                for k in ("landmarks", "obstacles", "starts", "targets")
                            }
                            base["sensing_range"] = pd.to_numeric(
                                pd.Series([row.get("cfg.scenario.sensing_range")]), errors="coerce"
                            ).iloc[0]
                except (OSError, KeyError, ValueError):
                    missing.append(str(row.get("job", row.get("run_dir", "?"))))
            if poses:
                label = f"{_label(factor)} = {lv}" if factor else lv
                plans.append((f"{label} ({len(poses)} runs)", PALETTE[i % len(PALETTE)], poses, 0))
        if not plans or base is None:  # base: read with the first plan
            continue
        name = f"overlay_{_slug(scen)}.png"
        sr = base["sensing_range"]
        plotting.plot_overlay(
            out_dir / name,
            base["landmarks"],
            None if pd.isna(sr) else sr,
            base["obstacles"],
            base["starts"],
            base["targets"],
            plans,
            f"best plans, scenario = {scen}" + (f", by {_label(factor)}" if factor else ""),
        )
        out.append((scen, f"{rel}/{name}"))
    if missing:
        notes.append(
            f"Plan overlays: no usable `trajectory.npz` for {len(missing)} ok job(s): "
            f"{', '.join(missing[:10])}{' ...' if len(missing) > 10 else ''}."
        )
    return out


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in str(text))[:60]


def left_out_section(
    table: pd.DataFrame,
    ok: pd.DataFrame,
    metrics: list[str],
    used: list[str],
    histories: int,
) -> list[str]:
    """Markdown lines: which rows the report left out and why (not ok, non-finite values,
    no history), which references the comparisons used and what each Holm correction covers.
    """
    counts = table["status"].value_counts()
    bad = {k: int(v) for k, v in counts.items() if k != "ok"}
    lines = [
        "Jobs left out of every table: "
        + (
            ", ".join(f"{v} {k}" for k, v in sorted(bad.items())) + " (listed under Failures)"
            if bad
            else "none (every job is ok)"
        )
        + "."
    ]
    values = []
    for metric in dict.fromkeys([*TABLE_METRICS, *metrics]):
        if metric not in ok:
            continue
        x = pd.to_numeric(ok[metric], errors="coerce").astype(float)
        n_inf, n_nan = int(np.isinf(x).sum()), int(np.isnan(x).sum())
        if n_inf or n_nan:
            parts = [f"{n_inf} inf"] * bool(n_inf) + [f"{n_nan} NaN or missing"] * bool(n_nan)
            values.append(f"`{metric}` {' and '.join(parts)}")
    lines.append(
        "Non-finite values among the ok jobs, left out of the means, intervals and comparisons "
        "(and counted where they are left out): " + ("; ".join(values) if values else "none") + "."
    )
    if not ok.empty:
        lines.append(
            f"Budget curves, rollouts-to-target and profiles: {histories} of {len(ok)} ok "
            "job(s) with a usable history"
            + (" (the others are named under Notes)." if histories < len(ok) else ".")
        )
    lines += used or ["No paired comparison (no factor with two levels)."]
    return ["## What this report used and left out", ""] + [f"- {ln}" for ln in lines] + [""]


def failures_section(table: pd.DataFrame) -> list[str]:
    """Markdown lines: one table row per job whose status is not ``ok`` (error and overrides)."""
    bad = table[table["status"] != "ok"]
    if bad.empty:
        return ["Every job finished with status `ok`."]
    rows = []
    for _, row in bad.iterrows():
        rows.append(
            [
                str(row.get("job", "")),
                str(row.get("status", "")),
                str(row.get("error_type", "") if pd.notna(row.get("error_type", "")) else ""),
                str(row.get("error", "") if pd.notna(row.get("error", "")) else ""),
                f"`{row.get('overrides', '')}`" if str(row.get("overrides", "")) else "",
            ]
        )
    return _table(["job", "status", "error type", "error", "overrides"], rows)


# ---------------------------------------------------------------------------------- report
def build_report(
    sweep_dir: Path | str,
    factors: str | None = None,
    metrics: str | None = None,
    out: Path | str | None = None,
    overlay: str | None = None,
    reference: str | None = None,
) -> Path:
    """Write ``report.md``, ``report.html``, the tables (:data:`TABLES`) and
    ``report_figures/`` into ``out`` (default ``sweep_dir``).

    Args:
        factors: comma-separated columns to compare (default: detected).
        metrics: comma-separated metrics of the paired comparisons (default ``cost_total``).
        overlay: the factor whose levels colour the plan overlays (default: the first factor
            other than ``scenario``).
        reference: ``factor=level``, the level every other level of that factor is compared
            with (default: ``random`` for the optimizer when present, else the first level).

    Returns the path of ``report.md``. Raises :class:`ReportError` on bad input, before
    anything is written.
    """
    sweep_dir = Path(sweep_dir)
    table = load_results(sweep_dir)
    if "status" not in table:
        raise ReportError(f"DIR: {sweep_dir}/results.parquet has no `status` column")
    table = table.copy()
    table["status"] = table["status"].fillna("missing").astype(str)
    if "seed" not in table:
        table["seed"] = np.nan
    chosen = resolve_factors(table, factors)
    metric_list = (
        ["cost_total"] if metrics is None else [m.strip() for m in metrics.split(",") if m.strip()]
    )
    for metric in metric_list if metrics is not None else []:
        if metric not in table:
            numeric = [c for c in TABLE_METRICS if c in table]
            raise ReportError(f"--metric: unknown column {metric!r}; e.g. {', '.join(numeric)}")
    if not metric_list:
        raise ReportError("--metric: expected a comma-separated list of metric columns")
    if overlay is not None:
        overlay = resolve_factors(table, overlay)[0]
    ok = table[table["status"] == "ok"]
    problems = cmp.problem_columns(ok)
    compared = {f: _levels(ok, f) for f in chosen if f not in problems}
    try:
        references = cmp.parse_reference(reference, compared)
    except ValueError as exc:
        raise ReportError(str(exc)) from None
    out = Path(out) if out is not None else sweep_dir
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".report-", dir=out))
    try:
        _write(table, sweep_dir, chosen, metric_list, overlay, references, tmp)
        final_fig = out / FIGURES
        if final_fig.exists():
            shutil.rmtree(final_fig)
        os.replace(tmp / FIGURES, final_fig)
        for name in TABLES:
            if (tmp / name).exists():
                os.replace(tmp / name, out / name)
            elif (out / name).exists():
                (out / name).unlink()  # a stale table of an earlier report
        os.replace(tmp / HTML, out / HTML)
        os.replace(tmp / "report.md", out / "report.md")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out / "report.md"


def _write(
    table: pd.DataFrame,
    sweep_dir: Path,
    factors: list[str],
    metrics: list[str],
    overlay: str | None,
    references: dict[str, str],
    tmp: Path,
) -> None:
    fig_dir = tmp / FIGURES
    fig_dir.mkdir()
    ok = table[table["status"] == "ok"].copy()
    notes: list[str] = []
    counts = table["status"].value_counts()
    n_seeds = ok["seed"].nunique()
    md = [
        f"# Sweep report: `{sweep_dir}`",
        "",
        f"{len(table)} jobs: {int(counts.get('ok', 0))} ok, {int(counts.get('failed', 0))} "
        f"failed, {int(counts.get('missing', 0))} missing"
        + "".join(
            f", {int(v)} {k}" for k, v in counts.items() if k not in ("ok", "failed", "missing")
        )
        + f". Seeds among the ok jobs: {n_seeds} "
        f"({', '.join(sorted(ok['seed'].map(_level).unique(), key=_sort_key)[:20])}).",
        "",
    ]
    md += [
        "## How to read this report",
        "",
        (
            "Each job is one planning run: an optimizer searches a plan for a scenario, and the "
            "best plan is scored by a Monte Carlo evaluation (noisy executions on noise drawn "
            "from the evaluation seed and the job's seed: the same for every job of one seed). "
            "A *factor* is a setting that varies between jobs; the *seed* (which seeds the "
            "optimizer) is the replication."
        ),
        "",
        (
            f"Intervals are {int(CONFIDENCE * 100)}% Student-t confidence intervals over seeds: "
            "for each seed the metric is averaged over the level's jobs of that seed (the other "
            "factors' levels), and the interval is taken over those seed means, "
            "`mean [lower, upper] (n=seeds)`. With a single seed the mean is shown with `n=1` "
            "and no interval. Non-finite values (an infeasible plan's cost is `inf`) are left "
            "out of means and counted in the cell."
        ),
        "",
    ]
    if not factors:
        md += [
            (
                "No factor varies across the ok jobs: the tables below describe the sweep as "
                "one setting."
            ),
            "",
        ]
    else:
        md += [
            "Factors (what varies): "
            + "; ".join(
                f"`{_label(f)}` ({', '.join(_levels(ok, f)) or 'no ok rows'})" for f in factors
            )
            + ".",
            "",
        ]
    fixed = [g for g in GROUPS if g in ok and g not in factors and ok[g].notna().any()]
    if fixed:
        md += [
            "Fixed: " + ", ".join(f"`{g}` = {', '.join(_levels(ok, g))}" for g in fixed) + ".",
            "",
        ]
    md += [
        "Metrics: "
        + "; ".join(f"`{m}`: {d}" for m, d in TABLE_METRICS.items() if m in table)
        + ".",
        "",
    ]

    honesty = len(md)  # the section on what was left out goes here, once it is known
    md += ["## Factor tables", ""]
    if ok.empty:
        md += ["No job finished with status `ok`: there is nothing to tabulate.", ""]
    table_factors: Sequence[str | None] = (factors or [None]) if not ok.empty else []
    for factor in table_factors:
        if factor is None:
            ok_all = ok.assign(_all="all jobs")
            md += ["### All jobs", ""] + factor_table(ok_all, "_all", list(TABLE_METRICS)) + [""]
            continue
        levels = _levels(ok, factor)
        if len(levels) == 1:
            md += [f"### {_label(factor)}", ""]
            md += [f"`{_label(factor)}` has one level among the ok jobs; no comparison.", ""]
        # a problem column's own table describes each problem; any other is one per problem
        problems = [] if factor in cmp.PROBLEM_COLUMNS else cmp.problem_columns(ok)
        if not problems:
            md += [f"### {_label(factor)}", ""] if len(levels) > 1 else []
            md += factor_table(ok, factor, list(TABLE_METRICS)) + [""]
            continue
        # a problem is a stratum: one table per problem, never pooled across their scales
        keys = [ok[c].map(_level) for c in problems]
        for key, sub in ok.groupby(keys, sort=True):
            key = key if isinstance(key, tuple) else (key,)
            where = ", ".join(f"{c} = {v}" for c, v in zip(problems, key, strict=True))
            md += (
                [f"### {_label(factor)}, {where}", ""]
                + factor_table(sub, factor, list(TABLE_METRICS))
                + [""]
            )

    md += [
        "## NEES against its chi-square expectation",
        "",
        (
            "For a consistent filter a row's `nees` (the mean over its M Monte Carlo runs of "
            "the final-state NEES) has expectation n (`nees_dof`, the state dimension), and "
            "M x nees is chi-square with M n degrees of freedom: the band is "
            "`chi2.ppf([0.025, 0.975], M n) / M`. Values above the band mean the filter is "
            "overconfident, below it underconfident."
        ),
        "",
    ]
    md += (nees_section(ok, factors) if not ok.empty else ["No ok rows."]) + [""]

    md += ["## Paired comparisons against the reference", ""]
    used: list[str] = []
    md += comparisons_section(ok, factors, metrics, references, tmp / COMPARISONS, used)

    strata, solvers, runs = (
        read_histories(ok, factors, sweep_dir, notes) if not ok.empty else ([], [], [])
    )
    md += [
        "## Convergence",
        "",
        (
            "Best planning cost found so far (the optimizer's own, deterministic belief "
            "rollout) against the rollouts spent, one panel per problem: the mean over seeds "
            "(line) and its 95% Student-t interval (band) on a common log-spaced grid of "
            "rollout counts; one line per optimizer (and level of its own settings). A job's "
            "value comes from its history rows only (the best of the rows up to that count; "
            "held after its last row, never a value from after it). The numbers are in "
            "`curves.csv`."
        ),
        "",
    ]
    conv = convergence_figure(strata, solvers, runs, fig_dir / "convergence.png", tmp / CURVES)
    md += (
        [f"![convergence]({FIGURES}/convergence.png)"] if conv else ["No job history to draw."]
    ) + [""]

    md += [
        "## Rollouts to target",
        "",
        (
            "Per problem, the gap runs from the *floor* (the worst `best` of the problem's "
            "first history rows: the start plan's cost whenever a run's first row did not "
            "improve on it) to the *best known* cost (the lowest `best` any run of the "
            "problem reached). A run reaches a target, 50% or 90% of the gap closed, at its "
            "first history row at or below it. ERT (expected running time, as COCO/BBOB): "
            "the rollouts of every run until it reached the target or stopped, over the runs "
            "that reached it (`inf` when none did), with a 95% percentile bootstrap interval "
            f"over the seeds ({profiles.BOOTSTRAP} resamples). The numbers are in "
            f"`{TARGETS_CSV}`."
        ),
        "",
    ]
    md += (
        targets_section(strata, solvers, runs, tmp / TARGETS_CSV)
        if runs
        else [
            "No job history.",
            "",
        ]
    )
    if not runs:
        pd.DataFrame(columns=[*strata, *solvers, *profiles.TARGET_COLUMNS]).to_csv(
            tmp / TARGETS_CSV, index=False
        )

    md += [
        "## Data and performance profiles",
        "",
        (
            "Across the problems, each weighed alike (the only pooled view in this report, "
            "normalised by each problem's gap). Data profile (More & Wild 2009): the share of "
            "problems an optimizer solves to the target (50% or 90% of the gap closed) within "
            "a budget of rollouts; a problem counts by the share of its seeds that reach it. "
            "Performance profile (Dolan & More 2002): on each problem and seed, the rollouts "
            "to the target over the fastest optimizer's; the share of them within a ratio "
            "tau (at tau = 1: how often it was the fastest; at large tau: how often it "
            "reached the target at all). The numbers are in "
            f"`{PROFILES}`."
        ),
        "",
    ]
    prof, why = profiles_figure(solvers, runs, fig_dir / "profiles.png", tmp / PROFILES)
    md += ([f"![profiles]({FIGURES}/profiles.png)"] if prof else [f"No profiles: {why}."]) + [""]

    md += ["## Plan overlays", ""]
    if overlay is None:
        overlay = next((f for f in factors if f != "scenario"), None)
    md += [
        (
            "The noise-free best plans of the runs on one map per scenario, one colour per "
            f"level of `{_label(overlay)}`"
            if overlay
            else "The noise-free best plans of the runs on one map per scenario"
        )
        + f"; per level the lowest-cost run is bold, up to {OVERLAY_RUNS - 1} others "
        "thin. Stars: landmarks with their sensing circles; red dashed: safety circles; "
        "dots: starts; crosses: targets.",
        "",
    ]
    overlays = (
        overlay_figures(ok, overlay, fig_dir, FIGURES, notes, sweep_dir) if not ok.empty else []
    )
    for scen, rel in overlays:
        md += [f"![plans, {scen}]({rel})", ""]
    if not overlays:
        md += ["No trajectory to draw.", ""]

    md[honesty:honesty] = left_out_section(table, ok, metrics, used, len(runs))
    md += ["## Failures", ""] + failures_section(table) + [""]
    if notes:
        md += ["## Notes", ""] + [f"- {n}" for n in notes] + [""]
    text = "\n".join(md)
    (tmp / "report.md").write_text(text)
    (tmp / HTML).write_text(markdown_to_html(text, tmp, f"Sweep report: {sweep_dir}"))


def main(argv: Sequence[str] | None = None) -> int:
    """The command line ``python -m activeslam.report DIR``; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m activeslam.report",
        description="Write report.md and report.html (factor tables with 95% intervals over "
        "seeds, paired comparisons against a reference, budget curves, rollouts-to-target, data "
        "and performance profiles, plan overlays, failures) and their csv tables for a sweep.",
    )
    parser.add_argument("dir", metavar="DIR", help="sweep folder (results.parquet or job folders)")
    parser.add_argument(
        "--factors",
        help="comma-separated columns to compare, e.g. "
        "optimizer,cost.w_trace (default: every varied column)",
    )
    parser.add_argument(
        "--metric", help="comma-separated metrics of the paired comparisons (default: cost_total)"
    )
    parser.add_argument("--overlay", help="factor whose levels colour the plan overlays")
    parser.add_argument(
        "--reference",
        help="FACTOR=LEVEL every other level of FACTOR is compared with, e.g. optimizer=cem "
        "(default: random for the optimizer when present, otherwise the first level)",
    )
    parser.add_argument("--out", help="output folder (default: DIR)")
    args = parser.parse_args(argv)
    try:
        path = build_report(
            args.dir, args.factors, args.metric, args.out, args.overlay, args.reference
        )
    except ReportError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path.resolve()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
