"""The budget every optimizer honours, the result every run returns, the history's columns.

:class:`Budget` holds the compute limits (``max_iterations``, ``max_rollouts``,
``max_wall_time_s``, each from the optimizer's YAML or the shared ``budget.*`` keys); the runner
(:mod:`activeslam.optimizers.runner`) is the only place they are enforced. The unit of
``max_rollouts`` is the rollout-equivalent, the same for every optimizer:

* a numeric ``problem.evaluate`` of K plans: K;
* a symbolic cost: :data:`COST_COST` = 1;
* a gradient (cost and reverse-mode gradient in one call): :data:`GRADIENT_COST` = 5, the
  ratio of gradient to cost time (reverse-mode theory bounds it by a small constant, Griewank &
  Walther, *Evaluating Derivatives*; ``benchmarks/bench_gradient_cost.py`` measures it on every
  scenario). casadi, scp and torch_adam are charged this one constant;
* a cost Hessian: ``GRADIENT_COST * m`` (m Hessian-vector products, each about a gradient);
* constraint values and their Jacobian: not charged (the obstacle clearances come from a
  pose-only rollout, a small fraction of one belief cost; the same benchmark measures it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from activeslam.core.params import Integer, Real, validate_fields

#: columns every optimizer's history has (one row per iteration), written by the runner so
#: they mean the same for every optimizer: the 1-based iteration; the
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


#: rollout-equivalents of a symbolic cost and of a gradient (the module docstring)
COST_COST, GRADIENT_COST = 1, 5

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


def finite_costs(costs: np.ndarray) -> np.ndarray:
    """Costs with NaN mapped to ``+inf`` (NaN is never better than anything)."""
    costs = np.asarray(costs, dtype=float)
    return np.where(np.isnan(costs), np.inf, costs)
