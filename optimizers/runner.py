"""One runner for every optimizer: the loop, the budget, the best plan, the history, restarts.

Every optimizer searches the problem's standardized space (points ``z`` whose start distribution
is ``N(0, I)``) and is an :class:`AskTell` sampler or a :class:`Descent` (a gradient method that
spends the budget through its :class:`~activeslam.optimizers.meter.Meter`); ``docs/plugins.md``
writes the contract out, ``docs/results.md`` the history (one row per iteration; plans evaluated
after a start's last row, a gradient method's final scoring, are folded into that row, so the
last row's ``best`` and ``rollouts`` are the result's). Only the runner enforces the budget.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from activeslam.optimizers.base import Optimizer, initial_covariance
from activeslam.optimizers.budget import (
    BUDGET_KEYS,
    HISTORY_COLUMNS,
    Budget,
    OptimizeResult,
    finite_costs,
)
from activeslam.optimizers.meter import Meter
from activeslam.optimizers.restart_policy import RestartPolicy
from activeslam.planning.space import SearchSpace

__all__ = ["HISTORY_COLUMNS", "AskTell", "Descent", "Meter", "OptimizeResult", "minimize"]

Array = NDArray[np.float64]


@runtime_checkable
class AskTell(Protocol):
    """A sampling optimizer: the three methods a plug-in writes (state lives on the object)."""

    def start(self, space: SearchSpace, rng: np.random.Generator) -> None:
        """Begin a search (again, at a restart) in ``space``, starting from ``N(0, I)``."""

    def ask(self, rng: np.random.Generator) -> Array:
        """The next batch of points ``(K, space.dim)``."""

    def tell(self, z: Array, costs: Array) -> Mapping[str, Any] | None:
        """The costs ``(K,)`` (``+inf``: infeasible) of ``z (K, dim)``, perhaps fewer rows than
        asked; returns the optimizer's own history columns (``converged: True`` ends the
        start) or ``None``. Right after ``start`` it is told the origin's cost: no iteration.
        """


@runtime_checkable
class Descent(Protocol):
    """A gradient method: one start's search, its evaluations charged through the meter."""

    def descend(self, meter: Meter, rng: np.random.Generator) -> Mapping[str, Any]:
        """Search from ``meter.start_plan`` until the method ends (or ``meter.exhausted()``
        says the budget does); returns ``{"status": why it ended, ...its result scalars}``.
        """


def space_of(problem: Any) -> SearchSpace:
    """The problem's ``space``, or (a test function) that of ``N(init_mean, init_cov or
    diag(init_std^2))`` over the box ``[lower, upper]``.
    """
    if isinstance(space := getattr(problem, "space", None), SearchSpace):
        return space
    cov, chart = initial_covariance(problem), getattr(problem, "chart", None)
    return SearchSpace.of(problem.init_mean, cov, problem.lower, problem.upper, chart)


def effective_budget(optimizer: object, shared: Mapping[str, Any] | None) -> Budget:
    """The optimizer's budget (a :class:`Budget` in ``budget``, or the attributes of
    :data:`BUDGET_KEYS`) under the shared ``budget.*`` keys; an error when nothing limits it.
    """
    own = getattr(optimizer, "budget", None)
    if not isinstance(own, Budget):
        own = Budget(**{k: getattr(optimizer, k, None) for k in BUDGET_KEYS})  # type: ignore[arg-type]
    if (budget := own.override(shared)).unlimited:
        raise ValueError(
            "budget: expected at least one of budget.max_rollouts, budget.max_iterations, "
            f"budget.max_wall_time_s to be set; {type(optimizer).__name__} has no limit"
        )
    return budget


@contextmanager
def _interruptible() -> Iterator[threading.Event]:
    """A flag that the first SIGINT sets (the second interrupts at once); main thread only."""
    flag = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum: int, frame: Any) -> None:
        if flag.is_set():
            raise KeyboardInterrupt
        flag.set()

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


@dataclass
class _Start:
    """One start: the base space re-centred at ``offset``, scaled by ``scale``; its share of the
    budget, counted from ``begin`` (rollouts, iterations, seconds); a chain's ``stage``.
    """

    index: int
    offset: Array
    scale: float
    cost: float  # the origin's
    share: Budget | None
    begin: tuple[int, int, float]
    stage: int | None = None


class _Books:
    """The run's counters, best plan and history: the only place the budget is checked."""

    def __init__(
        self, problem: Any, budget: Budget, rng: Any, interrupted: Any, clock: Any, callback: Any
    ):
        self.problem, self.space, self.budget, self.rng = problem, space_of(problem), budget, rng
        self.interrupted, self.clock, self.t0, self.callback = interrupted, clock, clock(), callback
        self.rollouts = self.iterations = self.charged = 0  # charged: symbolic work's share
        self.discarded = 0  # plans scored +inf (infeasible), for the row's optimizer_discarded
        self.best_cost, self.best_z = np.inf, np.zeros(self.space.dim)
        self.best_theta = self.space.to_plan(self.best_z)[0]
        self.rows: list[dict[str, Any]] = []
        self.last_batch: Array | None = None
        self.window: list[Array] = []  # numeric costs since the last history row
        self.row_batch: Array = np.full(1, np.nan)  # the last row's (NaN: it evaluated none)

    def elapsed(self) -> float:
        return self.clock() - self.t0

    def mark(self) -> tuple[int, int, float]:
        """``(rollouts, iterations, seconds)`` so far: where a start begins."""
        return self.rollouts, self.iterations, self.elapsed()

    def left(self, start: _Start | None, iterations: bool = False) -> float:
        """Rollouts (or iterations) left to the run and to ``start``'s share."""
        key, i = ("max_iterations", 1) if iterations else ("max_rollouts", 0)
        limits = [getattr(self.budget, key)]
        if start is not None and start.share is not None and getattr(start.share, key) is not None:
            limits.append(getattr(start.share, key) + start.begin[i])
        used = self.iterations if iterations else self.rollouts
        return min(np.inf if x is None else x for x in limits) - used

    def stop_reason(self, start: _Start | None, need: int = 1, seconds: float = 0.0) -> str | None:
        """What forbids an iteration that costs ``need`` rollouts and ``seconds``, or ``None``."""
        if self.interrupted.is_set():
            return "interrupted"
        elapsed = self.elapsed() + seconds
        reason = self.budget.exhausted(self.iterations, self.rollouts, elapsed, need)
        if reason is None and start is not None and start.share is not None:
            r0, i0, t0 = start.begin
            reason = start.share.exhausted(
                self.iterations - i0, self.rollouts - r0, elapsed - t0, need
            )
        return reason

    def evaluate(
        self, base_z: Array | None, start: _Start | None, plans: Array | None = None
    ) -> Array:
        """Costs ``(K,)`` of base-space points (or of a gradient method's ``plans``, clipped to
        the box), charged, NaN as ``+inf``; rows beyond the rollouts left are not evaluated
        (``+inf``). The best is kept.
        """
        if plans is None:
            assert base_z is not None, "evaluate: points or plans"
            plans = self.space.to_plan(base_z)
        else:
            plans = np.clip(np.atleast_2d(plans), self.problem.lower, self.problem.upper)
        costs = np.full(plans.shape[0], np.inf)
        if n := int(max(0, min(plans.shape[0], self.left(start)))):
            costs[:n] = finite_costs(self.problem.evaluate(plans[:n], self.rng).total)
            self.rollouts, self.discarded = (
                self.rollouts + n,
                self.discarded + int(np.isinf(costs[:n]).sum()),
            )
            self.window.append(costs[:n])
        if costs[i := int(np.argmin(costs))] < self.best_cost:
            self.best_cost, self.best_theta = float(costs[i]), plans[i].copy()
            z = self.space.from_plan(plans[i : i + 1]) if base_z is None else base_z[i : i + 1]
            self.best_z = self.space.project(z)[0]
        if n > 1:
            self.last_batch = plans[:n]
        return costs

    def record(self, start: _Start, own: Mapping[str, Any]) -> None:
        """A row: :data:`HISTORY_COLUMNS`, ``start`` (a chain's ``stage``), the optimizer's own."""
        batch = np.concatenate(self.window) if self.window else np.full(1, np.nan)
        self.window, self.iterations, self.row_batch = [], self.iterations + 1, batch
        row = {"iteration": self.iterations} | self._counters(batch)
        row |= {"start": start.index} | ({} if start.stage is None else {"stage": start.stage})
        row |= {k: v for k, v in own.items() if k not in row and k != "converged"}
        self.rows.append(row)
        if self.callback is not None:
            self.callback(row)

    def _counters(self, batch: Array) -> dict[str, Any]:
        """:data:`HISTORY_COLUMNS` but the iteration, for a row that evaluated ``batch``
        (NaN: none).
        """
        done = batch[~np.isnan(batch)]
        batch_best, feasible = (
            (float(done.min()), float(np.isfinite(done).mean())) if done.size else (np.nan, np.nan)
        )
        values = (self.rollouts, self.elapsed(), self.best_cost, batch_best, feasible)
        return dict(zip(HISTORY_COLUMNS[1:], values, strict=True))

    def close(self) -> None:
        """Fold the plans evaluated since the last row (a gradient method's final scoring, a
        screen no start followed) into that row: the history ends at the result.
        """
        if self.window and self.rows:
            self.row_batch = np.concatenate([self.row_batch, *self.window])
            self.window = []
            self.rows[-1] |= self._counters(self.row_batch)

    def stage(
        self,
        parent: _Start,
        optimizer: Any,
        rng: Any,
        stage: int,
        rollouts: int | None,
        iterations: int | None,
    ) -> Mapping[str, Any]:
        """:meth:`Meter.run_stage`: ``optimizer`` from the best point on these books."""
        if (reason := self.stop_reason(parent)) is not None:
            return {"status": reason}
        if parent.share is not None:  # the stage's limits within the start's share
            rollouts = _within(rollouts, self.left(parent))
            iterations = _within(iterations, self.left(parent, iterations=True))
        share = (
            None if rollouts is None and iterations is None else Budget(iterations, rollouts, None)
        )
        start = _Start(
            parent.index, self.best_z.copy(), 1.0, self.best_cost, share, self.mark(), stage
        )
        if isinstance(optimizer, Descent):
            out = dict(optimizer.descend(Meter(self, start, optimizer), rng))
        else:
            out = {"status": _search(optimizer, self, start, None, rng)}
        self.close()
        return out


def _within(asked: int | None, left: float) -> int | None:
    """``asked`` (``None``: all) capped at ``left`` (``inf``: no cap)."""
    if not np.isfinite(left):
        return asked
    return int(left) if asked is None else min(asked, int(left))


def _screen(
    books: _Books, policy: RestartPolicy, rng: np.random.Generator
) -> tuple[Array, float, float]:
    """Where a restart begins, ``(offset, scale, cost)``: the best of draws around the best
    point (or the origin, ``restart_from: initial``, the centre then no candidate) at spreads
    ``3^-j``, with the largest spread at which a draw beat the centre (else the smallest).
    """
    n = max(1, policy.screen)
    if books.budget.max_rollouts is not None:
        n = max(1, min(n, int(books.left(None)) // 2))
    initial = policy.restart_from == "initial"
    centre = np.zeros(books.space.dim) if initial else books.best_z.copy()
    centre_cost = np.inf if initial else books.best_cost
    scales = 3.0 ** -(np.arange(n) % policy.screen_scales)
    z = centre + scales[:, None] * rng.standard_normal((n, books.space.dim))
    costs = books.evaluate(z, None)
    better = costs < centre_cost
    scale = float(scales[better].max() if better.any() else scales.min())
    i = int(np.argmin(costs))
    if costs[i] < centre_cost or not np.isfinite(centre_cost):
        centre, centre_cost = books.space.project(z[i : i + 1])[0], float(costs[i])
    return centre, scale, centre_cost


def _share(books: _Books, policy: RestartPolicy | None, index: int) -> Budget | None:
    """Start ``index``'s share: planned start ``i`` of ``n`` gets ``left / (n - i)`` of the
    rollouts and iterations left; the last planned start and a restart get all that is left.
    """
    if policy is None or index >= policy.starts - 1:
        return None
    parts, b = policy.starts - index, books.budget
    iters = None if b.max_iterations is None else (b.max_iterations - books.iterations) // parts
    rolls = None if b.max_rollouts is None else (b.max_rollouts - books.rollouts) // parts
    if (iters is not None and iters < 1) or (rolls is not None and rolls < 2):
        return None  # too little to split: this start takes it all
    return Budget(iters, rolls, None)


def minimize(
    optimizer: Any,
    problem: Any,
    rng: np.random.Generator,
    budget: Mapping[str, Any] | None = None,
    callback: Callable[[dict[str, Any]], None] | None = None,
    clock: Callable[[], float] = time.perf_counter,
) -> OptimizeResult:
    """Minimise ``problem`` with ``optimizer`` (an :class:`AskTell` or a :class:`Descent`)
    within the budget: the one entry point of the app and the checks.

    Args:
        optimizer: its ``budget`` (or ``max_*`` attributes) and ``restarts`` are its own
            budget keys and restart policy.
        problem: offers ``evaluate(thetas (K, m), rng) -> CostTerms`` and a ``space`` (or
            ``init_mean``, ``init_std``, ``lower``, ``upper`` for a test function).
        rng: the run's only source of randomness.
        budget: the shared ``budget.*`` keys (``None`` entries keep the optimizer's own).
        callback: called with each history row.
        clock: the wall clock the time budget reads.

    Returns the :class:`OptimizeResult` of the best plan evaluated, the start plan included.

    Raises:
        ValueError: naming the key or the contract: a budget that limits nothing or allows no
            iteration, an optimizer of neither kind.
    """
    descent = isinstance(optimizer, Descent)
    if not descent and not isinstance(optimizer, AskTell):
        legacy = isinstance(optimizer, Optimizer)
        why = (
            "is written against the previous Optimizer contract"
            if legacy
            else "has no start/ask/tell methods"
        )
        raise ValueError(
            f"optimizer: {type(optimizer).__name__} {why}; an optimizer is an ask/tell object "
            "in the standardized space (docs/plugins.md)"
        )
    limits = effective_budget(optimizer, budget)
    policy = RestartPolicy.from_config(getattr(optimizer, "restarts", None))
    status, index, info, population = None, 0, {}, None
    with _interruptible() as interrupted:
        books = _Books(problem, limits, rng, interrupted, clock, callback)
        start_cost = float(books.evaluate(np.zeros((1, books.space.dim)), None)[0])
        while True:
            if index == 0 or (policy is not None and index < policy.starts):
                offset, scale, cost = np.zeros(books.space.dim), 1.0, start_cost  # a planned start
            elif (
                policy is not None
                and policy.restart_on_stall
                and (policy.restart_limit is None or index - policy.starts < policy.restart_limit)
            ):
                offset, scale, cost = _screen(books, policy, rng)
            else:
                break
            start = _Start(index, offset, scale, cost, _share(books, policy, index), books.mark())
            if books.stop_reason(start) is not None:
                break
            books.window = []
            if descent:
                info = dict(optimizer.descend(Meter(books, start, optimizer), rng))
                status, population = info.pop("status", None), info.pop("population", None)
            else:
                status = _search(optimizer, books, start, policy, rng)
            books.close()
            index += 1
            if status == "interrupted" or books.stop_reason(None) is not None:
                break
            if books.iterations == start.begin[1]:
                break  # the start made no iteration: another would not either
        books.close()  # a screen that no start followed
    wall = books.elapsed()
    if books.iterations == 0 and status != "interrupted":
        raise ValueError(
            f"{limits.key('max_rollouts')}: the budget allowed no iteration of "
            f"{type(optimizer).__name__} after the start plan ({books.rollouts} rollouts); "
            "raise it"
        )
    final = books.stop_reason(None) if status != "interrupted" else status
    history = (
        pd.DataFrame(books.rows) if books.rows else pd.DataFrame(columns=list(HISTORY_COLUMNS))
    )
    return OptimizeResult(
        books.best_theta.copy(),
        books.best_cost,
        books.rollouts,
        books.iterations,
        wall,
        history,
        str(final or status),
        books.last_batch if population is None else population,
        {"starts": index, "discarded": books.discarded, **info},
    )


def _search(
    optimizer: AskTell,
    books: _Books,
    start: _Start,
    policy: RestartPolicy | None,
    rng: np.random.Generator,
) -> str:
    """One start's ask/tell loop; why it ended: a budget status, ``converged``, ``stalled`` (no
    new best for the policy's stall length) or ``interrupted``.
    """
    dim = books.space.dim
    optimizer.start(books.space.around(start.offset, start.scale), rng)
    optimizer.tell(np.zeros((1, dim)), np.array([start.cost]))  # known: no iteration
    stalls, limit = 0, -1.0 if policy is not None and policy.restart_on_stall else None
    while (reason := books.stop_reason(start)) is None:
        asked = np.asarray(optimizer.ask(rng), dtype=float)
        if asked.ndim != 2 or asked.shape[1] != dim or asked.shape[0] < 1:
            raise ValueError(
                f"optimizer: {type(optimizer).__name__}.ask returned shape {asked.shape}, "
                f"expected (K, {dim}) with K >= 1"
            )
        asked = asked[: int(max(1, min(asked.shape[0], books.left(start))))]
        base_z = start.offset + start.scale * asked
        previous = books.best_cost
        costs = books.evaluate(base_z, start)
        own = dict(
            optimizer.tell((books.space.project(base_z) - start.offset) / start.scale, costs) or {}
        )
        books.record(start, own)
        if own.get("converged"):
            return "converged"
        stalls = stalls + 1 if books.best_cost >= previous else 0
        if limit is not None and policy is not None:
            if limit < 0:  # set from the first batch's size
                limit = policy.stall_limit(start.share or books.budget, len(asked))
            if limit is not None and stalls >= limit:
                return "stalled"
    return reason
