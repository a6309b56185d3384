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


#: the budget keys every optimizer honours (its own YAML keys and the shared ``budget.*`` ones)
BUDGET_KEYS = ("max_iterations", "max_rollouts", "max_wall_time_s")
#: result statuses that mean "a budget stopped it", and the key each one names
BUDGET_STATUS_KEYS = {"max_iterations": "max_iterations", "max_rollouts": "max_rollouts",
                      "max_wall_time": "max_wall_time_s"}


@dataclass(frozen=True)
class Budget:
    """Compute budget shared by every optimizer. ``None`` means unlimited (not all may be).

    ``origin`` maps each key to the config key it came from (``optimizer.max_rollouts`` or the
    shared ``budget.max_rollouts``), so that an error names the key the user actually set.
    """

    max_iterations: int | None = 100
    max_rollouts: int | None = None
    max_wall_time_s: float | None = None
    origin: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        for key in ("max_iterations", "max_rollouts"):
            if getattr(self, key) is not None:
                object.__setattr__(self, key, check_scalar(self.key(key), getattr(self, key),
                                                           integer=True, minimum=1))
        if self.max_wall_time_s is not None:
            object.__setattr__(self, "max_wall_time_s", check_scalar(
                self.key("max_wall_time_s"), self.max_wall_time_s, positive=True))

    @property
    def unlimited(self) -> bool:
        return all(getattr(self, k) is None for k in BUDGET_KEYS)

    def key(self, name: str) -> str:
        """The config key a budget entry came from (``optimizer.<name>`` unless shared)."""
        return self.origin.get(name, f"optimizer.{name}")

    def override(self, shared) -> Budget:
        """This budget with the non-null entries of ``shared`` (a mapping of
        :data:`BUDGET_KEYS`, the config's ``budget:`` block) in place of its own."""
        if shared is None:
            return self
        if isinstance(shared, Budget):
            shared = {k: getattr(shared, k) for k in BUDGET_KEYS}
        try:
            items = dict(shared).items()
        except (TypeError, ValueError):
            raise ValueError(f"budget: expected a mapping of {list(BUDGET_KEYS)}, "
                             f"got {shared!r}") from None
        values = {k: getattr(self, k) for k in BUDGET_KEYS}
        origin = dict(self.origin)
        for key, value in items:
            if key not in BUDGET_KEYS:
                raise ValueError(f"budget.{key}: unknown key (expected one of "
                                 f"{list(BUDGET_KEYS)})")
            if value is not None:
                values[key], origin[key] = value, f"budget.{key}"
        return Budget(**values, origin=origin)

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


class BudgetExhausted(Exception):  # noqa: N818 (a signal, not an error)
    """Raised by :class:`BudgetedProblem` when a batch would overrun the budget; the base
    class's :meth:`Optimizer.run` catches it. Private to the optimizer core: optimizers need not
    catch it (a cooperative one checks :meth:`BudgetedProblem.exhausted` first)."""

    def __init__(self, reason: str):
        super().__init__(f"activeslam budget exhausted: {reason}")
        self.reason = reason


class BudgetedProblem:
    """The problem as an optimizer sees it inside :meth:`Optimizer.run`: a counting wrapper.

    It forwards everything to the wrapped problem (``dim``, bounds, ``init_*``, ``symbolic``,
    ...) and owns the run's bookkeeping:

    * ``rollouts``: rollout-equivalents spent in this run (read-only). ``evaluate`` charges one
      per plan; gradient methods charge their symbolic work with :meth:`charge`.
    * the budget: a batch (or a charge) that would exceed ``max_rollouts``, or that arrives
      after ``max_wall_time_s``, is refused whole with :class:`BudgetExhausted`, and every later
      one too (``stopped`` says why). The refusal is recorded before it is raised, so an
      optimizer that swallows the exception (CasADi turns exceptions inside IPOPT callbacks into
      failed evaluations) still ends with the right status.
    * the best-so-far: ``best_theta`` / ``best_cost``, the lowest finite cost of every plan
      evaluated (NaN counts as ``+inf``), so the run's result is the best plan evaluated.
    * ``last_batch``: the latest batch of more than one plan (the figures' sampled plans).
    """

    def __init__(self, problem, budget: Budget, t0: float | None = None):
        self.__dict__.update(inner=problem, budget=budget,
                             t0=time.perf_counter() if t0 is None else t0, _rollouts=0,
                             stopped=None, best_cost=np.inf, best_theta=None, last_batch=None,
                             iterations=0)

    def __getattr__(self, name):  # only called for what the wrapper does not define
        return getattr(self.__dict__["inner"], name)

    @property
    def rollouts(self) -> int:
        return self._rollouts

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def exhausted(self, iterations: int | None = None, next_rollouts: int = 0) -> str | None:
        """The budget that forbids spending ``next_rollouts`` more (after ``iterations``
        iterations; ``None``: the count the base has seen), or ``None``."""
        if self.stopped is not None:
            return self.stopped
        return self.budget.exhausted(self.iterations if iterations is None else iterations,
                                     self._rollouts, self.elapsed(), next_rollouts)

    def charge(self, n: int) -> None:
        """Spend ``n`` rollout-equivalents (symbolic work), or raise :class:`BudgetExhausted`."""
        n = int(n)
        if self.stopped is None:
            budget = self.budget
            if budget.max_wall_time_s is not None and self.elapsed() >= budget.max_wall_time_s:
                self.__dict__["stopped"] = "max_wall_time"
            elif budget.max_rollouts is not None and self._rollouts + n > budget.max_rollouts:
                self.__dict__["stopped"] = "max_rollouts"
        if self.stopped is not None:
            raise BudgetExhausted(self.stopped)
        self.__dict__["_rollouts"] += n

    def stop(self, reason: str) -> None:
        """Refuse every later batch (the base calls this when the iterations are spent)."""
        if self.stopped is None:
            self.__dict__["stopped"] = reason

    def evaluate(self, thetas, rng=None):
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        self.charge(thetas.shape[0])
        terms = self.inner.evaluate(thetas, rng)
        costs = finite_costs(terms.total)
        if costs.size:
            i = int(np.argmin(costs))
            if costs[i] < self.best_cost or self.best_theta is None:
                lower = np.asarray(self.inner.lower, float)
                upper = np.asarray(self.inner.upper, float)
                self.__dict__.update(best_cost=float(costs[i]),
                                     best_theta=np.clip(thetas[i], lower, upper))
        if thetas.shape[0] > 1:
            self.__dict__["last_batch"] = thetas.copy()
        return terms


class Optimizer(ABC):
    """Minimise a planning problem; one class + one YAML in ``conf/optimizer/`` per method.

    Callers use :meth:`run`, which owns the bookkeeping every optimizer shares; a method
    implements the hook :meth:`minimize`. An optimizer's own budget keys live in
    ``self.budget`` (a :class:`Budget` built from its YAML); :meth:`run` replaces it for the
    duration of the run by the effective budget (the shared ``budget.*`` keys win), less what
    the start plan cost, so an optimizer that reads ``self.budget`` stops on its own; one that
    does not is stopped by the :class:`BudgetedProblem` all the same.
    """

    name: str = "optimizer"
    #: a search that converges on a smooth bounded problem (False only for baselines such as
    #: random draws; the conformance suite then checks best-of-N instead of convergence)
    converges: bool = True

    @abstractmethod
    def minimize(self, problem, rng: np.random.Generator, callback=None) -> OptimizeResult:
        """The method's search (the hook :meth:`run` calls).

        ``problem`` is a :class:`BudgetedProblem` whose start plan (``init_mean`` clipped to
        the bounds) is already evaluated (``problem.best_cost``); ``callback(row: dict)`` must
        be called after each iteration with the :data:`HISTORY_COLUMNS` (it counts the
        iterations against ``max_iterations``). The returned theta and cost are replaced by the
        problem's best-so-far, its rollouts by the problem's count.
        """

    def rollouts_per_iteration(self) -> int:
        """Rollout-equivalents one iteration needs at least (``population`` if it has one): a
        budget below the start plan plus this is an error, not a run of zero iterations."""
        return int(getattr(self, "population", 1))

    def run(self, problem, rng: np.random.Generator, budget=None,
            callback=None) -> OptimizeResult:
        """Minimise ``problem`` within the budget; the entry point for every caller.

        Args:
            problem: offers ``dim``, ``lower``, ``upper``, ``init_mean``, ``init_std``,
                ``evaluate`` (and ``symbolic`` for gradient methods).
            rng: the run's only source of randomness.
            budget: the shared budget (the config's ``budget:`` block, a mapping of
                :data:`BUDGET_KEYS`; ``None`` entries keep the optimizer's own values).
            callback: called with each history row.

        Returns the :class:`OptimizeResult` whose ``theta`` is the best plan evaluated (the
        start plan included, so never worse than the start), ``rollouts`` what the run spent,
        and ``status`` the budget that stopped it (``max_rollouts``, ``max_iterations``,
        ``max_wall_time``) or the method's own reason.

        Raises:
            ValueError: naming the key, for a bad budget or one that allows no iteration.
        """
        own = self.__dict__.get("budget")
        own_is_budget = isinstance(own, Budget)
        if own_is_budget:
            effective = own.override(budget)
        else:  # an optimizer without budget keys of its own: the shared ones only
            effective = _shared_only(budget or {})
        if effective.unlimited:
            raise ValueError(f"optimizer: expected at least one of max_iterations, max_rollouts, "
                             f"max_wall_time_s to be set (in the optimizer's YAML or as "
                             f"budget.<key>); {self.name} has no limit")
        per_iteration = max(1, int(self.rollouts_per_iteration()))
        if effective.max_rollouts is not None and effective.max_rollouts < 1 + per_iteration:
            raise ValueError(
                f"{effective.key('max_rollouts')}: expected at least {1 + per_iteration} (the "
                f"start plan and one iteration of {self.name}, which costs {per_iteration}), "
                f"got {effective.max_rollouts}")
        t0 = time.perf_counter()
        wrapped = BudgetedProblem(problem, effective, t0)
        lower, upper = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
        start = np.clip(np.asarray(problem.init_mean, float), lower, upper)
        wrapped.evaluate(start[None], rng)
        rows: list[dict] = []

        def on_row(row: dict):
            rows.append(dict(row))
            wrapped.__dict__["iterations"] = len(rows)
            if callback is not None:
                callback(row)
            # an optimizer that reads self.budget stops itself after max_iterations; one that
            # does not is stopped here, at once
            limit = effective.max_iterations
            if limit is not None and len(rows) >= limit + (1 if own_is_budget else 0):
                wrapped.stop("max_iterations")
                raise BudgetExhausted("max_iterations")

        if own_is_budget:  # what is left after the start plan, in the optimizer's own terms
            left = {"max_iterations": effective.max_iterations,
                    "max_rollouts": None if effective.max_rollouts is None else
                    effective.max_rollouts - wrapped.rollouts,
                    "max_wall_time_s": None if effective.max_wall_time_s is None else
                    max(effective.max_wall_time_s - wrapped.elapsed(), 1e-9)}
            self.budget = Budget(**left, origin=effective.origin)
        result = None
        try:
            result = self.minimize(wrapped, rng, callback=on_row)
        except BudgetExhausted:
            pass
        except RuntimeError as exc:  # raised through CasADi, which wraps callback exceptions
            if wrapped.stopped is None or "activeslam budget exhausted" not in str(exc):
                raise
        finally:
            if own_is_budget:
                self.budget = own
        if result is None:
            history = pd.DataFrame(rows)
            history = history[[*HISTORY_COLUMNS, *[c for c in history.columns
                                                   if c not in HISTORY_COLUMNS]]] \
                if len(rows) else pd.DataFrame(columns=list(HISTORY_COLUMNS))
            result = OptimizeResult(wrapped.best_theta, wrapped.best_cost, 0, len(rows), 0.0,
                                    history, wrapped.stopped, wrapped.last_batch)
        elif wrapped.stopped is not None and result.status not in BUDGET_STATUS_KEYS:
            result.status = wrapped.stopped
        result.theta, result.cost = wrapped.best_theta.copy(), float(wrapped.best_cost)
        result.rollouts, result.wall_time_s = wrapped.rollouts, wrapped.elapsed()
        if result.population is None:
            result.population = wrapped.last_batch
        if result.iterations == 0 and result.status in BUDGET_STATUS_KEYS:
            key = effective.key(BUDGET_STATUS_KEYS[result.status])
            raise ValueError(f"{key}: the budget allowed no iteration of {self.name} (it stopped "
                             f"after the start plan, {result.rollouts} rollouts); raise it")
        return result

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not k.startswith("_"))
        return f"{type(self).__name__}({args})"


def _shared_only(budget) -> Budget:
    """A :class:`Budget` from the shared keys alone (for an optimizer without its own)."""
    values = {k: dict(budget).get(k) for k in BUDGET_KEYS}
    unknown = set(dict(budget)) - set(BUDGET_KEYS)
    if unknown:
        raise ValueError(f"budget.{sorted(unknown)[0]}: unknown key (expected one of "
                         f"{list(BUDGET_KEYS)})")
    return Budget(**values, origin={k: f"budget.{k}" for k in BUDGET_KEYS})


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
            row = {"iteration": iteration, "gamma": gamma, "best": problem.best_cost,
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
            problem.evaluate(mean[None], rng)
        history = pd.DataFrame(rows, columns=list(HISTORY_COLUMNS))
        return OptimizeResult(problem.best_theta, problem.best_cost,
                              problem.rollouts - start_rollouts,
                              iteration, time.perf_counter() - t0, history, status, population)
