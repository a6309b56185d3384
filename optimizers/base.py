"""The ``Optimizer`` interface, its result, budgets, and the Gaussian search CE and PI² share.

An optimizer minimises a problem that offers (see :mod:`activeslam.problem`)::

    dim, lower (m,), upper (m,), init_mean (m,), init_std (m,)
    evaluate(thetas (K, m), rng) -> CostTerms   (.total (K,); +inf for infeasible plans)
    rollouts                                    (plans evaluated so far, the budget's unit)

and returns an :class:`OptimizeResult`. Every optimizer honours the same budget keys
(``max_iterations``, ``max_rollouts``, ``max_wall_time_s``) so that runs compare at equal compute.

:class:`GaussianSearch` owns everything sampling planners have in common: sampling around the
current mean inside the bounds, NaN/inf costs ranked last, smoothed mean and covariance (diagonal or full) updates with a std floor, best-so-far bookkeeping (the start mean included, so the result is never worse than
the start), the stopping rule on the level ``gamma`` (no improvement beyond a tolerance for
``patience`` iterations, the paper's rule) and the per-iteration history. A subclass says only
how costs become sample weights (:meth:`GaussianSearch.weights`) and what its level is, and may
replace the covariance rule (:meth:`GaussianSearch.update_cov`; PI² decays it instead).
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from activeslam.validation import check_scalar

#: columns every optimizer's history has (one row per iteration)
HISTORY_COLUMNS = ("iteration", "gamma", "best", "elite_mean_cost", "std_norm", "rollouts",
                   "feasible_fraction", "wall_time_s")


@dataclass
class OptimizeResult:
    """What :meth:`Optimizer.minimize` returns."""

    theta: np.ndarray  # (m,) best plan found
    cost: float  # its cost as the optimizer evaluated it
    rollouts: int  # plans evaluated (rollout-equivalents for gradient methods)
    iterations: int
    wall_time_s: float
    history: pd.DataFrame  # HISTORY_COLUMNS (+ optimizer-specific ones)
    status: str  # why it stopped: converged | max_iterations | max_rollouts | max_wall_time | ...
    population: np.ndarray | None = None  # last sampled plans, (K, m), for figures
    info: dict = field(default_factory=dict)  # optimizer-specific scalars for the result row


@dataclass(frozen=True)
class Budget:
    """Compute budget shared by every optimizer. ``None`` means unlimited (not all may be)."""

    max_iterations: int | None = 100
    max_rollouts: int | None = None
    max_wall_time_s: float | None = None

    def __post_init__(self):
        if self.max_iterations is None and self.max_rollouts is None and \
                self.max_wall_time_s is None:
            raise ValueError("optimizer: expected at least one of max_iterations, max_rollouts, "
                             "max_wall_time_s to be set")
        for key in ("max_iterations", "max_rollouts"):
            if getattr(self, key) is not None:
                object.__setattr__(self, key, check_scalar(f"optimizer.{key}", getattr(self, key),
                                                           integer=True, minimum=1))
        if self.max_wall_time_s is not None:
            object.__setattr__(self, "max_wall_time_s", check_scalar(
                "optimizer.max_wall_time_s", self.max_wall_time_s, positive=True))

    def exhausted(self, iterations: int, rollouts: int, elapsed: float,
                  next_rollouts: int = 0) -> str | None:
        """The reason to stop before spending ``next_rollouts`` more, or ``None``."""
        if self.max_iterations is not None and iterations >= self.max_iterations:
            return "max_iterations"
        if self.max_rollouts is not None and rollouts + next_rollouts > self.max_rollouts:
            return "max_rollouts"
        if self.max_wall_time_s is not None and elapsed >= self.max_wall_time_s:
            return "max_wall_time"
        return None


class Optimizer(ABC):
    """Minimise a planning problem; one class + one YAML in ``conf/optimizer/`` per method."""

    name: str = "optimizer"

    @abstractmethod
    def minimize(self, problem, rng: np.random.Generator, callback=None) -> OptimizeResult:
        """Minimise ``problem``; ``callback(row: dict)`` is called after each iteration."""

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not k.startswith("_"))
        return f"{type(self).__name__}({args})"


def finite_costs(costs: np.ndarray) -> np.ndarray:
    """Costs with NaN mapped to ``+inf`` (NaN is never better than anything)."""
    costs = np.asarray(costs, dtype=float)
    return np.where(np.isnan(costs), np.inf, costs)


class GaussianSearch(Optimizer):
    """Sampling search with a diagonal Gaussian over theta, updated from weighted samples.

    Args:
        population: samples per iteration K (>= 2).
        max_iterations, max_rollouts, max_wall_time_s: the :class:`Budget`.
        mean_smoothing: ``mu <- a mu_new + (1 - a) mu`` (in (0, 1]).
        std_smoothing: ``sigma <- b sigma_new + (1 - b) sigma`` (in (0, 1]).
        std_floor: lower bound on each std, as a fraction of the initial std (>= 0).
        tol: relative improvement of ``gamma`` below which an iteration counts as a stall.
        patience: stop after this many consecutive stalls (the paper's rule).
        covariance: ``"diagonal"`` (independent stds) or ``"full"`` (a full covariance refitted
            from the weighted samples: follows curved valleys, costs an ``m x m`` Cholesky per
            iteration).
    """

    def __init__(self, population: int = 100, max_iterations: int | None = 50,
                 max_rollouts: int | None = None, max_wall_time_s: float | None = None,
                 mean_smoothing: float = 0.9, std_smoothing: float = 0.5,
                 std_floor: float = 1e-3, tol: float = 1e-3, patience: int = 3,
                 covariance: str = "diagonal"):
        self.population = check_scalar("optimizer.population", population, integer=True,
                                       minimum=2)
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)
        self.mean_smoothing = check_scalar("optimizer.mean_smoothing", mean_smoothing,
                                           open_interval=(0.0, 1.0 + 1e-12))
        self.std_smoothing = check_scalar("optimizer.std_smoothing", std_smoothing,
                                          open_interval=(0.0, 1.0 + 1e-12))
        self.std_floor = check_scalar("optimizer.std_floor", std_floor, nonnegative=True)
        self.tol = check_scalar("optimizer.tol", tol, nonnegative=True)
        self.patience = check_scalar("optimizer.patience", patience, integer=True, minimum=1)
        if covariance not in ("diagonal", "full"):
            raise ValueError(f"optimizer.covariance: expected 'diagonal' or 'full', "
                             f"got {covariance!r}")
        self.covariance = covariance

    # --------------------------------------------------------------- the hooks
    @abstractmethod
    def weights(self, costs: np.ndarray) -> np.ndarray:
        """Sample weights ``(K,)`` (non-negative, summing to 1, zero for infinite costs).

        ``costs`` has NaN already mapped to ``+inf``; at least one cost is finite.
        """

    @abstractmethod
    def level(self, costs: np.ndarray, weights: np.ndarray) -> tuple[float, float]:
        """``(gamma, elite_mean_cost)`` of an iteration: the level the stopping rule watches."""

    def update_cov(self, samples: np.ndarray, weights: np.ndarray, mean: np.ndarray,
                   new_mean: np.ndarray, cov: np.ndarray, iteration: int) -> np.ndarray:
        """Next covariance ``(m, m)`` (the base then symmetrises it and applies the floor).

        By default the weighted sample covariance around the new mean (its diagonal only, for
        ``covariance="diagonal"``), smoothed: ``C <- b C_fit + (1 - b) C`` with
        ``b = std_smoothing``. ``mean`` is the mean the samples were drawn around (before this
        iteration's update), for rules that refit around it or ignore the samples altogether.
        """
        dev = samples - new_mean
        if self.covariance == "diagonal":
            fit = np.diag(weights @ dev ** 2)
        else:
            fit = (weights[:, None] * dev).T @ dev
        return self.std_smoothing * fit + (1 - self.std_smoothing) * cov

    # -------------------------------------------------------------- the loop
    def minimize(self, problem, rng: np.random.Generator, callback=None) -> OptimizeResult:
        t0 = time.perf_counter()
        lower, upper = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
        mean = np.clip(np.asarray(problem.init_mean, float), lower, upper)
        std0 = np.asarray(problem.init_std, float)
        cov = np.diag(std0 ** 2)
        floor_var = (self.std_floor * std0) ** 2
        start_rollouts = problem.rollouts

        best_cost = float(finite_costs(problem.evaluate(mean[None], rng).total)[0])
        best_theta = mean.copy()
        rows, population, status = [], None, None
        prev_gamma, stalls, iteration = np.inf, 0, 0
        while True:
            spent = problem.rollouts - start_rollouts
            status = self.budget.exhausted(iteration, spent, time.perf_counter() - t0,
                                           self.population)
            if status is not None:
                break
            try:
                root = np.linalg.cholesky(cov + 1e-300 * np.eye(mean.size))
            except np.linalg.LinAlgError:  # singular (a rank-deficient full refit): sqrt by eigh
                eigval, eigvec = np.linalg.eigh(cov)
                root = eigvec * np.sqrt(np.clip(eigval, 0.0, None))
            samples = np.clip(mean + rng.standard_normal((self.population, mean.size)) @ root.T,
                              lower, upper)
            costs = finite_costs(problem.evaluate(samples, rng).total)
            population = samples
            iteration += 1
            finite = np.isfinite(costs)
            i_min = int(np.argmin(costs))
            if costs[i_min] < best_cost:
                best_cost, best_theta = float(costs[i_min]), samples[i_min].copy()
            if finite.any():
                w = self.weights(costs)
                gamma, elite_mean = self.level(costs, w)
                new_mean = w @ samples
                cov = self.update_cov(samples, w, mean, new_mean, cov, iteration)
                mean = np.clip(self.mean_smoothing * new_mean + (1 - self.mean_smoothing) * mean,
                               lower, upper)
                cov = 0.5 * (cov + cov.T)
                # the floor: raise small variances (adds a PSD diagonal, so cov stays PSD)
                cov[np.diag_indices_from(cov)] = np.maximum(np.diag(cov), floor_var)
            else:  # nothing feasible: keep the distribution and sample again
                gamma, elite_mean = np.inf, np.inf
            row = {"iteration": iteration, "gamma": gamma, "best": best_cost,
                   "elite_mean_cost": elite_mean, "std_norm": float(np.sqrt(np.trace(cov))),
                   "rollouts": problem.rollouts - start_rollouts,
                   "feasible_fraction": float(finite.mean()),
                   "wall_time_s": time.perf_counter() - t0}
            rows.append(row)
            if callback is not None:
                callback(row)
            if np.isfinite(gamma) and np.isfinite(prev_gamma) and \
                    prev_gamma - gamma <= self.tol * max(abs(prev_gamma), 1e-12):
                stalls += 1
            else:
                stalls = 0
            prev_gamma = min(prev_gamma, gamma)
            if stalls >= self.patience:
                status = "converged"
                break
        # the final mean is a candidate too (it is what the distribution converged to)
        if self.budget.max_rollouts is None or \
                problem.rollouts - start_rollouts + 1 <= self.budget.max_rollouts:
            final = float(finite_costs(problem.evaluate(mean[None], rng).total)[0])
            if final < best_cost:
                best_cost, best_theta = final, mean.copy()
        history = pd.DataFrame(rows, columns=list(HISTORY_COLUMNS))
        return OptimizeResult(best_theta, best_cost, problem.rollouts - start_rollouts,
                              iteration, time.perf_counter() - t0, history, status, population)
