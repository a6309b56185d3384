"""iCEM: cross-entropy with temporally correlated (colored) sampling noise and a shifted warm start.

Pinneri et al., *Sample-efficient Cross-Entropy Method for Real-time Planning* (CoRL 2020), add
four things to CEM. Two are :class:`~activeslam.optimizers.gaussian.GaussianSearch` options that
``cem`` has as well: the elite memory (``keep_elites``) and the decaying population
(``population_decay``). This module adds the other two:

* **colored noise** (``beta``): the draws are correlated along the plan's time axis with a power
  spectrum ``1 / f^beta`` (``beta = 0``: white, the draws of ``cem``; 2: "red", iCEM's default),
  so a sample changes neighbouring segments together. The noise is drawn per series of the plan
  (each robot's accelerations, and its duration fractions: ``SearchSpace.sequences``) in the
  chart coordinates ``u``, each entry of unit variance, and carried into the standardized space
  by the space's axes (``SearchSpace.axes``): at the start it moves ``u`` by ``C_0^(1/2) e``,
  the start covariance's shape applied to a correlated ``e``, and the search's own covariance
  then scales it as it scales white draws. ``colorednoise.powerlaw_psd_gaussian``, which iCEM
  uses, makes a series periodic over its own length; over the 6-8 segments of a plan that
  would correlate the first segment with the last as strongly as with its neighbour, so a
  series here is the first half of a periodic one twice its length. Its covariance is the
  leading block of the circulant matrix whose eigenvalues are the spectrum, drawn exactly
  through its root (:func:`powerlaw_correlation`), the lowest frequency standing in for
  ``f = 0`` as in ``colorednoise``.
* **a shifted warm start** (``warm_shift``, :meth:`ICem.warm_start`): points handed over before
  a start (the previous search's elites, in the coordinates of the coming start's space) are
  shifted by ``warm_shift`` segments along every series (``SearchSpace.shift``: the last
  segment repeated into the tail) and join the first batch, as iCEM carries its elites from
  one planning step to the next.

With ``beta = 0`` and no warm start this is ``cem`` draw for draw (the same rng calls), with the
same settings. The defaults are iCEM's (``conf/optimizer/icem.yaml`` says where each comes
from); the restarts and the stopping rule are ``cem``'s, since they are the runner's and this
search shares them.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from activeslam.core.params import Integer, Real, validated
from activeslam.optimizers.cem import CrossEntropy
from activeslam.optimizers.restart_policy import RESTARTS, RestartPolicy
from activeslam.planning.space import SearchSpace, covariance_root

Array = NDArray[np.float64]


@lru_cache(maxsize=64)
def powerlaw_correlation(n: int, beta: float) -> Array:
    """``(n, n)`` correlation of ``n`` consecutive entries of a periodic series of length
    ``p = 2 n`` with power spectrum ``P(f) = max(f, 1/p)^-beta`` at the frequencies
    ``f_j = min(j, p - j) / p``: the leading block of the circulant matrix whose eigenvalues
    are ``P``, scaled to a unit diagonal.
    """
    p = 2 * n
    j = np.arange(p)
    f = np.maximum(np.minimum(j, p - j) / p, 1.0 / p)
    autocov = np.fft.ifft(f**-beta).real
    i = np.arange(n)
    corr = autocov[(i[:, None] - i[None, :]) % p] / autocov[0]
    return 0.5 * (corr + corr.T)


@lru_cache(maxsize=64)
def _powerlaw_root(n: int, beta: float) -> Array:
    """A root of :func:`powerlaw_correlation` (computed once per length and exponent)."""
    return covariance_root(powerlaw_correlation(n, beta))


def colored_noise(
    k: int, series: tuple[NDArray[np.intp], ...], dim: int, beta: float, rng: np.random.Generator
) -> Array:
    """``(k, dim)`` draws with unit variance per entry, correlated along each index array of
    ``series`` by :func:`powerlaw_correlation` (entries in no series stay white).
    """
    white = rng.standard_normal((k, dim))
    out = white.copy()
    for idx in series:
        if idx.size > 1:
            out[:, idx] = white[:, idx] @ _powerlaw_root(idx.size, beta).T
    return out


class ICem(CrossEntropy):
    """iCEM (see the module docstring). ``beta``: the noise's spectral exponent (>= 0);
    ``warm_shift``: segments a warm start's points are shifted by (0: none). The other
    arguments are :class:`~activeslam.optimizers.cem.CrossEntropy`'s; the defaults here are
    ``conf/optimizer/icem.yaml``'s (``tests/test_config_defaults.py`` keeps them equal).
    """

    name = "icem"

    _parameter_constraints = {
        **CrossEntropy._parameter_constraints,
        "beta": [Real(0)],
        "warm_shift": [Integer(0)],
    }

    @validated
    def __init__(
        self,
        beta: float = 2.0,
        warm_shift: int = 1,
        rho: float = 0.1,
        population: int = 100,
        population_decay: float = 1.25,
        keep_elites: int = 3,
        mean_smoothing: float = 0.9,
        std_smoothing: float = 0.3,
        restarts: RestartPolicy | Mapping[str, Any] | None = RESTARTS,
        max_iterations: int | None = 100,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            rho=rho,
            restarts=restarts,
            population=population,
            max_iterations=max_iterations,
            std_smoothing=std_smoothing,
            keep_elites=keep_elites,
            population_decay=population_decay,
            mean_smoothing=mean_smoothing,
            **kwargs,
        )
        self.beta = beta
        self.warm_shift = warm_shift
        self._warm: Array | None = None
        self._pending: Array | None = None

    def warm_start(self, z: Array) -> None:
        """Points ``(k, m)`` (in the coordinates of the next start's space) that the next
        start shifts by ``warm_shift`` segments and adds to its first batch.
        """
        self._warm = np.atleast_2d(np.asarray(z, dtype=float))

    def start(self, space: SearchSpace, rng: np.random.Generator) -> None:
        """Begin at ``N(0, I)`` as cem does; a warm start's points, shifted, wait for the first
        batch.
        """
        super().start(space, rng)
        self._series, self._axes = space.series(), space.axes()
        self._pending = None
        if self._warm is not None:
            warm, self._warm = self._warm, None
            self._pending = space.shift(warm, self.warm_shift) if self.warm_shift else warm

    def noise(self, k: int, rng: np.random.Generator) -> Array:
        """White draws at ``beta = 0`` (``cem``'s); colored along the plan's series otherwise,
        carried into the space by its axes.
        """
        if self.beta == 0:
            return super().noise(k, rng)
        return colored_noise(k, self._series, self._mean.size, self.beta, rng) @ self._axes

    def ask(self, rng: np.random.Generator) -> Array:
        """The batch, with a warm start's shifted points appended to the first one."""
        batch = super().ask(rng)
        if self._pending is not None:
            batch, self._pending = np.vstack([batch, self._pending]), None
        return batch
