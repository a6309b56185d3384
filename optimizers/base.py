"""The ``Optimizer`` interface, its result, and the budget every optimizer shares.

An optimizer minimises a problem that offers (see :mod:`activeslam.planning.problem`)::

    dim, lower (m,), upper (m,), init_mean (m,), init_std (m,), [init_cov (m, m), chart]
    evaluate(thetas (K, m), rng) -> CostTerms   (.total (K,); +inf for infeasible plans)
    rollouts                                    (plans evaluated so far, the budget's unit)

and returns an :class:`OptimizeResult`. Every optimizer honours the same budget keys
(``max_iterations``, ``max_rollouts``, ``max_wall_time_s``) so that runs compare at equal compute.

The bookkeeping lives here, once, for every optimizer, built-in or plug-in:
:meth:`Optimizer.run` is the only entry point. It merges the optimizer's own budget keys with
the shared ``budget.*`` ones (the shared ones win), rejects a budget smaller than one iteration
naming the key, scores the start plan, and hands the method a :class:`BudgetedProblem`
(:mod:`activeslam.optimizers.budget`): a
counting wrapper that charges every rollout (and, through :meth:`BudgetedProblem.charge`, the
rollout-equivalents of symbolic work), refuses a batch that would overrun the budget, and keeps
the best plan evaluated. The method itself is the hook :meth:`Optimizer.minimize`. Whatever
the hook returns or raises, the result is the best plan evaluated (never worse than the start)
and its status names the budget that stopped it.

The history is the base's too: every row a method hands to the callback is stamped with the
:data:`HISTORY_COLUMNS`, computed here from the run's counters, so that they mean the same for
every optimizer (``docs/results.md`` lists them); the method's own columns follow under its
own names. A method therefore returns only what the base cannot know: an :class:`Outcome` (its
stop reason, its ``info`` scalars, the plans to draw), or a full :class:`OptimizeResult`, whose
bookkeeping fields the base replaces.

The Gaussian sampling search shared by cross-entropy and PI² is
:mod:`activeslam.optimizers.gaussian`.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
import pandas as pd

from activeslam.core.types import CostTerms

# the run's books live in activeslam.optimizers.budget; re-exported here, where optimizers import
# them
from activeslam.optimizers.budget import (  # noqa: F401
    BUDGET_KEYS,
    BUDGET_STATUS_KEYS,
    HISTORY_COLUMNS,
    Budget,
    BudgetedProblem,
    BudgetExhausted,
    OptimizeResult,
    finite_costs,
)
from activeslam.planning.space import covariance_root  # noqa: F401  (re-exported)

#: the callback a method calls after each iteration with its history row
Callback = Callable[[dict[str, Any]], None]


@runtime_checkable
class Problem(Protocol):
    """The problem an optimizer sees: a box of plans ``theta (m,)`` and a batched cost.

    The planning problem (:class:`activeslam.planning.problem.PlanningProblem`) and the test
    functions (:class:`activeslam.optimizers.problems.FunctionProblem`) satisfy it; inside
    :meth:`Optimizer.run` a method sees it through a :class:`BudgetedProblem`. A problem may
    also offer ``init_cov (m, m)`` (the samplers' start covariance,
    :func:`initial_covariance`) and ``chart`` (the samplers' coordinates, :func:`to_plan`);
    gradient methods need ``symbolic`` (:class:`SymbolicProblem`).

    Attributes:
        lower, upper: the box ``(m,)``.
        init_mean: the start plan ``(m,)`` (clipped to the box before it is scored).
        init_std: the per-parameter scale ``(m,)``.
    """

    lower: np.ndarray
    upper: np.ndarray
    init_mean: np.ndarray
    init_std: np.ndarray

    @property
    def dim(self) -> int:
        """``m``, the number of plan parameters."""
        ...

    @property
    def rollouts(self) -> int:
        """Plans evaluated so far (the budget's unit)."""
        ...

    def evaluate(self, thetas: np.ndarray, rng: np.random.Generator | None = None) -> CostTerms:
        """Score a batch of plans.

        Args:
            thetas: plans ``(K, m)``.
            rng: the source of the rollout noise, where the problem has any.

        Returns:
            :class:`CostTerms` with ``total (K,)`` (``+inf`` for an infeasible plan), the terms
            ``goal``, ``uncertainty``, ``control`` (each ``(K,)``) and ``feasible (K,)``.
        """
        ...


@runtime_checkable
class SymbolicProblem(Problem, Protocol):
    """A :class:`Problem` with a smoothed symbolic form, what the gradient methods need."""

    def symbolic(self, sharpness: float | None = None) -> Any:
        """The problem's smoothed symbolic form (not counted in ``rollouts``).

        Args:
            sharpness: how sharply the smoothed sensing range switches (1/m; ``None``: the
                problem's default). The planning problem takes more keyword options
                (:meth:`activeslam.planning.problem.PlanningProblem.symbolic`).

        Returns:
            An object with ``cost(theta)`` (a CasADi scalar of ``theta (m, 1)``),
            ``constraints(theta)`` (a list of ``(expr, lower, upper)``) and
            ``torch_cost(thetas (K, m)) -> (cost (K,), violation (K,))``
            (:class:`activeslam.planning.symbolic.SymbolicPlan`,
            :class:`activeslam.optimizers.problems.SymbolicFunction`).
        """
        ...


@runtime_checkable
class OptimizerProtocol(Protocol):
    """The optimizer interface as callers and the conformance suite use it today.

    :class:`Optimizer` (the base class the registry builds) satisfies it: callers use
    :meth:`run`; a method implements :meth:`minimize`, the hook :meth:`run` calls.

    Attributes:
        name: short name used in result tables.
        converges: whether the search converges on a smooth bounded problem (``False`` for
            baselines such as random draws).
    """

    name: str
    converges: bool

    def run(
        self,
        problem: Problem,
        rng: np.random.Generator,
        budget: Mapping[str, Any] | None = None,
        callback: Callback | None = None,
    ) -> OptimizeResult:
        """Minimise ``problem`` within the budget.

        Args:
            problem: the problem, plans ``(m,)``.
            rng: the run's only source of randomness.
            budget: the shared ``budget.*`` keys (``None`` entries keep the optimizer's own).
            callback: called with each history row.

        Returns:
            :class:`OptimizeResult`: the best plan evaluated ``theta (m,)``, its cost, the
            rollouts spent, the history and the status that stopped the run.
        """
        ...

    def minimize(
        self, problem: BudgetedProblem, rng: np.random.Generator, callback: Callback | None = None
    ) -> Outcome | OptimizeResult:
        """The method's search (the hook :meth:`run` calls).

        Args:
            problem: the budgeted problem, its start plan already scored.
            rng: the run's only source of randomness.
            callback: to be called after each iteration with the method's history row.

        Returns:
            An :class:`Outcome` (status, info, plans ``(K, m)`` to draw) or an
            :class:`OptimizeResult` of which the base keeps those three.
        """
        ...

    def rollouts_per_iteration(self) -> int:
        """Rollout-equivalents one iteration needs at least."""
        ...


@dataclass
class Outcome:
    """What a method's :meth:`Optimizer.minimize` hands back when the base keeps the books:
    why it stopped (``None``: the budget's reason, which the base knows), its own scalars for
    the result row, and the plans to draw (``None``: the last batch evaluated).
    """

    status: str | None = None
    info: dict = field(default_factory=dict)
    population: np.ndarray | None = None


class Optimizer(ABC):
    """Minimise a planning problem; one class + one YAML in ``conf/optimizer/`` per method.

    Callers use :meth:`run`, which owns the bookkeeping every optimizer shares; a method
    implements the hook :meth:`minimize`. An optimizer's own budget keys live in
    ``self.budget`` (a :class:`Budget` built from its YAML); :meth:`run` replaces it for the
    duration of the run by the effective budget (the shared ``budget.*`` keys win), less what
    the start plan cost, so an optimizer that reads ``self.budget`` stops on its own; one that
    does not is stopped by the :class:`BudgetedProblem` all the same.
    """

    name: str = "optimizer"
    #: a search that converges on a smooth bounded problem (False only for baselines such as
    #: random draws; the conformance suite then checks best-of-N instead of convergence)
    converges: bool = True

    @abstractmethod
    def minimize(
        self, problem: BudgetedProblem, rng: np.random.Generator, callback: Callback | None = None
    ) -> Outcome | OptimizeResult:
        """The method's search (the hook :meth:`run` calls).

        ``problem`` is a :class:`BudgetedProblem` whose start plan (``init_mean`` clipped to
        the bounds) is already evaluated (``problem.best_cost``); ``callback(row: dict)`` must
        be called after each iteration with the method's own columns (the base adds the
        :data:`HISTORY_COLUMNS`; the call counts the iteration against ``max_iterations``).
        Returns an :class:`Outcome`, or an :class:`OptimizeResult` of which the base keeps the
        status, info and population only: theta, cost, rollouts, iterations, wall time and
        history are the run's.
        """

    def rollouts_per_iteration(self) -> int:
        """Rollout-equivalents one iteration needs at least (``population`` if it has one): a
        budget below the start plan plus this is an error, not a run of zero iterations.
        """
        return int(getattr(self, "population", 1))

    def run(
        self,
        problem: Problem,
        rng: np.random.Generator,
        budget: Mapping[str, Any] | None = None,
        callback: Callback | None = None,
    ) -> OptimizeResult:
        """Minimise ``problem`` within the budget; the entry point for every caller.

        Args:
            problem: offers ``dim``, ``lower``, ``upper``, ``init_mean``, ``init_std``,
                ``evaluate`` (and ``symbolic`` for gradient methods).
            rng: the run's only source of randomness.
            budget: the shared budget (the config's ``budget:`` block, a mapping of
                :data:`BUDGET_KEYS`; ``None`` entries keep the optimizer's own values).
            callback: called with each history row.

        Returns the :class:`OptimizeResult` whose ``theta`` is the best plan evaluated (the
        start plan included, so never worse than the start), ``rollouts`` what the run spent,
        and ``status`` the budget that stopped it (``max_rollouts``, ``max_iterations``,
        ``max_wall_time``) or the method's own reason.

        Raises:
            ValueError: naming the key, for a bad budget or one that allows no iteration.
        """
        own = self.__dict__.get("budget")
        own_is_budget = isinstance(own, Budget)
        effective = self._effective_budget(own, budget)
        wrapped = BudgetedProblem(problem, effective, time.perf_counter())
        lower, upper = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
        wrapped.evaluate(np.clip(np.asarray(problem.init_mean, float), lower, upper)[None], rng)
        wrapped.__dict__["_window"] = [0, 0, np.inf]  # the start plan belongs to no iteration
        # an optimizer that reads self.budget stops itself after max_iterations rows, with its
        # own status (the limit here is one past it); one that does not is stopped here, at once
        history = _History(
            wrapped,
            callback,
            None
            if effective.max_iterations is None
            else effective.max_iterations + (1 if own_is_budget else 0),
        )
        if own_is_budget:
            self.budget = _granted(effective, wrapped)
        try:
            outcome = self._call_hook(wrapped, rng, history)
        finally:
            if isinstance(own, Budget):  # own_is_budget
                self.budget = own
        return self._result(wrapped, history.rows, outcome, effective)

    def _effective_budget(self, own, budget) -> Budget:
        """The run's budget: the optimizer's own keys overridden by the shared ``budget``
        ones; an error naming the key when it has no limit or allows no iteration.
        """
        if isinstance(own, Budget):
            effective = own.override(budget)
        else:  # an optimizer without budget keys of its own: the shared ones only
            effective = _shared_only(budget or {})
        if effective.unlimited:
            raise ValueError(
                f"optimizer: expected at least one of max_iterations, max_rollouts, "
                f"max_wall_time_s to be set (in the optimizer's YAML or as "
                f"budget.<key>); {self.name} has no limit"
            )
        per_iteration = max(1, int(self.rollouts_per_iteration()))
        if effective.max_rollouts is not None and effective.max_rollouts < 1 + per_iteration:
            raise ValueError(
                f"{effective.key('max_rollouts')}: expected at least {1 + per_iteration} (the "
                f"start plan and one iteration of {self.name}, which costs {per_iteration}), "
                f"got {effective.max_rollouts}"
            )
        return effective

    def _call_hook(self, wrapped: BudgetedProblem, rng, history) -> Outcome | OptimizeResult | None:
        """The hook, with the budget's stop taken as an ordinary end (``None``: no outcome)."""
        try:
            return self.minimize(wrapped, rng, callback=history)
        except BudgetExhausted:
            return None
        except RuntimeError as exc:  # raised through CasADi, which wraps callback exceptions
            if wrapped.stopped is None or "activeslam budget exhausted" not in str(exc):
                raise
            return None

    def _result(
        self, wrapped: BudgetedProblem, rows: list, outcome, effective: Budget
    ) -> OptimizeResult:
        """The run's result from its books; the method's outcome gives status, info and the
        plans to draw only. A budget that stopped the run before any iteration is an error
        naming its key: a result of the start plan alone would look like a run.
        """
        status = getattr(outcome, "status", None)
        if wrapped.stopped is not None and status not in BUDGET_STATUS_KEYS:
            status = wrapped.stopped
        history = pd.DataFrame(rows) if rows else pd.DataFrame(columns=list(HISTORY_COLUMNS))
        population = getattr(outcome, "population", None)
        result = OptimizeResult(
            wrapped.best_theta.copy(),
            float(wrapped.best_cost),
            wrapped.rollouts,
            len(rows),
            wrapped.elapsed(),
            history,
            status,
            wrapped.last_batch if population is None else population,
            dict(getattr(outcome, "info", None) or {}),
        )
        if result.iterations == 0 and result.status in BUDGET_STATUS_KEYS:
            key = effective.key(BUDGET_STATUS_KEYS[result.status])
            raise ValueError(
                f"{key}: the budget allowed no iteration of {self.name} (it stopped "
                f"after the start plan, {result.rollouts} rollouts); raise it"
            )
        return result

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not k.startswith("_"))
        return f"{type(self).__name__}({args})"


class _History:
    """The run's history rows, and the callback a method calls after each iteration: it stamps
    the row with the run's counters, passes it on, and stops the run at ``limit`` rows.
    """

    def __init__(self, wrapped: BudgetedProblem, callback, limit: int | None):
        self.wrapped, self.callback, self.limit = wrapped, callback, limit
        self.rows: list[dict] = []

    def __call__(self, row: dict):
        self.rows.append(self.wrapped.stamp(row))
        if self.callback is not None:
            self.callback(self.rows[-1])
        if self.limit is not None and len(self.rows) >= self.limit:
            self.wrapped.stop("max_iterations")
            raise BudgetExhausted("max_iterations")


def _granted(effective: Budget, wrapped: BudgetedProblem) -> Budget:
    """What is left of ``effective`` after the start plan, in the optimizer's own terms: the
    budget its ``self.budget`` reads during the run.
    """
    return Budget(
        max_iterations=effective.max_iterations,
        max_rollouts=None
        if effective.max_rollouts is None
        else effective.max_rollouts - wrapped.rollouts,
        max_wall_time_s=None
        if effective.max_wall_time_s is None
        else max(effective.max_wall_time_s - wrapped.elapsed(), 1e-9),
        origin=effective.origin,
    )


def _shared_only(budget) -> Budget:
    """A :class:`Budget` from the shared keys alone (for an optimizer without its own)."""
    values = {k: dict(budget).get(k) for k in BUDGET_KEYS}
    unknown = set(dict(budget)) - set(BUDGET_KEYS)
    if unknown:
        raise ValueError(
            f"budget.{sorted(unknown)[0]}: unknown key (expected one of {list(BUDGET_KEYS)})"
        )
    return Budget(**values, origin={k: f"budget.{k}" for k in BUDGET_KEYS})


def initial_covariance(problem: Problem) -> np.ndarray:
    """``(m, m)``: the covariance the sampling optimizers (and ``random``) start from.

    A problem may offer ``init_cov`` (the planning problem's is shaped by the plan's kinematics,
    :meth:`activeslam.model.scenario.Scenario.initial_covariance`); otherwise it is
    ``diag(init_std^2)``.
    """
    cov = getattr(problem, "init_cov", None)
    if cov is None:
        return np.diag(np.asarray(problem.init_std, float) ** 2)
    return np.array(cov, dtype=float)


def start_draws(problem: Problem, rng: np.random.Generator, k: int) -> np.ndarray:
    """``k`` plans ``(k, m)`` drawn from the distribution every search starts from:
    ``N(init_mean, initial_covariance(problem))`` in the problem's sampling coordinates (its
    chart, :func:`to_plan`), clipped to the box there. The planning problem's is shaped so that
    no direction moves a robot's end point by much more than ``scenario.endpoint_init_std``
    (:meth:`activeslam.model.scenario.Scenario.initial_covariance`); a plain
    ``N(init_mean, init_std^2)`` draw can miss the target by metres.
    """
    lower, upper = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
    mean = from_plan(problem, np.clip(problem.init_mean, lower, upper))[0]
    root = covariance_root(initial_covariance(problem))
    return to_plan(
        problem, np.clip(mean + rng.standard_normal((k, mean.size)) @ root.T, lower, upper)
    )


def to_plan(problem: Problem, u: np.ndarray) -> np.ndarray:
    """Plans ``(K, m)`` for points ``u (K, m)`` of the coordinates the samplers draw in: the
    problem's ``chart`` where it has one (the planning problem's end-point coordinates,
    :class:`activeslam.model.chart.EndPointChart`), else ``u`` itself.
    """
    chart = getattr(problem, "chart", None)
    return np.atleast_2d(u) if chart is None else chart.to_plan(u)


def from_plan(problem: Problem, thetas: np.ndarray) -> np.ndarray:
    """The samplers' coordinates ``(K, m)`` of plans ``thetas (K, m)`` (inverse of
    :func:`to_plan`).
    """
    chart = getattr(problem, "chart", None)
    return np.atleast_2d(np.asarray(thetas, float)) if chart is None else chart.from_plan(thetas)
