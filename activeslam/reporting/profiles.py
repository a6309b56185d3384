"""Rollouts-to-target, data profiles and performance profiles: optimizers across problems.

A sweep's costs are compared within a problem (:mod:`activeslam.reporting.compare`); these are
the views *across* problems, each normalised so that problems of different cost scales weigh
alike. They read the runs' history rows only (``rollouts``, ``best``: the best planning cost so
far, :func:`activeslam.reporting.compare.best_so_far`), never a value from after a run's last
row.

**Gap and targets.** For each problem ``p``:

* the floor ``f0(p)``: the worst (largest) ``best`` of the first history rows of the problem's
  runs. Every run starts at the same start plan and its first row includes it, so this is the
  start plan's cost whenever one run's first row did not improve on it (a gradient method's
  first rows never evaluate another plan), and otherwise the worst first recorded value. It
  plays the part of ``f(x_0)`` in More & Wild's convergence test;
* the best known ``f*(p)``: the lowest ``best`` any run of the problem reached (every optimizer,
  every seed);
* the target at gap fraction ``g`` (:data:`TARGETS`: 0.5 and 0.9): ``f0 - g (f0 - f*)``. A run
  reaches it at the first history row whose ``best`` is at or below it; ``g`` is the share of
  the gap closed, and the fraction of the gap closed by a cost ``f`` is
  :func:`gap_closed` ``(f0 - f) / (f0 - f*)``.

**Rollouts to target** (:func:`rollouts_to_target`). Per problem, optimizer and target, over
the seeds: how many runs reached it, and the expected running time of COCO/BBOB (Hansen et al.
2016, *COCO: performance assessment*): ``ERT = (sum of the reached runs' rollouts to target +
sum of the other runs' rollouts spent) / runs reached`` (``inf`` when none reached; with every
run reaching it, the mean rollouts to target), with a 95% percentile bootstrap interval over
the seeds (:data:`BOOTSTRAP` resamples; a resample without a success is ``inf``). Runs that
did not reach the target are right-censored at their budget; the ERT counts their rollouts
rather than dropping them.

**Data profile** (More & Wild 2009, *Benchmarking derivative-free optimization algorithms*,
SIAM J. Optim. 20(1)): ``d_s(a)``, the share of problems solver ``s`` solves to a target within
``a`` rollouts; a problem counts by the share of its seeds whose runs reach the target (so
every problem weighs alike whatever its number of seeds; a solver that did not run on a problem
does not solve it). The budget is in rollouts, not More & Wild's simplex gradients
``n_p + 1``: every problem of a sweep shares the rollout budget.

**Performance profile** (Dolan & More 2002, *Benchmarking optimization software with
performance profiles*, Math. Program. 91): on each instance (a problem and a seed) the measure
``t_{p,s}`` is the rollouts solver ``s`` needed to reach the target (``inf`` if it did not),
the ratio ``r_{p,s} = t_{p,s} / min_s t_{p,s}``, and ``rho_s(tau)`` the share of instances with
``r_{p,s} <= tau`` (problems weighed alike, as above). ``rho_s(1)`` is how often ``s`` was the
fastest; ``rho_s`` at large ``tau`` how often it reached the target at all.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

#: gap fractions of the targets (the share of the gap from the floor to the best known closed)
TARGETS = (0.5, 0.9)
#: bootstrap resamples of the ERT interval (seeded: the report is reproducible)
BOOTSTRAP = 2000
CONFIDENCE = 0.95
#: the columns of ``profiles.csv`` after the solver columns (``x``: rollouts for the data
#: profile, the performance ratio for the performance profile)
PROFILE_COLUMNS = ("profile", "target", "x", "fraction", "problems")
#: the columns of the rollouts-to-target table after the problem and solver columns
TARGET_COLUMNS = (
    "target",
    "floor",
    "best_known",
    "target_cost",
    "n",
    "reached",
    "ert",
    "ci_low",
    "ci_high",
)


@dataclass(frozen=True)
class Run:
    """One job's history: ``problem`` and ``solver`` are level tuples (the problem columns and
    the other problem factors; the optimizer and its own factors), ``rollouts`` and ``best`` its
    history rows ``(T,)``.
    """

    problem: tuple[str, ...]
    solver: tuple[str, ...]
    seed: str
    rollouts: np.ndarray
    best: np.ndarray

    @property
    def spent(self) -> float:
        """Rollouts at its last history row."""
        return float(np.max(self.rollouts))

    def first(self) -> float:
        """``best`` of its first history row."""
        return float(self.best[int(np.argmin(self.rollouts))])

    def reaches(self, target: float) -> float:
        """Rollouts at its first history row with ``best <= target`` (``inf``: never)."""
        order = np.argsort(self.rollouts, kind="stable")
        x, y = self.rollouts[order], np.minimum.accumulate(self.best[order])
        hit = np.flatnonzero(y <= target)
        return float(x[hit[0]]) if hit.size else math.inf


def gap_closed(floor: object, cost: object, best: object) -> np.ndarray:
    """``(floor - cost) / (floor - best)``: the share of the gap from ``floor`` to ``best``
    that ``cost`` closed (arrays broadcast); NaN where there is no gap.
    """
    f0, c, b = (np.asarray(x, float) for x in (floor, cost, best))
    gap = f0 - b
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.asarray((f0 - c) / gap, float)
    return np.where(gap > _tiny(f0), out, np.nan)


def _tiny(value: object) -> np.ndarray:
    """A gap below this is no gap (rounding of equal costs)."""
    return 1e-12 * np.maximum(1.0, np.abs(np.asarray(value, float)))


def problem_gaps(runs: Iterable[Run]) -> dict[tuple[str, ...], tuple[float, float]]:
    """``{problem: (floor, best_known)}`` over the runs (the module docstring)."""
    out: dict[tuple[str, ...], tuple[float, float]] = {}
    for run in runs:
        first = run.first()
        low = float(np.nanmin(run.best)) if np.isfinite(run.best).any() else math.inf
        if run.problem in out:
            f0, fb = out[run.problem]
            first, low = max(f0, first), min(fb, low)
        out[run.problem] = (first, low)
    return out


def _target_cost(floor: float, best: float, fraction: float) -> float:
    """The cost at which ``fraction`` of the gap is closed (NaN without a finite gap)."""
    if not (np.isfinite(floor) and np.isfinite(best)) or not floor - best > _tiny(floor):
        return math.nan
    # a hair above the exact target: the best run reaches the 100% target with its own value
    return float(floor - fraction * (floor - best) + _tiny(floor))


def ert(hits: np.ndarray, spent: np.ndarray) -> float:
    """Expected running time: rollouts of every run until it reached the target or stopped,
    over the runs that reached it (``inf`` if none).
    """
    reached = np.isfinite(hits)
    if not reached.any():
        return math.inf
    return float(np.where(reached, hits, spent).sum() / reached.sum())


def _ert_interval(
    hits: np.ndarray, spent: np.ndarray, rng: np.random.Generator
) -> tuple[float, float]:
    n = hits.size
    if n < 2:
        return math.nan, math.nan
    idx = rng.integers(0, n, size=(BOOTSTRAP, n))
    h, s = hits[idx], spent[idx]
    reached = np.isfinite(h)
    k = reached.sum(axis=1)
    total = np.where(reached, h, s).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        values = np.where(k > 0, total / np.maximum(k, 1), np.inf)
    tail = (1 - CONFIDENCE) / 2
    low = float(np.quantile(values, tail, method="lower"))
    high = float(np.quantile(values, 1 - tail, method="higher"))
    return low, high


def rollouts_to_target(runs: Sequence[Run], targets: Sequence[float] = TARGETS) -> pd.DataFrame:
    """Per problem, solver and target: the tuple columns ``problem`` and ``solver``, then
    :data:`TARGET_COLUMNS` (``n`` runs, ``reached`` of them, ``ert`` with its bootstrap 95%
    interval). Empty when no problem has a gap.
    """
    gaps = problem_gaps(runs)
    groups: dict[tuple[tuple[str, ...], tuple[str, ...]], list[Run]] = {}
    for run in runs:
        groups.setdefault((run.problem, run.solver), []).append(run)
    rng = np.random.default_rng(0)
    rows = []
    for (problem, solver), group in sorted(groups.items()):
        floor, best = gaps[problem]
        spent = np.array([r.spent for r in group])
        for fraction in targets:
            cost = _target_cost(floor, best, fraction)
            if math.isnan(cost):
                continue
            hits = np.array([r.reaches(cost) for r in group])
            low, high = _ert_interval(hits, spent, rng)
            rows.append(
                {"problem": problem, "solver": solver, "target": fraction}
                | {"floor": floor, "best_known": best, "target_cost": cost}
                | {"n": len(group), "reached": int(np.isfinite(hits).sum())}
                | {"ert": ert(hits, spent), "ci_low": low, "ci_high": high}
            )
    return pd.DataFrame(rows, columns=["problem", "solver", *TARGET_COLUMNS])


def _hits(runs: Sequence[Run], fraction: float) -> pd.DataFrame:
    """One row per run: problem, solver, seed, the rollouts to the target (``inf``: never)."""
    gaps = problem_gaps(runs)
    rows = []
    for run in runs:
        cost = _target_cost(*gaps[run.problem], fraction)
        if not math.isnan(cost):
            rows.append(
                {"problem": run.problem, "solver": run.solver, "seed": run.seed}
                | {"t": run.reaches(cost), "spent": run.spent}
            )
    return pd.DataFrame(rows, columns=["problem", "solver", "seed", "t", "spent"])


def _share(
    values: pd.Series, problems: pd.Index | pd.Series, grid: np.ndarray, n: int
) -> np.ndarray:
    """At each ``grid`` point: the mean over the ``n`` problems of the share of a problem's
    ``values`` at or below it (a problem without values counts 0).
    """
    total = np.zeros(grid.size)
    for _, sub in values.groupby(np.asarray(problems, dtype=object), sort=False):
        x = np.sort(sub.to_numpy(float))
        total += np.searchsorted(x, grid, side="right") / x.size
    return total / n


def data_profile(runs: Sequence[Run], fraction: float) -> pd.DataFrame:
    """``solver, x, fraction``: ``d_s(x)`` at every rollout count where a profile steps (and
    the largest count spent), problems weighed alike. Empty without a problem that has a gap.
    """
    hits = _hits(runs, fraction)
    if hits.empty:
        return pd.DataFrame(columns=["solver", "x", "fraction"])
    problems = sorted(set(hits["problem"]))
    grid = np.unique(np.r_[hits["t"][np.isfinite(hits["t"])].to_numpy(float), hits["spent"].max()])
    frames = []
    for solver, group in hits.groupby("solver", sort=True):
        share = _share(group["t"], group["problem"], grid, len(problems))
        frames.append(pd.DataFrame({"solver": [solver] * grid.size, "x": grid, "fraction": share}))
    return pd.concat(frames, ignore_index=True)


def performance_profile(runs: Sequence[Run], fraction: float) -> pd.DataFrame:
    """``solver, x, fraction``: ``rho_s(x)`` at every ratio where a profile steps (from 1),
    instances (problem, seed) weighed so that every problem counts alike.
    """
    hits = _hits(runs, fraction)
    if hits.empty:
        return pd.DataFrame(columns=["solver", "x", "fraction"])
    problems = sorted(set(hits["problem"]))
    solvers = sorted(set(hits["solver"]))
    # one measure per instance and solver (the best of duplicate runs); a solver that did not
    # run on an instance did not reach the target there
    t = hits.groupby(["problem", "seed", "solver"])["t"].min().unstack("solver")
    t = t.reindex(columns=solvers).fillna(math.inf)
    fastest = t.min(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = t.div(fastest.where(np.isfinite(fastest) & (fastest > 0)), axis=0)
    ratio = ratio.fillna(math.inf)
    finite = ratio.to_numpy(float)
    grid = np.unique(np.r_[1.0, finite[np.isfinite(finite)]])
    by_problem = pd.Series(ratio.index.get_level_values("problem"), index=ratio.index)
    frames = []
    for solver in solvers:
        share = _share(ratio[solver], by_problem, grid, len(problems))
        frames.append(pd.DataFrame({"solver": [solver] * grid.size, "x": grid, "fraction": share}))
    return pd.concat(frames, ignore_index=True)


def profiles(runs: Sequence[Run], targets: Sequence[float] = TARGETS) -> pd.DataFrame:
    """Both profiles at every target: ``solver`` then :data:`PROFILE_COLUMNS`."""
    frames = []
    for fraction in targets:
        n_problems = len(set(_hits(runs, fraction)["problem"]))
        for name, fn in (("data", data_profile), ("performance", performance_profile)):
            frame = fn(runs, fraction)
            if not frame.empty:
                frames.append(frame.assign(profile=name, target=fraction, problems=n_problems))
    if not frames:
        return pd.DataFrame(columns=["solver", *PROFILE_COLUMNS])
    return pd.concat(frames, ignore_index=True)[["solver", *PROFILE_COLUMNS]]
