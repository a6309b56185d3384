"""The budget every optimizer honours, the result every run returns, the history's columns.

The runner (:mod:`activeslam.optimizers.runner`) alone enforces :class:`Budget`. The unit of
``max_rollouts`` is the rollout-equivalent, the same for every optimizer: a numeric evaluation
of K plans K; a symbolic cost :data:`COST_COST`; a cost and its reverse-mode gradient
:data:`GRADIENT_COST` (``benchmarks/bench_gradient_cost.py`` measures the ratio); a cost Hessian
``GRADIENT_COST * m``; constraint values and their Jacobian nothing (a pose-only rollout).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from activeslam.core.params import Integer, Real, validate_fields

#: the columns the runner writes first in every history row (their meaning: docs/results.md)
HISTORY_COLUMNS = (
    "iteration",
    "rollouts",
    "wall_time_s",
    "best",
    "batch_best",
    "feasible_fraction",
)


COST_COST, GRADIENT_COST = 1, 5  #: rollout-equivalents of a symbolic cost, of a gradient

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
        validate_fields(self, names=self.origin)  # naming the argument or the shared budget.<key>

    @property
    def unlimited(self) -> bool:
        """``True`` when no budget entry is set."""
        return all(getattr(self, k) is None for k in BUDGET_KEYS)

    def key(self, name: str) -> str:
        """The config key a budget entry came from (``optimizer.<name>`` unless shared)."""
        return self.origin.get(name, f"optimizer.{name}")

    def override(self, shared: Mapping[str, Any] | None) -> Budget:
        """This budget with the non-null entries of ``shared`` (the ``budget:`` block)."""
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
        values, origin = {k: getattr(self, k) for k in BUDGET_KEYS}, dict(self.origin)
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
