"""The ``Optimizer`` interface, its result, and the budget every optimizer shares.

An optimizer minimises a problem that offers (see :mod:`activeslam.problem`)::

    dim, lower (m,), upper (m,), init_mean (m,), init_std (m,), [init_cov (m, m), chart]
    evaluate(thetas (K, m), rng) -> CostTerms   (.total (K,); +inf for infeasible plans)
    rollouts                                    (plans evaluated so far, the budget's unit)

and returns an :class:`OptimizeResult`. Every optimizer honours the same budget keys
(``max_iterations``, ``max_rollouts``, ``max_wall_time_s``) so that runs compare at equal compute.

The bookkeeping lives here, once, for every optimizer, built-in or plug-in:
:meth:`Optimizer.run` is the only entry point. It merges the optimizer's own budget keys with
the shared ``budget.*`` ones (the shared ones win), rejects a budget smaller than one iteration
naming the key, scores the start plan, and hands the method a :class:`BudgetedProblem`: a
counting wrapper that charges every rollout (and, through :meth:`BudgetedProblem.charge`, the
rollout-equivalents of symbolic work), refuses a batch that would overrun the budget, and keeps
the best plan evaluated. The method itself is the hook :meth:`Optimizer.minimize`. Whatever
the hook returns or raises, the result is the best plan evaluated (never worse than the start)
and its status names the budget that stopped it.

The Gaussian sampling search shared by cross-entropy and PI² is :mod:`optimizers.gaussian`.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from slambase.validation import check_scalar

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


class BudgetExhausted(Exception):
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


def initial_covariance(problem) -> np.ndarray:
    """``(m, m)``: the covariance the sampling optimizers (and ``random``) start from.

    A problem may offer ``init_cov`` (the planning problem's is shaped by the plan's kinematics,
    :meth:`activeslam.scenario.Scenario.initial_covariance`); otherwise it is
    ``diag(init_std^2)``.
    """
    cov = getattr(problem, "init_cov", None)
    if cov is None:
        return np.diag(np.asarray(problem.init_std, float) ** 2)
    return np.array(cov, dtype=float)


def to_plan(problem, u: np.ndarray) -> np.ndarray:
    """Plans ``(K, m)`` for points ``u (K, m)`` of the coordinates the samplers draw in: the
    problem's ``chart`` where it has one (the planning problem's end-point coordinates,
    :class:`activeslam.chart.EndPointChart`), else ``u`` itself."""
    chart = getattr(problem, "chart", None)
    return np.atleast_2d(u) if chart is None else chart.to_plan(u)


def from_plan(problem, thetas: np.ndarray) -> np.ndarray:
    """The samplers' coordinates ``(K, m)`` of plans ``thetas (K, m)`` (inverse of
    :func:`to_plan`)."""
    chart = getattr(problem, "chart", None)
    return np.atleast_2d(np.asarray(thetas, float)) if chart is None else \
        chart.from_plan(thetas)


def covariance_root(cov: np.ndarray) -> np.ndarray:
    """``L`` with ``L L^T = cov`` (Cholesky; a symmetric square root by ``eigh`` when ``cov``
    is singular, e.g. a rank-deficient refit or a shaped start with a zero direction)."""
    try:
        return np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        eigval, eigvec = np.linalg.eigh(0.5 * (cov + cov.T))
        return eigvec * np.sqrt(np.clip(eigval, 0.0, None))


def finite_costs(costs: np.ndarray) -> np.ndarray:
    """Costs with NaN mapped to ``+inf`` (NaN is never better than anything)."""
    costs = np.asarray(costs, dtype=float)
    return np.where(np.isnan(costs), np.inf, costs)
