"""One runner for every sampling optimizer: the loop, the budget, the best plan, the history.

A sampling optimizer is a small ask/tell object (:class:`AskTell`) that searches the problem's
standardized space (:class:`activeslam.planning.space.SearchSpace`: points ``z`` whose start
distribution is ``N(0, I)``). The runner owns everything else, the same way for every optimizer,
built-in or a user's:

* the loop: after ``opt.start(space, rng)``, ``opt.tell`` of the origin (the start plan, scored
  already, or a restart's centre) and its cost; then ``Z = opt.ask(rng)``, the plans
  ``space.to_plan(Z)`` rolled out, ``opt.tell(Z, costs)`` with ``Z`` projected onto the box (the
  points that stand for what was evaluated) and NaN costs as ``+inf``. One ask/tell is one
  iteration;
* the budget, here only: ``max_rollouts`` (the start plan counts; a batch that would overrun it
  is cut to what is left, so the budget is spent exactly and never exceeded), ``max_iterations``
  and ``max_wall_time_s`` (checked before each batch);
* the best plan evaluated (the start plan, ``z = 0``, included: never worse than the start);
* the history: one row per iteration with :data:`HISTORY_COLUMNS`, then ``start`` and the
  optimizer's own columns (what ``tell`` returns);
* restarts (:class:`~activeslam.optimizers.restart_policy.RestartPolicy`, the optimizer's
  ``restarts``): planned starts split the budget; a start that converges or stalls (no new best
  for the policy's stall length) is followed by a screen of draws around the best point at
  spreads ``3^-j`` and a new start in the space re-centred there
  (:meth:`~activeslam.planning.space.SearchSpace.around`), where it again starts from ``N(0, I)``;
* Ctrl-C (SIGINT): the run stops after the batch in flight with the best plan so far and status
  ``interrupted``; a second Ctrl-C interrupts at once.

A ``tell`` that returns ``{"converged": True, ...}`` ends the start (status ``converged`` when no
restart follows). The contract is written out for plug-in authors in ``docs/plugins.md``.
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
    HISTORY_COLUMNS,
    Budget,
    OptimizeResult,
    finite_costs,
)
from activeslam.optimizers.restart_policy import RestartPolicy
from activeslam.planning.space import SearchSpace

__all__ = [
    "HISTORY_COLUMNS",
    "AskTell",
    "OptimizeResult",
    "StandardizedView",
    "effective_budget",
    "minimize",
    "run",
    "space_of",
]

#: ratio between consecutive spreads of a restart's screen
SCALE_RATIO = 3.0


@runtime_checkable
class AskTell(Protocol):
    """A sampling optimizer: the three methods a plug-in writes (state lives on the object)."""

    def start(self, space: SearchSpace, rng: np.random.Generator) -> None:
        """Begin a search in ``space`` (again, at a restart): its start distribution is
        ``N(0, I)``, its dimension ``space.dim``.
        """

    def ask(self, rng: np.random.Generator) -> NDArray[np.float64]:
        """The next batch of points ``(K, space.dim)``."""

    def tell(self, z: NDArray[np.float64], costs: NDArray[np.float64]) -> Mapping[str, Any] | None:
        """The batch's costs ``(K,)`` (``+inf``: infeasible) at points ``z (K, dim)``; may hold
        fewer rows than asked (the budget's last batch). Returns the optimizer's own history
        columns, or ``None``; ``converged: True`` among them ends the start. Right after
        ``start``, before any ``ask``, the runner tells the origin and its cost (the start plan,
        or a restart's centre): ``z`` one row of zeros; that call is no iteration.
        """


def space_of(problem: Any) -> SearchSpace:
    """The problem's standardized space: its own ``space``, or (a test function) the one of
    ``N(init_mean, init_cov or diag(init_std^2))`` over the box ``[lower, upper]``.
    """
    space = getattr(problem, "space", None)
    if isinstance(space, SearchSpace):
        return space
    cov = initial_covariance(problem)
    chart = getattr(problem, "chart", None)
    return SearchSpace.of(problem.init_mean, cov, problem.lower, problem.upper, chart)


def effective_budget(optimizer: object, shared: Mapping[str, Any] | None) -> Budget:
    """The optimizer's own budget (a :class:`Budget` in ``budget``, or plain attributes
    ``max_iterations``, ``max_rollouts``, ``max_wall_time_s``) under the shared ``budget.*``
    keys; an error naming the keys when nothing limits the run.
    """
    own = getattr(optimizer, "budget", None)
    if not isinstance(own, Budget):
        own = Budget(
            max_iterations=getattr(optimizer, "max_iterations", None),
            max_rollouts=getattr(optimizer, "max_rollouts", None),
            max_wall_time_s=getattr(optimizer, "max_wall_time_s", None),
        )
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
    """One start: its space is the base one re-centred at ``offset`` and scaled by ``scale``
    (``z_base = offset + scale z``), and its share of the budget, counted from ``begin``.
    """

    offset: NDArray[np.float64]
    scale: float
    share: Budget | None
    begin: tuple[int, int, float]  # rollouts, iterations, seconds at its start
    stalls: int = 0
    stall_limit: float | None = None


class _Books:
    """The run's counters, best plan and history: the only place the budget is checked."""

    def __init__(
        self, problem: Any, space: SearchSpace, budget: Budget, rng: Any, clock: Callable[[], float]
    ) -> None:
        self.problem, self.base, self.budget, self.rng, self.clock = (
            problem,
            space,
            budget,
            rng,
            clock,
        )
        self.t0 = clock()
        self.rollouts = self.iterations = 0
        self.best_cost, self.best_z = np.inf, np.zeros(space.dim)
        self.best_theta = space.to_plan(self.best_z)[0]
        self.rows: list[dict[str, Any]] = []
        self.last_batch: NDArray[np.float64] | None = None

    def elapsed(self) -> float:
        """Seconds since the run began."""
        return self.clock() - self.t0

    def stop_reason(self, start: _Start | None = None) -> str | None:
        """The budget (the run's, then the start's share) that forbids another batch."""
        reason = self.budget.exhausted(self.iterations, self.rollouts, self.elapsed(), 1)
        if reason is None and start is not None and start.share is not None:
            r0, i0, t0 = start.begin
            reason = start.share.exhausted(
                self.iterations - i0, self.rollouts - r0, self.elapsed() - t0, 1
            )
        return reason

    def cap(self, z: NDArray[np.float64], start: _Start | None) -> NDArray[np.float64]:
        """``z`` cut to the rollouts left (the run's and the start's share)."""
        left = [np.inf]
        if self.budget.max_rollouts is not None:
            left.append(self.budget.max_rollouts - self.rollouts)
        if start is not None and start.share is not None and start.share.max_rollouts is not None:
            left.append(start.share.max_rollouts - (self.rollouts - start.begin[0]))
        n = min(left)
        return z if n >= z.shape[0] else z[: max(int(n), 0)]

    def evaluate(self, base_z: NDArray[np.float64]) -> NDArray[np.float64]:
        """Costs ``(K,)`` (NaN as ``+inf``) of base-space points, charged; the best kept."""
        plans = self.base.to_plan(base_z)
        costs = finite_costs(self.problem.evaluate(plans, self.rng).total)
        self.rollouts += plans.shape[0]
        i = int(np.argmin(costs))
        if costs[i] < self.best_cost:
            self.best_cost = float(costs[i])
            self.best_z, self.best_theta = self.base.project(base_z[i : i + 1])[0], plans[i]
        if plans.shape[0] > 1:
            self.last_batch = plans
        return costs


def _screen(
    books: _Books, policy: RestartPolicy, rng: np.random.Generator
) -> tuple[NDArray[np.float64], float, float]:
    """Where a restart begins: ``(offset, scale, cost)`` from draws around the best point (or
    the origin, ``restart_from: initial``) at spreads ``3^-j``: the best of the draws and the
    centre (and its cost), with the largest spread at which some draw beats the centre (else the
    smallest).
    """
    n = max(1, policy.screen)
    if books.budget.max_rollouts is not None:
        n = max(1, min(n, (books.budget.max_rollouts - books.rollouts) // 2))
    initial = policy.restart_from == "initial"
    centre, centre_cost = (
        (np.zeros(books.base.dim), np.inf) if initial else (books.best_z.copy(), books.best_cost)
    )
    scales = SCALE_RATIO ** -(np.arange(n) % policy.screen_scales)
    z = centre + scales[:, None] * rng.standard_normal((n, books.base.dim))
    costs = books.evaluate(z)
    better = costs < centre_cost
    scale = float(scales[better].max() if better.any() else scales.min())
    i = int(np.argmin(costs))
    if costs[i] < centre_cost or not np.isfinite(centre_cost):
        centre, centre_cost = books.base.project(z[i : i + 1])[0], float(costs[i])
    return centre, scale, centre_cost


def _share(books: _Books, policy: RestartPolicy | None, index: int) -> Budget | None:
    """Start ``index``'s share: a planned start ``i`` of ``n`` gets ``left / (n - i)`` of the
    rollouts and iterations left; the last planned start and a restart get all that is left.
    """
    if policy is None or index >= policy.starts - 1:
        return None
    parts = policy.starts - index
    b = books.budget
    iters = None if b.max_iterations is None else (b.max_iterations - books.iterations) // parts
    rolls = None if b.max_rollouts is None else (b.max_rollouts - books.rollouts) // parts
    if (iters is not None and iters < 1) or (rolls is not None and rolls < 2):
        return None  # too little to split: this start takes it all
    return Budget(iters, rolls, None)


def run(
    optimizer: AskTell,
    problem: Any,
    rng: np.random.Generator,
    budget: Mapping[str, Any] | None = None,
    callback: Callable[[dict[str, Any]], None] | None = None,
    clock: Callable[[], float] = time.perf_counter,
) -> OptimizeResult:
    """Minimise ``problem`` with the ask/tell ``optimizer`` within the budget.

    Args:
        optimizer: an :class:`AskTell` (its ``budget`` and ``restarts`` attributes, if any, are
            its own budget keys and restart policy).
        problem: offers ``evaluate(thetas (K, m), rng) -> CostTerms`` and a ``space`` (or
            ``init_mean``, ``init_std``, ``lower``, ``upper`` for a test function).
        rng: the run's only source of randomness.
        budget: the shared ``budget.*`` keys (``None`` entries keep the optimizer's own).
        callback: called with each history row.
        clock: the wall clock the time budget reads.

    Returns the :class:`OptimizeResult` of the best plan evaluated.

    Raises:
        ValueError: naming the key, for a budget that limits nothing or allows no iteration.
    """
    limits = effective_budget(optimizer, budget)
    policy = RestartPolicy.from_config(getattr(optimizer, "restarts", None))
    space = space_of(problem)
    books = _Books(problem, space, limits, rng, clock)
    start_cost = float(books.evaluate(np.zeros((1, space.dim)))[0])  # the start plan: z = 0
    status, index = None, 0
    with _interruptible() as interrupted:
        while True:
            if index == 0 or (policy is not None and index < policy.starts):
                # a planned start: N(0, I) afresh around the start plan
                offset, scale, origin_cost = np.zeros(space.dim), 1.0, start_cost
            elif (
                policy is not None
                and policy.restart_on_stall
                and (policy.restart_limit is None or index - policy.starts < policy.restart_limit)
            ):
                offset, scale, origin_cost = _screen(books, policy, rng)
            else:
                break
            start = _Start(
                offset,
                scale,
                _share(books, policy, index),
                (books.rollouts, books.iterations, books.elapsed()),
            )
            if books.stop_reason(start) is not None:
                break
            optimizer.start(space.around(offset, scale), rng)
            optimizer.tell(np.zeros((1, space.dim)), np.array([origin_cost]))  # known: no row
            status = _search(optimizer, books, start, index, policy, rng, callback, interrupted)
            index += 1
            if status == "interrupted" or books.stop_reason() is not None:
                break
    if books.iterations == 0 and status != "interrupted":
        raise ValueError(
            f"{limits.key('max_rollouts')}: the budget allowed no iteration of "
            f"{type(optimizer).__name__} after the start plan ({books.rollouts} rollouts); "
            "raise it"
        )
    final = "interrupted" if status == "interrupted" else books.stop_reason() or status
    return OptimizeResult(
        books.best_theta.copy(),
        books.best_cost,
        books.rollouts,
        books.iterations,
        books.elapsed(),
        pd.DataFrame(books.rows),
        str(final),
        books.last_batch,
        {"starts": index},
    )


def _search(
    optimizer: AskTell,
    books: _Books,
    start: _Start,
    index: int,
    policy: RestartPolicy | None,
    rng: np.random.Generator,
    callback: Callable[[dict[str, Any]], None] | None,
    interrupted: threading.Event,
) -> str:
    """One start's ask/tell loop; returns why it ended: a budget status, ``converged``,
    ``stalled`` (no new best for the policy's stall length) or ``interrupted``.
    """
    while True:
        if interrupted.is_set():
            return "interrupted"
        reason = books.stop_reason(start)
        if reason is not None:
            return reason
        asked = np.asarray(optimizer.ask(rng), dtype=float)
        if asked.ndim != 2 or asked.shape[1] != books.base.dim or asked.shape[0] < 1:
            raise ValueError(
                f"optimizer: {type(optimizer).__name__}.ask returned shape {asked.shape}, "
                f"expected (K, {books.base.dim}) with K >= 1"
            )
        base_z = start.offset + start.scale * books.cap(asked, start)
        previous = books.best_cost
        costs = books.evaluate(base_z)
        own = dict(
            optimizer.tell((books.base.project(base_z) - start.offset) / start.scale, costs) or {}
        )
        books.iterations += 1
        row = {
            "iteration": books.iterations,
            "rollouts": books.rollouts,
            "wall_time_s": books.elapsed(),
            "best": books.best_cost,
            "batch_best": float(costs.min()),
            "feasible_fraction": float(np.isfinite(costs).mean()),
            "start": index,
            **{k: v for k, v in own.items() if k != "converged"},
        }
        books.rows.append(row)
        if callback is not None:
            callback(row)
        if own.get("converged"):
            return "converged"
        start.stalls = start.stalls + 1 if books.best_cost >= previous else 0
        if policy is not None and policy.restart_on_stall:
            if start.stall_limit is None:
                start.stall_limit = policy.stall_limit(start.share or books.budget, len(asked))
            if start.stall_limit is not None and start.stalls >= start.stall_limit:
                return "stalled"


#: a legacy optimizer's box in the standardized space: beyond 5 start spreads the map clips to
#: the plan box anyway
LEGACY_BOUND = 5.0


class StandardizedView:
    """A problem as a legacy ``Optimizer`` subclass sees it: the standardized space itself.

    ``init_mean`` is the origin, ``init_std`` ones, the box ``+-LEGACY_BOUND``; ``evaluate``
    maps points to plans. So a plug-in written against the previous contract (sampling
    ``N(init_mean, init_std^2)``) draws the start distribution every built-in draws.
    """

    def __init__(self, problem: Any, space: SearchSpace) -> None:
        self.problem, self.space = problem, space
        self.dim = space.dim
        self.init_mean, self.init_std = np.zeros(space.dim), np.ones(space.dim)
        self.lower = np.full(space.dim, -LEGACY_BOUND)
        self.upper = np.full(space.dim, LEGACY_BOUND)

    @property
    def rollouts(self) -> int:
        """Plans the wrapped problem has evaluated."""
        return int(self.problem.rollouts)

    def evaluate(self, z: NDArray[np.float64], rng: np.random.Generator | None = None) -> Any:
        """The costs of the plans of points ``z (K, m)``."""
        return self.problem.evaluate(self.space.to_plan(z), rng)


def minimize(
    optimizer: Any,
    problem: Any,
    rng: np.random.Generator,
    budget: Mapping[str, Any] | None = None,
    callback: Callable[[dict[str, Any]], None] | None = None,
) -> OptimizeResult:
    """Run any optimizer on ``problem``: the one entry point of the app and the checks.

    An :class:`AskTell` goes through :func:`run`. A subclass of the previous contract's
    ``activeslam.optimizers.base.Optimizer`` runs its own ``run`` on the problem's
    :class:`StandardizedView` (its plans mapped back), except the gradient methods that
    declare ``plan_coordinates = True`` (casadi, scp, torch_adam: they differentiate the plan
    itself). Anything else is an error naming the contract.
    """
    if isinstance(optimizer, AskTell):
        return run(optimizer, problem, rng, budget, callback)
    if isinstance(optimizer, Optimizer):
        if getattr(optimizer, "plan_coordinates", False):
            return optimizer.run(problem, rng, budget=budget, callback=callback)
        space = space_of(problem)
        result = optimizer.run(StandardizedView(problem, space), rng, budget, callback)
        result.theta = space.to_plan(result.theta)[0]
        if result.population is not None:
            result.population = space.to_plan(result.population)
        return result
    raise ValueError(
        f"optimizer: {type(optimizer).__name__} has no start/ask/tell methods; an optimizer "
        "is an ask/tell object (docs/plugins.md)"
    )
