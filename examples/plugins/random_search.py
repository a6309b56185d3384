"""A user's optimizer plug-in, written outside the package: adaptive random search.

Each iteration perturbs the incumbent plan with Gaussian noise of one common step size (scaled
per coordinate by the problem's initial std), keeps the best sample if it improves, and adapts
the step: grow it after a success, shrink it after a failure (a batched 1/5th-success rule).

The base class does the bookkeeping: ``Optimizer.run`` scores the start plan, counts rollouts,
iterations and wall time against the budget (this YAML's keys, or the shared ``budget.*``),
keeps the best plan evaluated, stamps the history rows and assembles the result. The plug-in
only searches; its history rows hold its own column, ``step``.
"""

import numpy as np

from activeslam.optimizers.base import Budget, Optimizer, Outcome, finite_costs


class RandomSearch(Optimizer):
    name = "random_search"

    def __init__(
        self,
        population=20,
        step=1.0,
        grow=1.5,
        shrink=0.7,
        min_step=1e-6,
        max_iterations=100,
        max_rollouts=None,
        max_wall_time_s=None,
    ):
        if int(population) < 1:
            raise ValueError(f"optimizer.population: expected >= 1, got {population!r}")
        if not step > 0:
            raise ValueError(f"optimizer.step: expected > 0, got {step!r}")
        self.population, self.step = int(population), float(step)
        self.grow, self.shrink, self.min_step = float(grow), float(shrink), float(min_step)
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)

    def minimize(self, problem, rng, callback=None):
        # problem: the base's BudgetedProblem, start plan already scored
        lower, upper = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
        scale = np.asarray(problem.init_std, float)
        best, best_cost = problem.best_theta.copy(), problem.best_cost
        step, it = self.step, 0
        while step > self.min_step:
            status = problem.exhausted(it, self.population)
            if status is not None:
                return Outcome(status)
            samples = np.clip(
                best + step * scale * rng.standard_normal((self.population, best.size)),
                lower,
                upper,
            )
            costs = finite_costs(problem.evaluate(samples, rng).total)  # NaN -> +inf
            it += 1
            i = int(np.argmin(costs))
            if costs[i] < best_cost:
                best, best_cost, step = samples[i].copy(), float(costs[i]), step * self.grow
            else:
                step *= self.shrink
            if callback:
                callback({"step": step})
        return Outcome("converged")
