"""Paired comparisons against a reference, per problem: the numbers a reviewer signs.

A sweep compares levels of a factor (optimizers, estimators, costs) over several problems (the
scenarios, or the experiment presets where those vary). Costs of different problems differ in
scale, so a problem is a *stratum*, never pooled: each comparison is one level against the
reference level within one problem and one combination of the other factors' levels, and its
unit is the seed (the seed seeds the optimizer: ``n`` is the number of seeds, never seeds x
problems). Two levels of a stratum (scenario A against scenario B) are never compared.

Per comparison (:data:`COLUMNS`): ``n`` (seeds where both values are finite), the mean
difference ``level - reference`` with its Student-t 95% interval, the paired t-test
(``scipy.stats.ttest_rel``) and Wilcoxon signed-rank (``scipy.stats.wilcoxon``, from 6 pairs
on) p-values, the Holm-adjusted t-test p-value across the comparisons of one table (one factor,
one metric; Holm 1979 controls the family-wise error rate at 5% for any dependence), and the
win/tie/loss counts (a win: the level's value is lower, lower being better for costs, errors
and traces).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
from scipy import stats

#: the columns of ``comparisons.csv`` after the stratum columns (issue 18's list)
COLUMNS = (
    "metric",
    "factor",
    "level",
    "reference",
    "n",
    "mean_diff",
    "ci_low",
    "ci_high",
    "p_t",
    "p_wilcoxon",
    "p_holm",
    "wins",
    "ties",
    "losses",
)
#: what :func:`compare` adds after :data:`COLUMNS` (the report says it; the csv does not)
LEFT_OUT = "left_out"
#: the columns that name a problem, in the order they stratify
PROBLEM_COLUMNS = ("experiment", "scenario")
#: the Wilcoxon test is given from this many pairs on (below, its smallest two-sided p > 0.05)
WILCOXON_MIN = 6
CONFIDENCE = 0.95


def level(value: object) -> str:
    """A printable, hashable level: numbers without numpy's repr, NaN as ``-``."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value)).lower()
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.6g}"
    return str(value)


def sort_key(text: str) -> tuple[int, float, str]:
    """Levels in numeric order where they are numbers, then by name."""
    try:
        return (0, float(text), text)
    except ValueError:
        return (1, 0.0, text)


def problem_columns(ok: pd.DataFrame) -> list[str]:
    """The columns among :data:`PROBLEM_COLUMNS` whose value varies across the ok rows."""
    return [c for c in PROBLEM_COLUMNS if c in ok and ok[c].map(level).nunique() > 1]


def default_reference(factor: str, levels: Sequence[str]) -> str:
    """``random`` for the optimizer factor when it is a level, otherwise the first level."""
    return "random" if factor == "optimizer" and "random" in levels else levels[0]


def parse_reference(text: str | None, levels: Mapping[str, Sequence[str]]) -> dict[str, str]:
    """``--reference factor=level`` -> ``{factor: level}``; an error naming ``--reference``."""
    if text is None:
        return {}
    factor, sep, value = text.partition("=")
    factor = factor.strip()
    if not sep or not factor or not value.strip():
        raise ValueError(f"--reference: expected FACTOR=LEVEL (e.g. optimizer=cem), got {text!r}")
    column = factor if factor in levels else f"cfg.{factor}"
    if column not in levels:
        raise ValueError(
            f"--reference: {factor!r} is not a compared factor; choose among "
            f"{', '.join(f.removeprefix('cfg.') for f in levels) or 'none (no factor varies)'}"
        )
    if value.strip() not in levels[column]:
        raise ValueError(
            f"--reference: {factor} has no level {value.strip()!r}; its levels: "
            f"{', '.join(levels[column])}"
        )
    return {column: value.strip()}


def holm(values: Sequence[float] | np.ndarray) -> np.ndarray:
    """Holm's step-down adjusted p-values (NaN entries stay NaN and are not in the family)."""
    p = np.asarray(values, float)
    out = np.full(p.shape, np.nan)
    idx = np.flatnonzero(np.isfinite(p))
    m = idx.size
    if m == 0:
        return out
    order = idx[np.argsort(p[idx], kind="stable")]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out


def _stats(diff: np.ndarray) -> dict[str, float]:
    n = diff.size
    out = dict.fromkeys(("mean_diff", "ci_low", "ci_high", "p_t", "p_wilcoxon"), math.nan)
    if n == 0:
        return out
    out["mean_diff"] = float(diff.mean())
    if n >= 2:
        half = stats.t.ppf(0.5 + CONFIDENCE / 2, n - 1) * diff.std(ddof=1) / math.sqrt(n)
        out["ci_low"], out["ci_high"] = out["mean_diff"] - half, out["mean_diff"] + half
        if np.ptp(diff) > 0:
            out["p_t"] = float(stats.ttest_1samp(diff, 0.0).pvalue)
    if n >= WILCOXON_MIN and np.any(diff != 0):
        out["p_wilcoxon"] = float(stats.wilcoxon(diff).pvalue)
    return out


def compare(
    ok: pd.DataFrame, factor: str, factors: Sequence[str], metric: str, reference: str
) -> pd.DataFrame:
    """Every level of ``factor`` against ``reference`` on ``metric``, per stratum.

    The strata are the varying problem columns and the other ``factors``; within a stratum,
    each seed's value of a level is the mean over its rows (columns that are no factor are
    averaged). Returns a frame of the stratum columns then :data:`COLUMNS`, one row per
    (stratum, level), and ``left_out``: the seeds dropped for a non-finite or missing value.
    The Holm family is the whole frame.
    """
    strata = [c for c in [*problem_columns(ok), *factors] if c != factor and c in ok]
    strata = [c for c in dict.fromkeys(strata) if ok[c].map(level).nunique() > 1]
    frame = pd.DataFrame(
        {
            "_level": ok[factor].map(level),
            "_seed": ok["seed"].map(level),
            "_value": pd.to_numeric(ok[metric], errors="coerce").astype(float),
        }
    )
    for c in strata:
        frame[c] = ok[c].map(level)
    # one value per (stratum, seed, level): the mean of its rows
    wide = frame.pivot_table(
        index=[*strata, "_seed"], columns="_level", values="_value", aggfunc="mean"
    )
    if reference not in wide:
        return pd.DataFrame(columns=[*strata, *COLUMNS, LEFT_OUT])
    levels = sorted((c for c in wide.columns if c != reference), key=sort_key)
    groups = wide.groupby(level=list(range(len(strata))), sort=True) if strata else [((), wide)]
    rows = []
    for key, group in groups:
        key = key if isinstance(key, tuple) else (key,)
        ref = group[reference].to_numpy(float)
        for lv in levels:
            value = group[lv].to_numpy(float)
            present = ~np.isnan(ref) & ~np.isnan(value)
            if not present.any():
                continue  # the level did not run on this stratum
            diff = value[present] - ref[present]
            finite = np.isfinite(diff)
            diff = diff[finite]
            rows.append(
                dict(zip(strata, key, strict=True))
                | {"metric": metric, "factor": factor, "level": lv, "reference": reference}
                | {"n": int(diff.size)}
                | _stats(diff)
                | {
                    "wins": int((diff < 0).sum()),
                    "ties": int((diff == 0).sum()),
                    "losses": int((diff > 0).sum()),
                    "left_out": int((~finite).sum()) + int((~present).sum()),
                }
            )
    out = pd.DataFrame(rows, columns=[*strata, *COLUMNS, LEFT_OUT])
    if not out.empty:
        out["p_holm"] = holm(out["p_t"].to_numpy(float))
    return out


#: the columns of ``curves.csv`` after the stratum columns (and any varied setting of the
#: optimizer's own)
CURVE_COLUMNS = ("optimizer", "rollouts", "mean_best", "ci_low", "ci_high", "n")


def best_so_far(rollouts: np.ndarray, best: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """One run's best cost at each rollout count of ``grid``, from its history rows only: the
    lowest ``best`` of the rows with ``rollouts <= grid`` (NaN before the first row; after the
    last row its value holds, never a value from after it).
    """
    order = np.argsort(rollouts, kind="stable")
    x = np.asarray(rollouts, float)[order]
    y = np.minimum.accumulate(np.asarray(best, float)[order])
    idx = np.searchsorted(x, grid, side="right") - 1
    return np.where(idx >= 0, y[np.clip(idx, 0, None)], np.nan)


def budget_curves(runs: Sequence[tuple[np.ndarray, np.ndarray]], points: int = 60) -> pd.DataFrame:
    """Mean best-so-far over ``runs`` (each ``(rollouts, best)`` of its history rows) with its
    Student-t 95% interval, on a common log-spaced grid of rollout counts from the first row to
    the largest count any run reached; ``n``: the runs with a value at that count.
    """
    top = max(float(np.max(r)) for r, _ in runs)
    bottom = max(1.0, min(float(np.min(r)) for r, _ in runs))
    grid = np.unique(np.geomspace(bottom, top, points).round()) if top > bottom else np.array([top])
    values = np.array([best_so_far(r, b, grid) for r, b in runs])
    rows = []
    for j, x in enumerate(grid):
        v = values[:, j]
        v = v[np.isfinite(v)]
        mean = float(v.mean()) if v.size else math.nan
        half = (
            float(stats.t.ppf(0.5 + CONFIDENCE / 2, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))
            if v.size > 1
            else math.nan
        )
        rows.append(
            {"rollouts": float(x), "mean_best": mean, "ci_low": mean - half}
            | {"ci_high": mean + half, "n": int(v.size)}
        )
    return pd.DataFrame(rows)
