"""Policy improvement with path integrals, black-box form (PI^BB), with optional PI²-CMA.

PI² (Theodorou, Buchli & Schaal 2010, the paper's ref. [9]) in its black-box form (Stulp &
Sigaud 2012) samples K points per iteration, scores them, and turns the costs into soft-max
weights normalised by the population's cost range::

    P_k = exp(-h (L_k - min L) / (max L - min L)) / sum_j exp(-h (L_j - min L) / (max L - min L))

(infinite or NaN costs weigh 0 and stay out of the range; equal finite costs weigh alike). The
new mean is ``sum_k P_k z_k``. Exploration: ``"decay"`` (PI^BB) shrinks the covariance, ``C <-
decay * C`` (dmpbbo's ``UpdaterCovarDecay`` with ``d^2 = decay``); ``"adapt"`` (PI²-CMA) refits
it from the same weights around the mean the samples were drawn from, full or diagonal,
smoothed by ``std_smoothing``. The level the stopping rule watches is the weighted mean cost
``sum_k P_k L_k``. Everything else is :class:`~activeslam.optimizers.gaussian.GaussianSearch`'s,
shared with cross-entropy; the defaults are ``conf/optimizer/pi2.yaml``'s
(``docs/decisions.md`` says why).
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
    """PI^BB weights ``(K,)`` of ``costs (K,)`` with eliteness ``h`` (module docstring); all
    zeros when no cost is finite, else summing to 1.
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
        **kwargs: the base's (:class:`~activeslam.optimizers.gaussian.GaussianSearch`),
            with PI²'s defaults.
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
        self.h, self.exploration, self.decay = h, exploration, decay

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
        # PI²-CMA: the base's refit, around the mean the samples were drawn from
        return super().update_cov(samples, weights, mean, mean, cov, iteration)
