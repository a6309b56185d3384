"""Cross-entropy (relative entropy) optimisation, section III of the paper.

Each iteration samples K plans from a Gaussian ``N(mu, diag(sigma^2))``, sets the level
``gamma`` to the rho-quantile of their costs (eq. 9: sort, ``gamma = L_[rho K]``), and refits the
Gaussian to the elites ``{L <= gamma}`` by maximum likelihood, eq. (8) — i.e. equal weights on
the ``ceil(rho K)`` best samples (never fewer than 2). Infinite or NaN costs (discarded
trajectories) are never elites. The update is smoothed and the std floored (see
:class:`~optimizers.gaussian.GaussianSearch`); the search stops when gamma stops improving.

Reference: Botev, Kroese, Rubinstein, L'Ecuyer, *The Cross-Entropy Method for Optimization*
(the paper's ref. [1]).
"""

from __future__ import annotations

import math

import numpy as np

from activeslam.validation import check_scalar
from optimizers.gaussian import GaussianSearch


class CrossEntropy(GaussianSearch):
    """Cross-entropy method. ``rho``: elite fraction in (0, 1). Other arguments: see base."""

    name = "cem"

    def __init__(self, rho: float = 0.1, **kwargs):
        super().__init__(**kwargs)
        self.rho = check_scalar("optimizer.rho", rho, open_interval=(0.0, 1.0))

    def n_elites(self, n_finite: int) -> int:
        """``max(2, ceil(rho K))`` elites, but only among finite costs."""
        return min(max(2, math.ceil(self.rho * self.population)), n_finite)

    def weights(self, costs: np.ndarray) -> np.ndarray:
        n_elite = self.n_elites(int(np.isfinite(costs).sum()))
        elites = np.argsort(costs, kind="stable")[:n_elite]
        w = np.zeros(costs.shape[0])
        w[elites] = 1.0 / n_elite
        return w

    def level(self, costs: np.ndarray, weights: np.ndarray) -> tuple[float, float]:
        elite_costs = costs[weights > 0]
        return float(elite_costs.max()), float(elite_costs.mean())
