"""The Gaussian sampling search that cross-entropy and PI² share, as an ask/tell optimizer.

It searches the standardized space (:mod:`activeslam.planning.space`), so it starts from
``N(0, I)``: the shaped start covariance and the end-point chart are in the space's map, and a
``covariance: diagonal`` search, diagonal in the space's axes, is diagonal in the start
covariance's principal axes. Each iteration draws ``K`` points from ``N(mu, C)``; the runner
scores their plans; :meth:`GaussianSearch.tell` turns the costs into sample weights (the
subclass's rule: CE's equal weights on the elites, PI²'s soft-max) and refits ``mu`` and ``C``
from the weighted points, smoothed (``mu <- a mu_new + (1 - a) mu``, ``C <- b C_fit + (1 - b)
C``) and with a floor on each std. Infinite costs (discarded plans) get weight 0; a batch with
no finite cost leaves the distribution as it was.

Beyond the textbook loop, each optional:

* **elite memory** (``keep_elites``): the best points seen so far join every iteration's
  weighting with their known costs (the planning rollout is deterministic), as iCEM keeps a
  fraction of its elites (Pinneri et al., CoRL 2020);
* **population schedule** (``population_decay``): iCEM's ``K_i = max(K_min, K d^-i)``,
  ``K_min = max(2, K / 4)``;
* **a stopping rule that cannot fire early** (``stall_on``, ``converge_std_ratio``): ``stall_on:
  best`` watches this search's best cost instead of the noisy level ``gamma``, and the search
  converges only once ``sqrt(trace C)`` is at most ``converge_std_ratio`` of its start value.

The budget, the best plan, the history and the restarts are the runner's
(:mod:`activeslam.optimizers.runner`). History columns of its own: ``gamma`` (the level),
``elite_mean_cost`` (the weighted mean cost), ``std_norm = sqrt(trace C)``, ``population``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from activeslam.core.params import Integer, Options, Real, validated
from activeslam.optimizers.budget import Budget
from activeslam.optimizers.restart_policy import RestartPolicy
from activeslam.planning.space import SearchSpace, covariance_root

#: what the stall test of the stopping rule watches
STALL_ON = ("level", "best")


class GaussianSearch(ABC):
    """Sampling search with a Gaussian over the space's points, updated from weighted samples.

    Args:
        population: samples per iteration K (>= 2; the first iteration's with a schedule).
        max_iterations, max_rollouts, max_wall_time_s: the
            :class:`~activeslam.optimizers.base.Budget`.
        mean_smoothing: ``mu <- a mu_new + (1 - a) mu`` (in (0, 1]).
        std_smoothing: ``C <- b C_fit + (1 - b) C`` (in (0, 1]).
        std_floor: lower bound on each std, as a fraction of the initial std (>= 0).
        tol: relative improvement below which an iteration counts as a stall.
        patience: stop after this many consecutive stalls.
        covariance: ``"diagonal"`` (independent stds along the space's axes: the start
            covariance's principal axes) or ``"full"`` (a full covariance refitted from the
            weighted samples: follows curved valleys, costs an ``m x m`` Cholesky per
            iteration).
        keep_elites: the best plans evaluated so far carried into each iteration's weighting
            (0: none, the plain method).
        population_decay: ``d >= 1`` of the schedule ``K_i = max(K_min, K d^-i)`` (1: fixed).
        stall_on: ``"level"`` (gamma, the paper's rule) or ``"best"`` (the best-so-far).
        converge_std_ratio: converged only once ``sqrt(trace C)`` is at most this fraction of
            its initial value (``None``: no such condition).
        restarts: the runner's restart policy: a
            :class:`~activeslam.optimizers.restart_policy.RestartPolicy` or its YAML block
            (``None``: one start).
    """

    _parameter_constraints = {
        "population": [Integer(2)],
        "mean_smoothing": [Real(0, 1, closed="right")],
        "std_smoothing": [Real(0, 1, closed="right")],
        "std_floor": [Real(0)],
        "tol": [Real(0)],
        "patience": [Integer(1)],
        "covariance": [Options(("diagonal", "full"))],
        "keep_elites": [Integer(0)],
        "population_decay": [Real(1)],
        "stall_on": [Options(STALL_ON)],
        "converge_std_ratio": [Real(0, 1, closed="neither"), None],
    }

    @validated
    def __init__(
        self,
        population: int = 100,
        max_iterations: int | None = 50,
        max_rollouts: int | None = None,
        max_wall_time_s: float | None = None,
        mean_smoothing: float = 0.9,
        std_smoothing: float = 0.5,
        std_floor: float = 1e-3,
        tol: float = 1e-3,
        patience: int = 3,
        covariance: str = "diagonal",
        keep_elites: int = 0,
        population_decay: float = 1.0,
        stall_on: str = "level",
        converge_std_ratio: float | None = None,
        restarts: RestartPolicy | Mapping[str, Any] | None = None,
    ) -> None:
        self.population = population
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)
        self.mean_smoothing = mean_smoothing
        self.std_smoothing = std_smoothing
        self.std_floor = std_floor
        self.tol = tol
        self.patience = patience
        self.covariance = covariance
        self.keep_elites = keep_elites
        self.population_decay = population_decay
        self.stall_on = stall_on
        self.converge_std_ratio = converge_std_ratio
        self.restarts = RestartPolicy.from_config(restarts)

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not k.startswith("_"))
        return f"{type(self).__name__}({args})"

    # --------------------------------------------------------------- the hooks
    @abstractmethod
    def weights(self, costs: NDArray[np.float64]) -> NDArray[np.float64]:
        """Sample weights ``(K,)`` (non-negative, summing to 1, zero for infinite costs).

        ``costs`` has NaN already mapped to ``+inf``; at least one cost is finite.
        """

    @abstractmethod
    def level(
        self, costs: NDArray[np.float64], weights: NDArray[np.float64]
    ) -> tuple[float, float]:
        """``(gamma, elite_mean_cost)`` of an iteration: the level the stopping rule watches."""

    def update_cov(
        self,
        samples: NDArray[np.float64],
        weights: NDArray[np.float64],
        mean: NDArray[np.float64],
        new_mean: NDArray[np.float64],
        cov: NDArray[np.float64],
        iteration: int,
    ) -> NDArray[np.float64]:
        """Next covariance ``(m, m)`` (the search then symmetrises it and applies the floor).

        By default the weighted sample covariance around the new mean (its diagonal only, for
        ``covariance="diagonal"``), smoothed: ``C <- b C_fit + (1 - b) C`` with
        ``b = std_smoothing``. ``mean`` is the mean the samples were drawn around (before this
        iteration's update), for rules that refit around it or ignore the samples altogether.
        """
        dev = samples - new_mean
        if self.covariance == "diagonal":
            fit = np.diag(weights @ dev**2)
        else:
            fit = (weights[:, None] * dev).T @ dev
        return self.std_smoothing * fit + (1 - self.std_smoothing) * cov

    def batch_size(self, iteration: int) -> int:
        """``K_i = max(K_min, round(K d^-i))`` for the 0-based ``iteration``."""
        if self.population_decay == 1.0:
            return self.population
        k_min = max(2, self.population // 4)
        return max(k_min, int(round(self.population * self.population_decay**-iteration)))

    # ------------------------------------------------------------ ask / tell
    def start(self, space: SearchSpace, rng: np.random.Generator) -> None:
        """Begin at the space's start distribution ``N(0, I)``."""
        m = space.dim
        self._mean, self._cov = np.zeros(m), np.eye(m)
        self._kept_z, self._kept_c = np.zeros((0, m)), np.zeros(0)
        self._iteration, self._stalls, self._prev, self._best = 0, 0, np.inf, np.inf
        self._std_norm0 = float(np.sqrt(m))
        self._asked = False

    def ask(self, rng: np.random.Generator) -> NDArray[np.float64]:
        """``K_i`` draws of ``N(mean, C)``: ``mean + e L^T`` with ``L L^T = C`` and ``e`` the
        :meth:`noise`.
        """
        self._asked = True
        k = self.batch_size(self._iteration)
        root = covariance_root(self._cov)
        return self._mean + self.noise(k, rng) @ root.T

    def noise(self, k: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """``(k, m)`` standard normal draws (a subclass may correlate them, keeping their
        total variance ``m``).
        """
        return rng.standard_normal((k, self._mean.size))

    def tell(self, z: NDArray[np.float64], costs: NDArray[np.float64]) -> dict[str, Any]:
        """Refit ``mean`` and ``C`` from the weighted batch (and the elite memory); the origin
        told before the first ask joins the elite memory only.
        """
        self._best = min(self._best, float(np.min(costs)))
        if not self._asked:
            if self.keep_elites and np.isfinite(costs).any():
                self._kept_z, self._kept_c = z[np.isfinite(costs)], costs[np.isfinite(costs)]
            return {}
        self._iteration += 1
        pool_z, pool_c = z, costs
        if self.keep_elites:
            pool_z = np.vstack([z, self._kept_z])
            pool_c = np.concatenate([costs, self._kept_c])
            order = np.argsort(pool_c, kind="stable")[: self.keep_elites]
            order = order[np.isfinite(pool_c[order])]
            self._kept_z, self._kept_c = pool_z[order].copy(), pool_c[order].copy()
        if np.isfinite(pool_c).any():
            w = self.weights(pool_c)
            gamma, elite_mean = self.level(pool_c, w)
            new_mean = w @ pool_z
            cov = self.update_cov(pool_z, w, self._mean, new_mean, self._cov, self._iteration)
            self._mean = self.mean_smoothing * new_mean + (1 - self.mean_smoothing) * self._mean
            cov = 0.5 * (cov + cov.T)
            # the floor: raise small variances (adds a PSD diagonal, so C stays PSD)
            cov[np.diag_indices_from(cov)] = np.maximum(np.diag(cov), self.std_floor**2)
            self._cov = cov
        else:  # nothing feasible: keep the distribution and sample again
            gamma, elite_mean = np.inf, np.inf
        std_norm = float(np.sqrt(np.trace(self._cov)))
        watched = gamma if self.stall_on == "level" else self._best
        prev = self._prev
        stalled = (
            np.isfinite(watched)
            and np.isfinite(prev)
            and prev - watched <= self.tol * max(abs(prev), 1e-12)
        )
        self._stalls = self._stalls + 1 if stalled else 0
        self._prev = min(prev, watched)
        focused = (
            self.converge_std_ratio is None or std_norm <= self.converge_std_ratio * self._std_norm0
        )
        return {
            "gamma": gamma,
            "elite_mean_cost": elite_mean,
            "std_norm": std_norm,
            "population": int(z.shape[0]),
            "converged": bool(self._stalls >= self.patience and focused),
        }
