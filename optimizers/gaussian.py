"""The Gaussian sampling search that cross-entropy and PI² share.

Each iteration draws K plans from ``N(mu, C)`` (clipped to the bounds), scores them, turns the
costs into sample weights (the subclass's rule: CE's equal weights on the elites, PI²'s soft-max)
and refits ``mu`` and ``C`` from the weighted plans, smoothed (``mu <- a mu_new + (1 - a) mu``,
``C <- b C_fit + (1 - b) C``) and with a floor on each std. NaN and infinite costs (discarded
plans) get weight 0; a batch with no finite cost leaves the distribution as it was.

Three choices beyond the textbook loop, each optional, each because the plain loop wastes
budget on the planning problems:

* **Elite memory** (``keep_elites``). The best plans evaluated so far (the start plan
  included) join every iteration's batch in the weighting, with their known costs (they are
  not rolled out again: the planning rollout is deterministic). Without it, a good plan found
  once is used for one refit and then forgotten, and a wide initial distribution keeps being
  refitted to samples that are all worse than the plans already seen. iCEM (Pinneri et al.,
  "Sample-efficient cross-entropy method for real-time planning", CoRL 2020) keeps a fraction
  of the elites for the same reason.
* **Population schedule** (``population_decay``). iCEM's ``K_i = max(K_min, K d^-i)``: wide
  batches while the distribution is wide, then smaller ones and more iterations once it has
  focused, which at a fixed rollout budget buys refits where they help (``K_min = max(2,
  K / 4)``). The last batch shrinks to the rollouts left (keeping one for the final mean).
* **A stopping rule that cannot fire early** (``stall_on``, ``converge_std_ratio``). The
  paper's rule stops after ``patience`` iterations without improvement of the level gamma;
  gamma is a noisy quantile of a random batch, so it can stall while the distribution is still
  as wide as at the start, i.e. before any convergence. ``stall_on: best`` watches the
  best-so-far instead (it never gets worse, so only a real lack of progress counts) and
  ``converge_std_ratio`` refuses to call it converged while ``sqrt(trace C)`` is above that
  fraction of its initial value: the search then runs on to its budget.

The start distribution is ``N(init_mean, C_0)`` with ``C_0`` the problem's start covariance
(:func:`~activeslam.optimizers.base.initial_covariance`). On the planning problems it is not diagonal: it is
shaped along the plans that keep the robots' end points
(:meth:`activeslam.model.scenario.Scenario.initial_covariance`), since nearly every draw from the
diagonal spread misses the targets by metres and is worse than the start plan. A
``covariance: diagonal`` search is therefore diagonal in ``C_0``'s principal axes (the
eigenvectors of ``C_0``; the parameters themselves when ``C_0`` is diagonal, as for the test
functions): the refit keeps the start's shape and adapts the spread along each of its axes. A
refit diagonal in the raw parameters would keep only the marginal spreads, i.e. the very
distribution the shaping replaced.

Restarts (``restarts``) are not part of the loop: :meth:`GaussianSearch.minimize` hands
:meth:`GaussianSearch.search` (one start) to :mod:`activeslam.optimizers.multistart`, which splits the
budget across starts, the same combinator for every optimizer.

The start plan is scored by :meth:`~activeslam.optimizers.base.Optimizer.run` (the best-so-far, hence
never worse than the start); the final mean is scored too, as the distribution's own answer.
History columns: the common ones, with ``gamma`` the level (subclass), ``elite_mean_cost`` the
weighted mean cost, ``std_norm = sqrt(trace C)``; plus ``population`` (the batch size).
"""

from __future__ import annotations

from abc import abstractmethod

import numpy as np
import pandas as pd

from activeslam.core.validation import check_scalar
from activeslam.optimizers.base import (
    HISTORY_COLUMNS,
    Budget,
    Optimizer,
    OptimizeResult,
    covariance_root,
    finite_costs,
    from_plan,
    initial_covariance,
    to_plan,
)
from activeslam.optimizers.multistart import RestartPolicy, multistart_minimize

#: what the stall test of the stopping rule watches
STALL_ON = ("level", "best")


class GaussianSearch(Optimizer):
    """Sampling search with a Gaussian over theta, updated from weighted samples.

    Args:
        population: samples per iteration K (>= 2; the first iteration's with a schedule).
        max_iterations, max_rollouts, max_wall_time_s: the :class:`~activeslam.optimizers.base.Budget`.
        mean_smoothing: ``mu <- a mu_new + (1 - a) mu`` (in (0, 1]).
        std_smoothing: ``C <- b C_fit + (1 - b) C`` (in (0, 1]).
        std_floor: lower bound on each std, as a fraction of the initial std (>= 0).
        tol: relative improvement below which an iteration counts as a stall.
        patience: stop after this many consecutive stalls.
        covariance: ``"diagonal"`` (independent stds along the start covariance's principal
            axes: the parameters themselves for a diagonal start) or ``"full"`` (a full covariance refitted
            from the weighted samples: follows curved valleys, costs an ``m x m`` Cholesky per
            iteration).
        keep_elites: the best plans evaluated so far carried into each iteration's weighting
            (0: none, the plain method).
        population_decay: ``d >= 1`` of the schedule ``K_i = max(K_min, K d^-i)`` (1: fixed).
        stall_on: ``"level"`` (gamma, the paper's rule) or ``"best"`` (the best-so-far).
        converge_std_ratio: converged only once ``sqrt(trace C)`` is at most this fraction of
            its initial value (``None``: no such condition).
        restarts: a :class:`~activeslam.optimizers.multistart.RestartPolicy` or its YAML block (``starts``,
            ``screen``, ``screen_scales``, ``restart_on_stall``, ``restart_spread``): the run's
            budget split across starts by :mod:`activeslam.optimizers.multistart` (``None``: one start
            from ``init_mean``).
    """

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
        restarts=None,
    ):
        self.population = check_scalar("optimizer.population", population, integer=True, minimum=2)
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)
        self.mean_smoothing = check_scalar(
            "optimizer.mean_smoothing", mean_smoothing, open_interval=(0.0, 1.0 + 1e-12)
        )
        self.std_smoothing = check_scalar(
            "optimizer.std_smoothing", std_smoothing, open_interval=(0.0, 1.0 + 1e-12)
        )
        self.std_floor = check_scalar("optimizer.std_floor", std_floor, nonnegative=True)
        self.tol = check_scalar("optimizer.tol", tol, nonnegative=True)
        self.patience = check_scalar("optimizer.patience", patience, integer=True, minimum=1)
        if covariance not in ("diagonal", "full"):
            raise ValueError(
                f"optimizer.covariance: expected 'diagonal' or 'full', got {covariance!r}"
            )
        self.covariance = covariance
        self.keep_elites = check_scalar(
            "optimizer.keep_elites", keep_elites, integer=True, nonnegative=True
        )
        self.population_decay = check_scalar(
            "optimizer.population_decay", population_decay, minimum=1.0
        )
        if stall_on not in STALL_ON:
            raise ValueError(
                f"optimizer.stall_on: expected one of {list(STALL_ON)}, got {stall_on!r}"
            )
        self.stall_on = stall_on
        self.converge_std_ratio = (
            None
            if converge_std_ratio is None
            else check_scalar(
                "optimizer.converge_std_ratio", converge_std_ratio, open_interval=(0.0, 1.0)
            )
        )
        self.restarts = RestartPolicy.from_config(restarts)
        self._axes = None  # the principal axes of a diagonal search (set per start by search)

    # --------------------------------------------------------------- the hooks
    @abstractmethod
    def weights(self, costs: np.ndarray) -> np.ndarray:
        """Sample weights ``(K,)`` (non-negative, summing to 1, zero for infinite costs).

        ``costs`` has NaN already mapped to ``+inf``; at least one cost is finite.
        """

    @abstractmethod
    def level(self, costs: np.ndarray, weights: np.ndarray) -> tuple[float, float]:
        """``(gamma, elite_mean_cost)`` of an iteration: the level the stopping rule watches."""

    def update_cov(
        self,
        samples: np.ndarray,
        weights: np.ndarray,
        mean: np.ndarray,
        new_mean: np.ndarray,
        cov: np.ndarray,
        iteration: int,
    ) -> np.ndarray:
        """Next covariance ``(m, m)`` (the base then symmetrises it and applies the floor).

        By default the weighted sample covariance around the new mean (its diagonal only, for
        ``covariance="diagonal"``), smoothed: ``C <- b C_fit + (1 - b) C`` with
        ``b = std_smoothing``. ``mean`` is the mean the samples were drawn around (before this
        iteration's update), for rules that refit around it or ignore the samples altogether.
        """
        dev = samples - new_mean
        if self.covariance == "diagonal" and self._axes is not None:
            # diagonal in the start covariance's principal axes (see search)
            fit = (self._axes * (weights @ (dev @ self._axes) ** 2)) @ self._axes.T
        elif self.covariance == "diagonal":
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

    def rollouts_per_iteration(self) -> int:
        return self.population

    # -------------------------------------------------------------- the loop
    def minimize(self, problem, rng: np.random.Generator, callback=None) -> OptimizeResult:
        if self.restarts is None or self.restarts.trivial:
            return self.search(problem, rng, callback)
        return multistart_minimize(self, self.search, self.restarts, problem, rng, callback)

    def search(self, problem, rng: np.random.Generator, callback=None) -> OptimizeResult:
        """One start: the sampling loop from ``N(init_mean, C_0)``, ``C_0`` the problem's
        start covariance (:func:`~activeslam.optimizers.base.initial_covariance`).
        """
        lower, upper = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
        # the search lives in the problem's sampling coordinates (its chart, if any; see
        # activeslam.optimizers.base.to_plan): draws, refits and the elite memory are chart points, the
        # plans evaluated are their images
        mean = np.clip(
            from_plan(problem, np.clip(problem.init_mean, lower, upper))[0], lower, upper
        )
        cov = initial_covariance(problem)
        std0 = np.sqrt(np.diag(cov))
        # a "diagonal" search is diagonal in the start covariance's principal axes: the plain
        # parameter axes for a diagonal start, the shaped start's eigenvectors otherwise (a
        # refit diagonal in the parameter axes would discard that shape at the first iteration)
        off = cov - np.diag(np.diag(cov))
        self._axes = None if not np.any(off) else np.linalg.eigh(cov)[1]
        floor_var = (self.std_floor * std0) ** 2
        std_norm0 = float(np.sqrt(np.trace(cov)))
        start_rollouts = problem.rollouts
        # the elite memory starts with the start plan (scored by Optimizer.run)
        kept_x, kept_c = from_plan(problem, problem.best_theta), np.array([problem.best_cost])

        rows, population, status = [], None, None
        prev, stalls, iteration = np.inf, 0, 0
        while True:
            k = self.batch_size(iteration)
            spent = problem.rollouts - start_rollouts
            if self.budget.max_rollouts is not None and iteration > 0:
                # the last batch takes what is left (one rollout kept for the final mean)
                left = self.budget.max_rollouts - spent - 1
                if 2 <= left < k:
                    k = left
            status = self.budget.exhausted(iteration, spent, problem.elapsed(), k)
            if status is not None:
                break
            root = covariance_root(cov)
            samples = np.clip(mean + rng.standard_normal((k, mean.size)) @ root.T, lower, upper)
            plans = to_plan(problem, samples)
            costs = finite_costs(problem.evaluate(plans, rng).total)
            population = plans
            iteration += 1
            pool_x, pool_c = samples, costs
            if self.keep_elites:
                pool_x, pool_c = np.vstack([samples, kept_x]), np.concatenate([costs, kept_c])
                order = np.argsort(pool_c, kind="stable")[: self.keep_elites]
                order = order[np.isfinite(pool_c[order])]
                kept_x, kept_c = pool_x[order].copy(), pool_c[order].copy()
            if np.isfinite(pool_c).any():
                w = self.weights(pool_c)
                gamma, elite_mean = self.level(pool_c, w)
                new_mean = w @ pool_x
                cov = self.update_cov(pool_x, w, mean, new_mean, cov, iteration)
                mean = np.clip(
                    self.mean_smoothing * new_mean + (1 - self.mean_smoothing) * mean, lower, upper
                )
                cov = 0.5 * (cov + cov.T)
                # the floor: raise small variances (adds a PSD diagonal, so cov stays PSD)
                cov[np.diag_indices_from(cov)] = np.maximum(np.diag(cov), floor_var)
            else:  # nothing feasible: keep the distribution and sample again
                gamma, elite_mean = np.inf, np.inf
            std_norm = float(np.sqrt(np.trace(cov)))
            row = {
                "iteration": iteration,
                "gamma": gamma,
                "best": problem.best_cost,
                "elite_mean_cost": elite_mean,
                "std_norm": std_norm,
                "rollouts": problem.rollouts - start_rollouts,
                "feasible_fraction": float(np.isfinite(costs).mean()),
                "wall_time_s": problem.elapsed(),
                "population": k,
            }
            rows.append(row)
            if callback is not None:
                callback(row)
            watched = gamma if self.stall_on == "level" else problem.best_cost
            if (
                np.isfinite(watched)
                and np.isfinite(prev)
                and prev - watched <= self.tol * max(abs(prev), 1e-12)
            ):
                stalls += 1
            else:
                stalls = 0
            prev = min(prev, watched)
            focused = (
                self.converge_std_ratio is None or std_norm <= self.converge_std_ratio * std_norm0
            )
            if stalls >= self.patience and focused:
                status = "converged"
                break
        # the final mean is a candidate too (it is what the distribution converged to)
        if (
            self.budget.max_rollouts is None
            or problem.rollouts - start_rollouts + 1 <= self.budget.max_rollouts
        ):
            problem.evaluate(to_plan(problem, mean[None]), rng)
        history = pd.DataFrame(rows, columns=[*HISTORY_COLUMNS, "population"])
        return OptimizeResult(
            problem.best_theta,
            problem.best_cost,
            problem.rollouts - start_rollouts,
            iteration,
            problem.elapsed(),
            history,
            status,
            population,
        )
