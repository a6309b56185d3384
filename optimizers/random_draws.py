"""Random draws: the best of N draws of ``N(0, I)`` in the standardized space.

No search: each iteration draws ``population`` points from the start distribution every
sampling planner starts from (:mod:`activeslam.planning.space`); the result is the best plan
evaluated, the start plan included. It is the floor of every comparison. The runner cuts the last
batch to the rollouts left, so "best of N" spends exactly its budget; it never converges.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from activeslam.core.params import Integer, validated
from activeslam.optimizers.budget import Budget
from activeslam.planning.space import SearchSpace


class RandomDraws:
    """Best of independent draws from the initial distribution.

    Args:
        population: plans per batch (>= 1).
        max_iterations, max_rollouts, max_wall_time_s: the
            :class:`~activeslam.optimizers.budget.Budget` (at least one must be set: the method has
            no stopping rule of its own).
    """

    name = "random"
    converges = False  # no search: the conformance suite checks best-of-N, not convergence

    _parameter_constraints = {"population": [Integer(1)]}

    @validated
    def __init__(
        self,
        population: int,
        max_iterations: int | None,
        max_rollouts: int | None,
        max_wall_time_s: float | None,
    ) -> None:
        self.population = population
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)

    def start(self, space: SearchSpace, rng: np.random.Generator) -> None:
        """Draw in ``space`` (its start distribution ``N(0, I)``)."""
        self._dim = space.dim

    def ask(self, rng: np.random.Generator) -> NDArray[np.float64]:
        """``population`` draws of ``N(0, I)``."""
        return rng.standard_normal((self.population, self._dim))

    def tell(self, z: NDArray[np.float64], costs: NDArray[np.float64]) -> dict[str, Any]:
        """Nothing to learn; the batch's mean finite cost as a history column."""
        finite = costs[np.isfinite(costs)]
        return {"batch_mean": float(finite.mean()) if finite.size else np.inf}
