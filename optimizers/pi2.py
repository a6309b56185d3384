"""Policy improvement with path integrals, black-box form (PI^BB), with optional PI²-CMA.

PI² (Theodorou, Buchli & Schaal 2010, the paper's ref. [9]) updates a plan by probability-
weighted averaging of perturbed plans. In its black-box form (Stulp & Sigaud 2012, "Path
integral policy improvement with covariance matrix adaptation") each iteration samples K plans
``theta_k ~ N(mu, C)``, scores them, and turns the costs into soft-max weights normalised by the
population's cost range::

    P_k = exp(-h (L_k - min L) / (max L - min L)) / sum_j exp(-h (L_j - min L) / (max L - min L))

so the best plan always gets ``exp(0) = 1`` before normalisation, the worst ``exp(-h)``, and the
weights do not depend on the cost's scale or offset; ``h`` (the "eliteness", 10 in both papers)
plays the role of CE's elite fraction. Infinite or NaN costs (discarded trajectories) get weight
0 and do not enter the range; when all finite costs are equal the weights are uniform over them.
The new mean is ``mu <- sum_k P_k theta_k`` (smoothed by the base class).

Exploration, ``exploration=``:

* ``"decay"`` (PI^BB): the covariance is not estimated from the samples, it shrinks
  geometrically, ``C <- decay * C`` per iteration (dmpbbo's ``UpdaterCovarDecay``, whose factor
  multiplies the std, i.e. ``C <- d^2 C``: our ``decay = 0.93`` is its ``d ~ 0.964``), down to
  the std floor. ``covariance`` and ``std_smoothing`` play no part.
* ``"adapt"`` (PI²-CMA): the covariance is refitted from the same weights around the mean the
  samples were drawn from, ``C_fit = sum_k P_k (theta_k - mu_old)(theta_k - mu_old)^T`` (as in
  CMA-ES's rank-mu update, so a step along a valley widens the search along it), full or
  diagonal (``covariance``), smoothed ``C <- b C_fit + (1 - b) C`` (``b = std_smoothing``, the
  PI²-CMA learning rate) and floored.

The level ``gamma`` the stopping rule watches is the weighted mean cost ``sum_k P_k L_k``: the
expected cost under the reweighted sample distribution, PI²'s counterpart of CE's elite mean
(it falls as the search focuses on good plans and settles when the mean stops improving). It is
also reported as ``elite_mean_cost``. Sampling inside the bounds, NaN handling, smoothing, the
floor, best-so-far, budgets, history and the stopping rule are the base class's, shared with CE
(:mod:`activeslam.optimizers.cem`): the two differ only in :meth:`PI2.weights`,
:meth:`PI2.level` and the exploration rule.

Defaults (``conf/optimizer/pi2.yaml``): ``exploration="adapt"`` with a full covariance (it
follows curved valleys that a diagonal refit or a fixed decay crawl along), ``population=30``
(full adapt needs the population well above the plan dimension: the refit uses few effective
samples, about 0.2 K at ``h = 10``), ``h = 20`` and ``std_smoothing = 0.5``, and the elite
memory and stopping rule of the default cross-entropy (:mod:`activeslam.optimizers.cem`): the
best plans seen so far take part in every weighting, and convergence needs a stalled
best-so-far and a spread below 0.2 of the initial one. The restarts (``restarts:``) are
:mod:`activeslam.optimizers.runner`'s, the same as cross-entropy's. Decay works best with
many small iterations (its rate is tied to the iteration count). Why these values:
``docs/decisions.md``; comparisons at equal budget: ``benchmarks/compare_planners.py``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from activeslam.core.params import Options, Real, validated
from activeslam.optimizers.gaussian import GaussianSearch
from activeslam.optimizers.restart_policy import RESTARTS, RestartPolicy

#: the exploration rules ``PI2(exploration=...)`` accepts
EXPLORATION_RULES = ("decay", "adapt")


def pi2_weights(costs: np.ndarray, h: float) -> np.ndarray:
    """PI^BB weights ``(K,)`` of ``costs (K,)``: range-normalised soft-max with eliteness ``h``.

    Non-finite costs (NaN, +inf) get weight 0 and are left out of ``min L`` / ``max L``; equal
    finite costs get equal weights; all non-finite: all zeros. The weights sum to 1 otherwise.
    """
    costs = np.asarray(costs, dtype=float)
    finite = np.isfinite(costs)
    w = np.zeros(costs.shape[0])
    if not finite.any():
        return w
    c = costs[finite]
    # halves: the range of finite costs cannot overflow (e.g. -1e308 .. 1e308)
    c_min, span = 0.5 * c.min(), 0.5 * c.max() - 0.5 * c.min()
    if span > 0:
        e = np.exp(-h * ((0.5 * c - c_min) / span))  # the ratio is in [0, 1]
    else:  # all equal: no preference
        e = np.ones(c.shape[0])
    w[finite] = e / e.sum()
    return w


class PI2(GaussianSearch):
    """PI² black-box search (PI^BB, or PI²-CMA with ``exploration="adapt"``).

    Args:
        h: eliteness ``h > 0`` of the weights ``exp(-h (L - min L) / (max L - min L))``;
            larger is greedier (10 in Theodorou et al. and Stulp & Sigaud).
        exploration: ``"decay"`` (covariance times ``decay`` each iteration) or ``"adapt"``
            (weighted refit around the sampling mean, PI²-CMA).
        decay: per-iteration factor on the covariance for ``exploration="decay"``, in (0, 1]
            (1: constant exploration).
        population, max_iterations, std_smoothing, patience, covariance: as in
            :class:`~activeslam.optimizers.gaussian.GaussianSearch`, with PI²'s own defaults
            (those of ``conf/optimizer/pi2.yaml``).
        **kwargs: the other budget, smoothing, floor and stopping keys of the base.
    """

    name = "pi2"

    _parameter_constraints = {
        **GaussianSearch._parameter_constraints,
        "h": [Real(0, closed="neither")],
        "exploration": [Options(EXPLORATION_RULES)],
        "decay": [Real(0, 1, closed="right")],
    }

    @validated
    def __init__(
        self,
        h: float = 20.0,
        exploration: str = "adapt",
        decay: float = 0.93,
        population: int = 30,
        max_iterations: int | None = 100,
        std_smoothing: float = 0.5,
        patience: int = 10,
        covariance: str = "full",
        keep_elites: int = 15,
        stall_on: str = "best",
        converge_std_ratio: float | None = 0.2,
        restarts: RestartPolicy | Mapping[str, Any] | None = RESTARTS,
        **kwargs: Any,
    ) -> None:

        super().__init__(
            population=population,
            max_iterations=max_iterations,
            std_smoothing=std_smoothing,
            patience=patience,
            covariance=covariance,
            keep_elites=keep_elites,
            stall_on=stall_on,
            converge_std_ratio=converge_std_ratio,
            restarts=restarts,
            **kwargs,
        )
        self.h = h
        self.exploration = exploration
        self.decay = decay

    def weights(self, costs: np.ndarray) -> np.ndarray:
        """The soft-max weights ``P_k`` of the module docstring (:func:`pi2_weights`)."""
        return pi2_weights(costs, self.h)

    def level(self, costs: np.ndarray, weights: np.ndarray) -> tuple[float, float]:
        """``gamma = elite_mean_cost = sum_k P_k L_k`` over the finite costs."""
        finite = weights > 0
        gamma = float(weights[finite] @ costs[finite])
        return gamma, gamma

    def update_cov(
        self,
        samples: np.ndarray,
        weights: np.ndarray,
        mean: np.ndarray,
        new_mean: np.ndarray,
        cov: np.ndarray,
        iteration: int,
    ) -> np.ndarray:
        """``decay * C`` (PI^BB), or the smoothed weighted refit around the sampling mean."""
        if self.exploration == "decay":
            return self.decay * cov
        # PI²-CMA: the base's smoothed weighted refit, taken around the mean the samples were
        # drawn from (passed as the centre) rather than around the new mean
        return super().update_cov(samples, weights, mean, mean, cov, iteration)
