"""One runner for every optimizer: the loop, the budget, the best plan, the history, restarts.

Every optimizer searches the problem's standardized space
(:class:`activeslam.planning.space.SearchSpace`: points ``z`` whose start distribution is
``N(0, I)``) and is one of two kinds, both driven here (``docs/plugins.md`` writes the contract
out):

* an :class:`AskTell` sampler: after ``start(space, rng)`` and a ``tell`` of the origin and its
  cost (no iteration), each iteration is ``Z = ask(rng)``, the plans ``space.to_plan(Z)`` rolled
  out, ``tell(Z, costs)`` with ``Z`` projected onto the box and NaN costs as ``+inf``;
* a :class:`Descent` (a gradient method: casadi, scp, torch_adam): ``descend(meter, rng)`` owns
  its inner loop, and the :class:`Meter` charges every evaluation to the runner's counter (a
  plan 1 rollout, symbolic work what ``charge`` is told: a gradient
  :data:`~activeslam.optimizers.budget.GRADIENT_COST`), refuses what the budget cannot pay (no
  exception) and writes the method's history rows.

The budget is kept here only: ``max_rollouts`` (the start plan counts; a batch that would
overrun it is cut to what is left), ``max_iterations`` and ``max_wall_time_s`` (checked before
each iteration). The result is the best plan evaluated, the start plan included. History rows
have :data:`HISTORY_COLUMNS`, then ``start`` and the optimizer's own columns, one per
iteration; plans evaluated after a start's last row (a gradient method's final scoring) are
folded into that row, so the last row's ``best`` and ``rollouts`` are the result's. Restarts are the
optimizer's ``restarts`` policy (:class:`~activeslam.optimizers.restart_policy.RestartPolicy`):
planned starts split the budget; a start that ends by itself (or stalls) is followed by a screen
of draws around the best point (or the origin) at spreads ``3^-j`` and a new start in the space
re-centred there. Ctrl-C (SIGINT) ends the run after the batch in flight with the best plan so
far, status ``interrupted``; a second one interrupts at once.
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
from activeslam.optimizers.restart_policy import RestartPolicy
from activeslam.planning.space import SearchSpace

__all__ = ["HISTORY_COLUMNS", "AskTell", "Descent", "Meter", "OptimizeResult", "minimize"]

Array = NDArray[np.float64]


@runtime_checkable
class AskTell(Protocol):
    """A sampling optimizer: the three methods a plug-in writes (state lives on the object)."""

    def start(self, space: SearchSpace, rng: np.random.Generator) -> None:
        """Begin a search (again, at a restart) in ``space``, whose start distribution is
        ``N(0, I)`` in ``space.dim`` dimensions.
        """

    def ask(self, rng: np.random.Generator) -> Array:
        """The next batch of points ``(K, space.dim)``."""

    def tell(self, z: Array, costs: Array) -> Mapping[str, Any] | None:
        """The costs ``(K,)`` (``+inf``: infeasible) of points ``z (K, dim)``, perhaps fewer
        rows than asked (the budget's last batch). Returns the optimizer's own history columns
        or ``None``; ``converged: True`` ends the start. Right after ``start`` the runner tells
        the origin (one row of zeros) and its cost: no iteration.
        """


@runtime_checkable
class Descent(Protocol):
    """A gradient method: one start's search, its evaluations charged through the meter."""

    def descend(self, meter: Meter, rng: np.random.Generator) -> Mapping[str, Any]:
        """Search from ``meter.start_plan`` until the method ends (or ``meter.exhausted()``
        says the budget does); returns ``{"status": why it ended, ...its result scalars}``.
        """


def space_of(problem: Any) -> SearchSpace:
    """The problem's standardized space: its ``space``, or (a test function) the one of
    ``N(init_mean, init_cov or diag(init_std^2))`` over the box ``[lower, upper]``.
    """
    space = getattr(problem, "space", None)
    if isinstance(space, SearchSpace):
        return space
    cov = initial_covariance(problem)
    chart = getattr(problem, "chart", None)
    return SearchSpace.of(problem.init_mean, cov, problem.lower, problem.upper, chart)


def effective_budget(optimizer: object, shared: Mapping[str, Any] | None) -> Budget:
    """The optimizer's budget (a :class:`Budget` in ``budget``, or the plain attributes
    ``max_iterations``, ``max_rollouts``, ``max_wall_time_s``) under the shared ``budget.*``
    keys; an error naming the keys when nothing limits the run.
    """
    own = getattr(optimizer, "budget", None)
    if not isinstance(own, Budget):
        own = Budget(**{k: getattr(optimizer, k, None) for k in BUDGET_KEYS})  # type: ignore[arg-type]
    budget = own.override(shared)
    if budget.unlimited:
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
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum: int, frame: Any) -> None:
        if flag.is_set():
            raise KeyboardInterrupt
        flag.set()

    signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


@dataclass
class _Start:
    """One start: the base space re-centred at ``offset``, scaled by ``scale``; its share of
    the budget, counted from ``begin`` (rollouts, iterations, seconds).
    """

    index: int
    offset: Array
    scale: float
    cost: float  # the origin's
    share: Budget | None
    begin: tuple[int, int, float]


class _Books:
    """The run's counters, best plan and history: the only place the budget is checked."""

    def __init__(self, problem: Any, budget: Budget, rng: Any, interrupted: Any, clock: Any):
        self.problem, self.space, self.budget, self.rng = problem, space_of(problem), budget, rng
        self.interrupted, self.clock, self.t0 = interrupted, clock, clock()
        self.rollouts = self.iterations = self.charged = 0  # charged: symbolic work's share
        self.best_cost, self.best_z = np.inf, np.zeros(self.space.dim)
        self.best_theta = self.space.to_plan(self.best_z)[0]
        self.rows: list[dict[str, Any]] = []
        self.last_batch: Array | None = None
        self.window: list[Array] = []  # numeric costs since the last history row
        self.row_batch: Array = np.full(1, np.nan)  # the last row's (NaN: it evaluated none)

    def elapsed(self) -> float:
        return self.clock() - self.t0

    def left(self, start: _Start | None) -> float:
        """Rollouts left (the run's and the start's share)."""
        left = [np.inf if self.budget.max_rollouts is None else self.budget.max_rollouts]
        if start is not None and start.share is not None and start.share.max_rollouts is not None:
            left.append(start.share.max_rollouts + start.begin[0])
        return min(left) - self.rollouts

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
        """Costs ``(K,)`` of base-space points (or of ``plans``), charged, NaN as ``+inf``; the
        rows beyond the rollouts left are not evaluated (``+inf``). The best is kept.
        """
        if plans is None:
            assert base_z is not None, "evaluate: points or plans"
            plans = self.space.to_plan(base_z)
        else:  # a gradient method's plans: the box is the problem's
            plans = np.clip(np.atleast_2d(plans), self.problem.lower, self.problem.upper)
        costs = np.full(plans.shape[0], np.inf)
        n = int(max(0, min(plans.shape[0], self.left(start))))
        if n:
            costs[:n] = finite_costs(self.problem.evaluate(plans[:n], self.rng).total)
            self.rollouts += n
            self.window.append(costs[:n])
        i = int(np.argmin(costs))
        if costs[i] < self.best_cost:
            self.best_cost, self.best_theta = float(costs[i]), plans[i].copy()
            z = self.space.from_plan(plans[i : i + 1]) if base_z is None else base_z[i : i + 1]
            self.best_z = self.space.project(z)[0]
        if n > 1:
            self.last_batch = plans[:n]
        return costs

    def record(self, start: int, own: Mapping[str, Any], callback: Any) -> None:
        """A history row: the common columns, ``start``, then the optimizer's own (the batch
        columns are NaN when the iteration evaluated no plan, e.g. an IPOPT iteration).
        """
        batch = np.concatenate(self.window) if self.window else np.full(1, np.nan)
        self.window, self.iterations = [], self.iterations + 1
        self.rows.append({"iteration": self.iterations} | self._books_columns(batch))
        self.rows[-1] |= {"start": start}
        self.rows[-1] |= {
            k: v for k, v in own.items() if k not in self.rows[-1] and k != "converged"
        }
        self.row_batch = batch
        if callback is not None:
            callback(self.rows[-1])

    def _books_columns(self, batch: Array) -> dict[str, Any]:
        """The counters' columns of a row whose iteration evaluated ``batch`` (NaN: none)."""
        finite = (
            np.nan if np.isnan(batch).all() else float(np.isfinite(batch[~np.isnan(batch)]).mean())
        )
        return {
            "rollouts": self.rollouts,
            "wall_time_s": self.elapsed(),
            "best": self.best_cost,
            "batch_best": float(np.nanmin(batch)) if not np.isnan(batch).all() else np.nan,
            "feasible_fraction": finite,
        }

    def close(self) -> None:
        """Fold the plans evaluated since the last row (a gradient method's final scoring of
        its iterates, a restart's screen that no start followed) into that row: its counters
        become the run's after them, so the history ends at the run's best plan and its last
        rollout, still one row per iteration.
        """
        if self.window and self.rows:
            batch = np.concatenate([self.row_batch, *self.window])
            self.window, self.row_batch = [], batch
            self.rows[-1] |= self._books_columns(batch)


class Meter:
    """The runner's books as a :class:`Descent` sees them during one start.

    It forwards the problem's attributes (``dim``, ``lower``, ``upper``, ``symbolic``, ...)
    except ``evaluate``, which is charged. The budget is no exception: what it cannot pay is
    refused and reported (``charge`` returns ``False``, ``evaluate`` ``+inf`` rows), and the
    method checks :meth:`exhausted` before each iteration; only a method that evaluates plans
    with nothing left, having ignored that check, gets an error naming the contract.

    Attributes:
        space: this start's standardized space (its origin is the start plan).
        start_plan, start_cost: the plan ``(m,)`` the start begins at, and its cost.
        index: the start's number in the run (0: the first; a method resets its run state).
    """

    def __init__(self, books: _Books, start: _Start, owner: Any, callback: Any) -> None:
        self._books, self._start, self._owner, self._callback = books, start, owner, callback
        self.problem, self.index = books.problem, start.index
        self.space = books.space.around(start.offset, start.scale)
        self.start_plan, self.start_cost = (
            self.space.to_plan(np.zeros((1, books.space.dim)))[0],
            start.cost,
        )

    def __getattr__(self, name: str) -> Any:
        return getattr(self.__dict__["problem"], name)

    def draws(self, k: int, rng: np.random.Generator) -> Array:
        """``k`` plans ``(k, m)`` from the start distribution (``N(0, I)`` in :attr:`space`)."""
        return self.space.to_plan(rng.standard_normal((k, self.space.dim)))

    def evaluate(self, thetas: Array, rng: Any = None) -> Array:
        """Costs ``(K,)`` of plans, charged 1 each; ``+inf`` for the rows the budget left
        could not pay (not evaluated). A method that evaluates with no rollout left has ignored
        :meth:`exhausted`: an error naming the contract.
        """
        if self.left() < 1:
            raise RuntimeError(
                f"optimizer: {type(self._owner).__name__}.descend evaluated plans after the "
                "budget was spent; a Descent checks meter.exhausted() before each iteration "
                "(docs/plugins.md)"
            )
        return self._books.evaluate(None, self._start, np.asarray(thetas, float))

    def charge(self, n: int) -> bool:
        """Spend ``n`` rollout-equivalents of symbolic work; ``False`` (nothing spent) when the
        rollouts left cannot pay for it.
        """
        if n > self._books.left(self._start):
            return False
        self._books.rollouts += int(n)
        self._books.charged += int(n)
        return True

    @property
    def rollouts(self) -> int:
        """Rollout-equivalents the run has spent (plans and symbolic work)."""
        return self._books.rollouts

    @property
    def charged(self) -> int:
        """The part of :attr:`rollouts` that :meth:`charge` spent (symbolic work)."""
        return self._books.charged

    def left(self) -> float:
        """Rollouts left to this start (``inf``: unlimited)."""
        return self._books.left(self._start)

    def iterations_left(self) -> float:
        """Iterations left to this start (``inf``: unlimited)."""
        books, share = self._books, self._start.share
        out = [np.inf if books.budget.max_iterations is None else books.budget.max_iterations]
        if share is not None and share.max_iterations is not None:
            out.append(share.max_iterations + self._start.begin[1])
        return min(out) - books.iterations

    def spent(self) -> int:
        """Rollout-equivalents this start has spent."""
        return self._books.rollouts - self._start.begin[0]

    def exhausted(self, need: int = 1, seconds: float = 0.0, iterations: bool = True) -> str | None:
        """What forbids spending ``need`` more rollouts (and ``seconds``), or ``None``: the
        budget key's status, or ``interrupted``; ``iterations=False`` leaves the iteration
        count out (the scoring of a method's final plans).
        """
        reason = self._books.stop_reason(self._start, need, seconds)
        if reason == "max_iterations" and not iterations:
            reason = None if need <= self.left() else "max_rollouts"
        return reason

    def record(self, row: Mapping[str, Any]) -> None:
        """One iteration's history row (the method's own columns)."""
        self._books.record(self._start.index, row, self._callback)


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

    Returns the :class:`OptimizeResult` of the best plan evaluated.

    Raises:
        ValueError: naming the key or the contract: a budget that limits nothing or allows no
            iteration, an optimizer of neither kind.
    """
    descent = isinstance(optimizer, Descent)
    if not descent and not isinstance(optimizer, AskTell):
        legacy = isinstance(optimizer, Optimizer)
        raise ValueError(
            f"optimizer: {type(optimizer).__name__} "
            + (
                "is written against the previous Optimizer contract"
                if legacy
                else "has no start/ask/tell methods"
            )
            + "; an optimizer is an ask/tell object in the standardized space (docs/plugins.md)"
        )
    limits = effective_budget(optimizer, budget)
    policy = RestartPolicy.from_config(getattr(optimizer, "restarts", None))
    status, index, info, population = None, 0, {}, None
    with _interruptible() as interrupted:
        books = _Books(problem, limits, rng, interrupted, clock)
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
            share = _share(books, policy, index)
            start = _Start(
                index,
                offset,
                scale,
                cost,
                share,
                (books.rollouts, books.iterations, books.elapsed()),
            )
            if books.stop_reason(start) is not None:
                break
            books.window = []
            if descent:
                info = dict(optimizer.descend(Meter(books, start, optimizer, callback), rng))
                status = info.pop("status", None)
                population = info.pop("population", None)
            else:
                status = _search(optimizer, books, start, policy, rng, callback)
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
    return OptimizeResult(
        books.best_theta.copy(),
        books.best_cost,
        books.rollouts,
        books.iterations,
        wall,
        pd.DataFrame(books.rows) if books.rows else pd.DataFrame(columns=list(HISTORY_COLUMNS)),
        str(final or status),
        books.last_batch if population is None else population,
        {"starts": index, **info},
    )


def _search(
    optimizer: AskTell,
    books: _Books,
    start: _Start,
    policy: RestartPolicy | None,
    rng: np.random.Generator,
    callback: Any,
) -> str:
    """One start's ask/tell loop; why it ended: a budget status, ``converged``, ``stalled`` (no
    new best for the policy's stall length) or ``interrupted``.
    """
    dim = books.space.dim
    optimizer.start(books.space.around(start.offset, start.scale), rng)
    optimizer.tell(np.zeros((1, dim)), np.array([start.cost]))  # known: no iteration
    stalls, limit = 0, None
    if policy is not None and policy.restart_on_stall:
        limit = -1.0  # set from the first batch's size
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
        z = (books.space.project(base_z) - start.offset) / start.scale
        own = dict(optimizer.tell(z, costs) or {})
        books.record(start.index, own, callback)
        if own.get("converged"):
            return "converged"
        stalls = stalls + 1 if books.best_cost >= previous else 0
        if limit is not None and policy is not None:
            if limit < 0:
                limit = policy.stall_limit(start.share or books.budget, len(asked))
            if limit is not None and stalls >= limit:
                return "stalled"
    return reason
