"""Cross-entropy (relative entropy) optimisation: the paper's method (section III) and the default.

Each iteration samples K plans from a Gaussian ``N(mu, diag(sigma^2))``, sets the level
``gamma`` to the rho-quantile of their costs (eq. 9: sort, ``gamma = L_[rho K]``), and refits the
Gaussian to the elites ``{L <= gamma}`` by maximum likelihood, eq. (8) -- equal weights on the
``ceil(rho K)`` best samples (never fewer than 2). Infinite or NaN costs (discarded
trajectories) are never elites. Sampling, smoothing, the std floor, the elite memory and the
stopping rule are :class:`~activeslam.optimizers.gaussian.GaussianSearch`'s.

Two configurations ship:

* ``optimizer=cem_paper`` -- the paper's plain cross-entropy: K = 100, rho = 0.1, no elite
  memory, and the paper's stopping rule, "no further improvement" of gamma (read as ``patience
  = 3`` iterations without a relative improvement of ``tol``). The paper is silent on
  smoothing; its ref. [1] smooths the update (``mean_smoothing = 0.9``, ``std_smoothing =
  0.5``), and the unsmoothed fit collapses onto slopes, so the smoothed update is kept.
* ``optimizer=cem`` (default) -- the same update with four changes:

  1. elite memory: the ``keep_elites`` best plans seen so far compete with each new batch for
     the elite set, so a good plan is not forgotten after one refit;
  2. smaller batches (K = 30, rho = 0.3), so more refits at the same budget, with a slower
     covariance update (``std_smoothing = 0.3``) so the greedier elite set does not collapse
     the spread;
  3. a stopping rule that cannot fire early: the stall test watches the best-so-far, which only
     moves when the search makes progress, and "converged" also needs ``sqrt(trace C)`` below
     ``converge_std_ratio = 0.2`` of its initial value;
  4. restarts (``restarts:``, :mod:`activeslam.optimizers.runner`): the first start is this
     search from the initial distribution; a start that finds no new best plan for
     ``stall_iterations`` iterations is ended and the search restarts around the best plan so
     far, at the spread a multi-scale screen finds improvements at (``optimizer.restarts=null``:
     one start).

  What the plain method did on the planning problems that led to each change:
  ``docs/decisions.md``.

Both start from the problem's start covariance; on the planning problems it is shaped along the
plans that keep the robots' end points
(:meth:`activeslam.model.scenario.Scenario.initial_covariance`), correlated across segments. The
"diagonal" refit is diagonal in that covariance's principal axes
(:class:`~activeslam.optimizers.gaussian.GaussianSearch`), so it keeps the shape: a refit diagonal
in the raw parameters would keep each parameter's marginal spread only, and throw the shape away
at the first iteration.

Colored (temporally correlated) noise, iCEM's other ingredient, is not used: the plan vector's
layout (durations and accelerations per segment and robot) belongs to the scenario, and the
optimizer treats theta as an unstructured vector so it serves every problem.

Reference: Botev, Kroese, Rubinstein, L'Ecuyer, *The Cross-Entropy Method for Optimization*
(the paper's ref. [1]); Pinneri et al., *Sample-efficient Cross-Entropy Method for Real-time
Planning* (CoRL 2020) for the elite memory and the population schedule.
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
    """Cross-entropy method. ``rho``: elite fraction in (0, 1); ``restarts``: the default
    search's restart policy (:data:`activeslam.optimizers.restart_policy.RESTARTS`, ``None``: one
    start). Other arguments: see base. The defaults here are ``conf/optimizer/cem.yaml``'s (each
    value's meaning is written next to it there, the history behind it in ``docs/decisions.md``;
    ``tests/test_config_defaults.py`` keeps them equal); ``cem_paper.yaml`` overrides them with
    the paper's plain cross-entropy.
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
    """The paper's plain cross-entropy (section III; ``conf/optimizer/cem_paper.yaml``): 100
    samples, the best 10% as elites, the smoothed refit of its ref. [1], and the paper's stop
    after ``patience`` iterations without progress of the level ``gamma``; no elite memory, no
    spread condition on convergence, no restarts. The same method as :class:`CrossEntropy` with
    these defaults, kept as its own class so that each YAML's values are its class's defaults.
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
