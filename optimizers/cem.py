"""Cross-entropy (relative entropy) optimisation: the paper's method (section III) and the default.

Each iteration samples K points, sets the level ``gamma`` to the rho-quantile of their costs
(eq. 9: sort, ``gamma = L_[rho K]``) and refits the Gaussian to the elites ``{L <= gamma}`` by
maximum likelihood, eq. (8): equal weights on the ``ceil(rho K)`` best samples (at least 2);
infinite or NaN costs are never elites. Sampling, smoothing, the floor, the elite memory and
the stopping rule are :class:`~activeslam.optimizers.gaussian.GaussianSearch`'s.
``optimizer=cem_paper`` is the paper's plain method (K = 100, rho = 0.1, no elite memory, stop
when gamma stalls); ``optimizer=cem`` (the default) adds the elite memory, smaller batches, a
stopping rule that cannot fire early and the runner's restarts: ``docs/decisions.md`` says why.

Reference: Botev, Kroese, Rubinstein, L'Ecuyer, *The Cross-Entropy Method for Optimization*
(the paper's ref. [1]); Pinneri et al., CoRL 2020, for the elite memory.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from activeslam.core.params import Real, validated
from activeslam.optimizers.gaussian import GaussianSearch
from activeslam.optimizers.restart_policy import RESTARTS, RestartPolicy


class CrossEntropy(GaussianSearch):
    """Cross-entropy method. ``rho``: elite fraction in (0, 1); ``restarts``: the runner's
    restart policy (``None``: one start); the other arguments: the base's. The defaults are
    ``conf/optimizer/cem.yaml``'s (``tests/test_config_defaults.py`` keeps them equal).
    """

    name = "cem"

    _parameter_constraints = {
        **GaussianSearch._parameter_constraints,
        "rho": [Real(0, 1, closed="neither")],
    }

    @validated
    def __init__(
        self,
        rho: float = 0.3,
        restarts: RestartPolicy | Mapping[str, Any] | None = RESTARTS,
        population: int = 30,
        max_iterations: int | None = 100,
        std_smoothing: float = 0.3,
        converge_std_ratio: float | None = 0.2,
        stall_on: str = "best",
        keep_elites: int = 9,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            restarts=restarts,
            population=population,
            max_iterations=max_iterations,
            std_smoothing=std_smoothing,
            converge_std_ratio=converge_std_ratio,
            stall_on=stall_on,
            keep_elites=keep_elites,
            **kwargs,
        )
        self.rho = rho

    def n_elites(self, n_finite: int) -> int:
        """``max(2, ceil(rho K))`` elites, but only among finite costs."""
        return min(max(2, math.ceil(self.rho * self.population)), n_finite)

    def weights(self, costs: np.ndarray) -> np.ndarray:
        """Equal weights ``1 / n_elite`` on the lowest costs, zero elsewhere (eq. 8's indicator)."""
        n_elite = self.n_elites(int(np.isfinite(costs).sum()))
        elites = np.argsort(costs, kind="stable")[:n_elite]
        w = np.zeros(costs.shape[0])
        w[elites] = 1.0 / n_elite
        return w

    def level(self, costs: np.ndarray, weights: np.ndarray) -> tuple[float, float]:
        """``(gamma, mean elite cost)``: gamma the worst elite's cost, the rho-quantile of eq. 9."""
        elite_costs = costs[weights > 0]
        return float(elite_costs.max()), float(elite_costs.mean())


class PaperCrossEntropy(CrossEntropy):
    """The paper's plain cross-entropy (``conf/optimizer/cem_paper.yaml``): :class:`CrossEntropy`
    with the paper's defaults, a class of its own so that each YAML's values are its class's.
    """

    name = "cem_paper"

    def __init__(
        self,
        rho: float = 0.1,
        restarts=None,
        population: int = 100,
        max_iterations: int | None = 30,
        std_smoothing: float = 0.5,
        converge_std_ratio: float | None = None,
        stall_on: str = "level",
        keep_elites: int = 0,
        **kwargs,
    ):
        super().__init__(
            rho=rho,
            restarts=restarts,
            population=population,
            max_iterations=max_iterations,
            std_smoothing=std_smoothing,
            converge_std_ratio=converge_std_ratio,
            stall_on=stall_on,
            keep_elites=keep_elites,
            **kwargs,
        )
