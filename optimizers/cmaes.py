"""CMA-ES (pycma) on the standardized space: the reference evolution strategy.

The covariance matrix adaptation evolution strategy (Hansen & Ostermeier 2001; Hansen, *The CMA
Evolution Strategy: A Tutorial*, 2016) samples ``lambda`` points from ``N(m, sigma^2 C)``, ranks
them, and moves ``m`` to the weighted mean of the best ``mu``; ``C`` learns from the rank-one
evolution path and the rank-``mu`` update, ``sigma`` from the cumulative step-size path. Here it is
pycma's ``CMAEvolutionStrategy``, started at the space's origin with ``sigma0 = 1`` and ``C = I``:
exactly the start distribution ``N(0, I)`` of every built-in sampler
(:mod:`activeslam.planning.space`).

The runner owns the budget, so pycma's own budget rules (``maxiter``, ``maxfevals``,
``timeout``) are off; its convergence rules (``tolx``, ``tolfun``, ``tolstagnation``, ...) end a
start as ``converged``, after which the runner's restart policy applies. pycma draws from its
own generator, seeded from the run's ``rng`` at each start (same seed, same plan). Infeasible
plans (``+inf``) are ranked last: they are told as a finite cost above every finite one. A last
batch the budget cut short is not told (pycma's update needs the whole population); the runner
has scored it all the same.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from activeslam.core.params import Integer, Real, validated
from activeslam.optimizers.budget import Budget
from activeslam.planning.space import SearchSpace

#: pycma options that are the runner's business (its budget), switched off
BUDGET_OPTIONS = {"maxiter": np.inf, "maxfevals": np.inf, "timeout": np.inf}


class CMAES:
    """CMA-ES through pycma (see the module docstring).

    Args:
        population: ``lambda``, points per iteration (``None``: pycma's ``4 + 3 ln m``).
        sigma0: the initial step size in the standardized space (1: the start distribution).
        max_iterations, max_rollouts, max_wall_time_s: the run's budget keys (the shared
            ``budget.*`` ones override them).
        restarts: the runner's restart policy (a ``restarts:`` block, or ``None``: one start).
    """

    name = "cmaes"

    _parameter_constraints: ClassVar[dict[str, list[Any]]] = {
        "population": [Integer(2), None],
        "sigma0": [Real(0, closed="neither")],
    }

    @validated
    def __init__(
        self,
        population: int | None = None,
        sigma0: float = 1.0,
        max_iterations: int | None = 250,
        max_rollouts: int | None = None,
        max_wall_time_s: float | None = None,
        restarts: dict[str, Any] | None = None,
    ) -> None:
        self.population = population
        self.sigma0 = sigma0
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)
        self.restarts = restarts
        self._es: Any = None
        self._asked: NDArray[np.float64] = np.zeros((0, 0))

    def start(self, space: SearchSpace, rng: np.random.Generator) -> None:
        """A new strategy at the origin with ``sigma0``, seeded from ``rng``."""
        opts: dict[str, Any] = {
            **BUDGET_OPTIONS,
            "seed": int(rng.integers(1, 2**31 - 1)),
            "verbose": -9,
        }
        if self.population is not None:
            opts["popsize"] = self.population
        import cma  # here: importing pycma takes seconds (scipy.stats), paid only when used

        self._es = cma.CMAEvolutionStrategy(np.zeros(space.dim), self.sigma0, opts)

    def ask(self, rng: np.random.Generator) -> NDArray[np.float64]:
        """pycma's next population ``(lambda, m)``."""
        self._asked = np.array(self._es.ask(), dtype=float)
        return self._asked

    def tell(self, z: NDArray[np.float64], costs: NDArray[np.float64]) -> dict[str, Any]:
        """Rank the population (infeasible last) and update the strategy."""
        es = self._es
        if z.shape[0] == self._asked.shape[0]:
            finite = np.isfinite(costs)
            worst = float(costs[finite].max()) if finite.any() else 0.0
            told = np.where(finite, costs, worst + 1.0 + abs(worst))
            # the asked points: pycma's paths follow its own draws (the box acts on the plans)
            es.tell(list(self._asked), told.tolist())
        return {
            "sigma": float(es.sigma),
            "population": int(z.shape[0]),
            "converged": bool(es.stop()),
        }
