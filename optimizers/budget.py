"""The books of one optimizer run: the budget, the counting wrapper that keeps it, the history.

:class:`Budget` holds the compute limits every optimizer honours (``max_iterations``,
``max_rollouts``, ``max_wall_time_s``, each from the optimizer's YAML or the shared
``budget.*`` keys). :class:`BudgetedProblem` is the problem as a method sees it inside
:meth:`activeslam.optimizers.base.Optimizer.run`: it charges every rollout (and, through
:meth:`~BudgetedProblem.charge`, the rollout-equivalents of symbolic work), refuses what would
overrun the budget, keeps the best plan evaluated, and stamps each history row with the
:data:`HISTORY_COLUMNS`, which therefore mean the same for every optimizer.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from activeslam.core.params import Integer, Real, validate_fields
from activeslam.core.types import CostTerms

#: columns every optimizer's history has (one row per iteration), stamped by
#: :meth:`Optimizer.run` so they mean the same for every optimizer: the 1-based iteration; the
#: run's rollout-equivalents so far (the start plan included: the unit of ``result.rollouts``);
#: seconds since the run began; the best numeric cost evaluated so far (the start plan
#: included); the best cost of the plans evaluated since the previous row; the share of them with
#: a finite cost (both NaN when the iteration evaluated none, e.g. an IPOPT iteration on the
#: symbolic form)
HISTORY_COLUMNS = (
    "iteration",
    "rollouts",
    "wall_time_s",
    "best",
    "batch_best",
    "feasible_fraction",
)


#: the budget keys every optimizer honours (its own YAML keys and the shared ``budget.*`` ones)
BUDGET_KEYS = ("max_iterations", "max_rollouts", "max_wall_time_s")
#: result statuses that mean "a budget stopped it", and the key each one names
BUDGET_STATUS_KEYS = {
    "max_iterations": "max_iterations",
    "max_rollouts": "max_rollouts",
    "max_wall_time": "max_wall_time_s",
}


@dataclass
class OptimizeResult:
    """What a run returns, for every optimizer: the best plan and the run's books."""

    theta: np.ndarray  # (m,) the best plan evaluated
    cost: float  # its cost
    rollouts: int  # plans evaluated (rollout-equivalents for gradient methods)
    iterations: int
    wall_time_s: float
    history: pd.DataFrame  # HISTORY_COLUMNS (then ``start`` and the optimizer's own columns)
    status: str | None  # why it stopped: converged | max_iterations | max_rollouts |
    #                     max_wall_time | interrupted | ... (None: no reason was given)
    population: np.ndarray | None = None  # the last batch of plans (K, m), for figures
    info: dict = field(default_factory=dict)  # the optimizer's scalars for the result row


@dataclass(frozen=True)
class Budget:
    """Compute budget shared by every optimizer. ``None`` means unlimited (not all may be).

    ``origin`` maps each key to the config key it came from (``optimizer.max_rollouts`` or the
    shared ``budget.max_rollouts``), so that an error names the key the user actually set.
    """

    max_iterations: int | None = 100
    max_rollouts: int | None = None
    max_wall_time_s: float | None = None
    origin: dict = field(default_factory=dict, compare=False)

    _parameter_constraints: ClassVar[dict] = {
        "max_iterations": [Integer(1), None],
        "max_rollouts": [Integer(1), None],
        "max_wall_time_s": [Real(0, closed="neither"), None],
    }

    def __post_init__(self) -> None:
        # an error names the argument (the app prefixes the optimizer's group), or the shared
        # budget.<key> it came from
        validate_fields(self, names=self.origin)

    @property
    def unlimited(self) -> bool:
        """``True`` when no budget entry is set."""
        return all(getattr(self, k) is None for k in BUDGET_KEYS)

    def key(self, name: str) -> str:
        """The config key a budget entry came from (``optimizer.<name>`` unless shared)."""
        return self.origin.get(name, f"optimizer.{name}")

    def override(self, shared: Mapping[str, Any] | None) -> Budget:
        """This budget with the non-null entries of ``shared`` (a mapping of
        :data:`BUDGET_KEYS`, the config's ``budget:`` block) in place of its own.
        """
        if shared is None:
            return self
        if isinstance(shared, Budget):
            shared = {k: getattr(shared, k) for k in BUDGET_KEYS}
        try:
            items = dict(shared).items()
        except (TypeError, ValueError):
            raise ValueError(
                f"budget: expected a mapping of {list(BUDGET_KEYS)}, got {shared!r}"
            ) from None
        values = {k: getattr(self, k) for k in BUDGET_KEYS}
        origin = dict(self.origin)
        for key, value in items:
            if key not in BUDGET_KEYS:
                raise ValueError(f"budget.{key}: unknown key (expected one of {list(BUDGET_KEYS)})")
            if value is not None:
                values[key], origin[key] = value, f"budget.{key}"
        return Budget(**values, origin=origin)

    def exhausted(
        self, iterations: int, rollouts: int, elapsed: float, next_rollouts: int = 0
    ) -> str | None:
        """The reason to stop before spending ``next_rollouts`` more, or ``None``."""
        if self.max_iterations is not None and iterations >= self.max_iterations:
            return "max_iterations"
        if self.max_rollouts is not None and rollouts + next_rollouts > self.max_rollouts:
            return "max_rollouts"
        if self.max_wall_time_s is not None and elapsed >= self.max_wall_time_s:
            return "max_wall_time"
        return None


class BudgetExhausted(Exception):
    """Raised by :class:`BudgetedProblem` when a batch would overrun the budget; the base
    class's :meth:`Optimizer.run` catches it. Private to the optimizer core: optimizers need not
    catch it (a cooperative one checks :meth:`BudgetedProblem.exhausted` first).
    """

    def __init__(self, reason: str):
        super().__init__(f"activeslam budget exhausted: {reason}")
        self.reason = reason


class BudgetedProblem:
    """The problem as an optimizer sees it inside :meth:`Optimizer.run`: a counting wrapper.

    It forwards everything to the wrapped problem (``dim``, bounds, ``init_*``, ``symbolic``,
    ...) and owns the run's bookkeeping:

    * ``rollouts``: rollout-equivalents spent in this run (read-only). ``evaluate`` charges one
      per plan; gradient methods charge their symbolic work with :meth:`charge`.
    * the budget: a batch (or a charge) that would exceed ``max_rollouts``, or that arrives
      after ``max_wall_time_s``, is refused whole with :class:`BudgetExhausted`, and every later
      one too (``stopped`` says why). The refusal is recorded before it is raised, so an
      optimizer that swallows the exception (CasADi turns exceptions inside IPOPT callbacks into
      failed evaluations) still ends with the right status.
    * the best-so-far: ``best_theta`` / ``best_cost``, the lowest finite cost of every plan
      evaluated (NaN counts as ``+inf``), so the run's result is the best plan evaluated.
    * ``last_batch``: the latest batch of more than one plan (the figures' sampled plans).
    * ``symbolic_rollouts``: the part of ``rollouts`` charged with :meth:`charge`; and the
      plans evaluated (and the finite ones among them) since the last history row, for its
      ``feasible_fraction``.
    """

    def __init__(self, problem, budget: Budget, t0: float | None = None):
        self.__dict__.update(
            inner=problem,
            budget=budget,
            t0=time.perf_counter() if t0 is None else t0,
            _rollouts=0,
            stopped=None,
            best_cost=np.inf,
            best_theta=None,
            last_batch=None,
            iterations=0,
            symbolic_rollouts=0,
            _window=[0, 0, np.inf],
        )

    def __getattr__(self, name: str) -> Any:  # only called for what the wrapper does not define
        return getattr(self.__dict__["inner"], name)

    @property
    def rollouts(self) -> int:
        """Rollout-equivalents spent so far (plans evaluated plus symbolic work charged)."""
        return self._rollouts

    def elapsed(self) -> float:
        """Seconds since the run started."""
        return time.perf_counter() - self.t0

    def exhausted(self, iterations: int | None = None, next_rollouts: int = 0) -> str | None:
        """The budget that forbids spending ``next_rollouts`` more (after ``iterations``
        iterations; ``None``: the count the base has seen), or ``None``.
        """
        if self.stopped is not None:
            return self.stopped
        return self.budget.exhausted(
            self.iterations if iterations is None else iterations,
            self._rollouts,
            self.elapsed(),
            next_rollouts,
        )

    def charge(self, n: int) -> None:
        """Spend ``n`` rollout-equivalents of symbolic work, or raise :class:`BudgetExhausted`."""
        self._spend(n)
        self.__dict__["symbolic_rollouts"] += int(n)

    def _spend(self, n: int) -> None:
        n = int(n)
        if self.stopped is None:
            budget = self.budget
            if budget.max_wall_time_s is not None and self.elapsed() >= budget.max_wall_time_s:
                self.__dict__["stopped"] = "max_wall_time"
            elif budget.max_rollouts is not None and self._rollouts + n > budget.max_rollouts:
                self.__dict__["stopped"] = "max_rollouts"
        if self.stopped is not None:
            raise BudgetExhausted(self.stopped)
        self.__dict__["_rollouts"] += n

    def stop(self, reason: str) -> None:
        """Refuse every later batch (the base calls this when the iterations are spent)."""
        if self.stopped is None:
            self.__dict__["stopped"] = reason

    def evaluate(self, thetas: np.ndarray, rng: np.random.Generator | None = None) -> CostTerms:
        """The inner problem's ``evaluate``, charged ``K`` rollouts (or refused with
        :class:`BudgetExhausted`); keeps the best plan seen (clipped to the bounds).
        """
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        self._spend(thetas.shape[0])
        terms = self.inner.evaluate(thetas, rng)
        costs = finite_costs(terms.total)
        self._window[0] += costs.size
        self._window[1] += int(np.isfinite(costs).sum())
        if costs.size:
            self._window[2] = min(self._window[2], float(costs.min()))
        if costs.size:
            i = int(np.argmin(costs))
            if costs[i] < self.best_cost or self.best_theta is None:
                lower = np.asarray(self.inner.lower, float)
                upper = np.asarray(self.inner.upper, float)
                self.__dict__.update(
                    best_cost=float(costs[i]), best_theta=np.clip(thetas[i], lower, upper)
                )
        if thetas.shape[0] > 1:
            self.__dict__["last_batch"] = thetas.copy()
        return terms

    def stamp(self, row: dict) -> dict:
        """``row`` with the :data:`HISTORY_COLUMNS` of the iteration just ended (the base's
        history row; it counts the iteration).
        """
        n, finite, batch_best = self._window
        self.__dict__["_window"] = [0, 0, np.inf]
        self.__dict__["iterations"] += 1
        common = {
            "iteration": self.iterations,
            "rollouts": self._rollouts,
            "wall_time_s": self.elapsed(),
            "best": self.best_cost,
            "batch_best": batch_best if n else np.nan,
            "feasible_fraction": finite / n if n else np.nan,
        }
        return common | {k: v for k, v in row.items() if k not in common}


def finite_costs(costs: np.ndarray) -> np.ndarray:
    """Costs with NaN mapped to ``+inf`` (NaN is never better than anything)."""
    costs = np.asarray(costs, dtype=float)
    return np.where(np.isnan(costs), np.inf, costs)
