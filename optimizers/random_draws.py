"""Random draws: the best of N plans drawn from the problem's initial distribution.

No search at all: each iteration draws ``population`` plans from the same distribution every
sampling planner starts from, ``N(init_mean, C_0)`` (:func:`~activeslam.optimizers.base.initial_covariance`:
the planning problem's kinematically shaped ``init_cov``, else ``diag(init_std^2)``), in the same
coordinates (the problem's end-point chart, :func:`~activeslam.optimizers.base.to_plan`), clipped to the
bounds, and the
result is the best plan evaluated (the start mean included). It is the floor of every
comparison: a planner that does not beat it at equal budget has not planned, it has only
sampled. Drawing in batches of ``population`` keeps the evaluation vectorised; the last batch is
shrunk to what the rollout budget has left, so "best of N" uses exactly the budget it was given.

The draws are independent of what was seen, so the method never converges: it stops only at a
budget (``max_iterations`` batches, ``max_rollouts``, ``max_wall_time_s``, or the shared
``budget.*`` keys, see :class:`~activeslam.optimizers.base.Budget`).
"""

from __future__ import annotations

import numpy as np

from activeslam.core.validation import check_scalar
from activeslam.optimizers.base import Budget, Optimizer, Outcome, finite_costs, start_draws


class RandomDraws(Optimizer):
    """Best of independent draws from the initial distribution.

    Args:
        population: plans per batch (>= 1).
        max_iterations, max_rollouts, max_wall_time_s: the :class:`~activeslam.optimizers.base.Budget`
            (at least one must be set: the method has no stopping rule of its own).
    """

    name = "random"
    converges = False  # no search: the conformance suite checks best-of-N, not convergence

    def __init__(
        self,
        population: int,
        max_iterations: int | None,
        max_rollouts: int | None,
        max_wall_time_s: float | None,
    ):
        self.population = check_scalar("optimizer.population", population, integer=True, minimum=1)
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)

    def rollouts_per_iteration(self) -> int:
        return 1  # the last batch shrinks to the budget left

    def minimize(self, problem, rng: np.random.Generator, callback=None) -> Outcome:
        start, iteration = problem.rollouts, 0
        while True:
            k = self.population
            if self.budget.max_rollouts is not None:
                k = min(k, self.budget.max_rollouts - (problem.rollouts - start))
            status = self.budget.exhausted(
                iteration, problem.rollouts - start, problem.elapsed(), max(k, 1)
            )
            if status is not None:
                return Outcome(status)
            # the distribution the sampling searches start from (in the problem's chart)
            draws = start_draws(problem, rng, k)
            costs = finite_costs(problem.evaluate(draws, rng).total)
            iteration += 1
            finite = costs[np.isfinite(costs)]
            if callback is not None:  # its own columns: the batch's best and mean finite cost
                callback(
                    {
                        "batch_best": float(costs.min()),
                        "batch_mean": float(finite.mean()) if finite.size else np.inf,
                    }
                )
