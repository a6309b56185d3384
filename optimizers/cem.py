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
* ``optimizer=cem`` (default) -- the same update with four changes, for reasons the planning
  problems make plain. (1) Elite memory: the best plans seen so far compete with each new batch
  for the elite set, so a good plan is not forgotten after one refit. On these problems the
  initial distribution is wide and most of its draws are far worse than the start plan; the
  plain method refits to elites that are worse than plans it has already seen and drifts, and
  the best-of-N draws of ``optimizer=random`` can beat it. (2) Smaller batches (K = 30,
  rho = 0.3) and so more refits at the same budget, which the memory makes safe, with a slower
  covariance update (0.3) so the greedier elite set does not collapse the spread. (3) A
  stopping rule that cannot fire early: the stall test watches the best-so-far, which only
  moves when the search makes progress, and "converged" also needs ``sqrt(trace C)`` below 0.2
  of its initial value; gamma, a quantile of a random batch, can stall for a few iterations
  while the spread is still that of the start, so the plain rule can declare convergence
  before the search has focused at all.

(4) Restarts (``restarts:``, :mod:`activeslam.optimizers.multistart`): the first start is this search
from the initial distribution; a start that finds no new best plan for ``stall_iterations``
iterations is ended and the search restarts around the best plan so far, at the spread a
multi-scale screen finds improvements at. On the paper presets the start plan of the two-robot
scenarios already reaches the goals, and at the initial spread every draw misses them by
metres: a single run at that spread never improves on its start, and one that found a distant
basin (single_robot) stays too wide to refine it. The restart fixes both without per-scenario
settings; ``optimizer.restarts=null`` gives the single run.

Both start from the problem's start covariance; on the planning problems it is shaped along the
plans that keep the robots' end points (:meth:`activeslam.model.scenario.Scenario.initial_covariance`),
correlated across segments. The "diagonal" refit is diagonal in that covariance's principal
axes (:class:`~activeslam.optimizers.gaussian.GaussianSearch`), so it keeps the shape: a refit diagonal in
the raw parameters would keep each parameter's marginal spread only, and throw the shape away at
the first iteration.

Colored (temporally correlated) noise, iCEM's other ingredient, is not used: the plan vector's
layout (durations and accelerations per segment and robot) belongs to the scenario, and the
optimizer treats theta as an unstructured vector so it serves every problem.

Reference: Botev, Kroese, Rubinstein, L'Ecuyer, *The Cross-Entropy Method for Optimization*
(the paper's ref. [1]); Pinneri et al., *Sample-efficient Cross-Entropy Method for Real-time
Planning* (CoRL 2020) for the elite memory and the population schedule.
"""

from __future__ import annotations

import math

import numpy as np

from activeslam.core.validation import check_scalar
from activeslam.optimizers.gaussian import GaussianSearch
from activeslam.optimizers.multistart import RESTARTS


class CrossEntropy(GaussianSearch):
    """Cross-entropy method. ``rho``: elite fraction in (0, 1); ``restarts``: the default
    search's restart policy (:data:`activeslam.optimizers.multistart.RESTARTS`, ``None``: one start).
    Other arguments: see base. The defaults here are ``conf/optimizer/cem.yaml``'s (the reasons
    are written next to each value there; ``tests/test_config_defaults.py`` keeps them equal);
    ``cem_paper.yaml`` overrides them with the paper's plain cross-entropy.
    """

    name = "cem"

    def __init__(
        self,
        rho: float = 0.3,
        restarts=RESTARTS,
        population: int = 30,
        max_iterations: int | None = 100,
        std_smoothing: float = 0.3,
        converge_std_ratio: float | None = 0.2,
        stall_on: str = "best",
        keep_elites: int = 9,
        **kwargs,
    ):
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
