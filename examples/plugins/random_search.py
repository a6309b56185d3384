"""A user's optimizer plug-in, written outside the package: adaptive random search.

It searches the standardized space every optimizer sees (``docs/plugins.md``): points ``z``
whose start distribution is ``N(0, I)``, mapped to plans by the planning problem. Each iteration
perturbs the incumbent ``z`` with ``N(0, step^2 I)``, keeps the best sample if it improves, and
adapts the step: it grows after a success and shrinks after a failure (a batched 1/5th-success
rule, Rechenberg 1973). The incumbent starts at the origin with ``step = 1``: exactly where the
built-in samplers start.

The runner does the bookkeeping: it scores the start plan, counts rollouts, iterations and wall
time against the budget (this YAML's ``max_*`` keys, or the shared ``budget.*``), keeps the best
plan evaluated, writes the history and assembles the result. The plug-in only searches; its
history rows hold its own column, ``step``.
"""

import numpy as np


class RandomSearch:
    """Adaptive random search: ``population`` perturbations of the incumbent per iteration."""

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
            raise ValueError(f"population: expected an integer >= 1, got {population!r}")
        if not step > 0:
            raise ValueError(f"step: expected a number > 0, got {step!r}")
        self.population, self.step0 = int(population), float(step)
        self.grow, self.shrink, self.min_step = float(grow), float(shrink), float(min_step)
        # the run's budget keys: the runner reads them (the shared budget.* keys win)
        self.max_iterations, self.max_rollouts = max_iterations, max_rollouts
        self.max_wall_time_s = max_wall_time_s

    def start(self, space, rng):
        """Begin at the origin of ``space`` (the start plan, already scored) with ``step``."""
        self.best, self.best_cost, self.step = np.zeros(space.dim), np.inf, self.step0

    def ask(self, rng):
        """``population`` perturbations of the incumbent, ``(K, dim)``."""
        noise = rng.standard_normal((self.population, self.best.size))
        return self.best + self.step * noise

    def tell(self, z, costs):
        """Keep the best sample if it improves; adapt the step; stop when it is tiny."""
        i = int(np.argmin(costs))  # infeasible plans cost +inf
        if costs[i] < self.best_cost:
            self.best, self.best_cost = z[i].copy(), float(costs[i])
            self.step *= self.grow
        else:
            self.step *= self.shrink
        return {"step": self.step, "converged": self.step < self.min_step}
