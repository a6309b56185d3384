"""Multi-start: one combinator that splits an optimizer's budget across several starts.

A local search (a sampling search that focuses, a gradient method) returns the best plan of the
basin it settles in. On the planning problems the basins differ a lot (which side of a landmark
to pass, whether to meet the other robot), and the start distribution decides which one a
single run reaches: a run that focuses early on a poor basin spends the rest of its budget
refining it, while best-of-N random draws, which never focus, see more basins. The remedy does
not depend on the method, so it lives here, once, for every optimizer:

* **Budget split.** ``starts`` runs of the inner search share the run's budget (the rollouts and
  iterations :meth:`~optimizers.base.Optimizer.run` grants, less what was already spent): start
  ``i`` of ``n`` gets ``left / (n - i)``, so rollouts a start leaves unspent (it converged) pass
  to the following ones. ``max_wall_time_s`` is shared the same way.
* **The planned starts are the plain search** from ``N(init_mean, C_0)`` (the problem's start
  covariance, :func:`~optimizers.base.initial_covariance`), each with
  its own draws: at the full spread they are the part that explores, and find distant basins
  that no small step reaches. Whether one run reaches such a basin is a matter of luck (on
  single_robot a run either finds the far basin or refines the start plan), so two
  independent tries fail together far less often than one.
* **Screened restarts** (``screen``). Before a restart, ``screen`` plans are drawn around the
  best plan so far (one batch, charged to that restart); the restart's mean is the best of them
  and the centre, so it begins in the best basin seen.
* **A multi-scale screen** (``screen_scales``). The initial spread ``init_std`` is a guess at
  the basin's size; when it is far too wide every draw is worse than the mean (a plan that
  already reaches its goal, perturbed at full spread, misses it), and a search at that spread
  refits to bad plans. The screen's draws are therefore spread over ``C_0 * 3^-2j``, and
  the start takes the largest spread among the screen's best draws: the scale at which good
  plans are found, measured on the problem rather than tuned.
* **Restart on stall** (``restart_on_stall``, ``stall_iterations``). A start that goes
  ``stall_iterations`` iterations in a row without finding a new best plan (or that converges)
  is ended, and the search restarts with what is left: a screen around the best plan found so
  far (at the same spreads: a focused search cannot widen again on its own, and a search whose
  spread is too wide never improves) gives the restart's mean and spread.

The result is the best plan any start evaluated: the problem the inner search sees is a view of
the run's :class:`~optimizers.base.BudgetedProblem` (the same rollout count, budget refusal and
global best-so-far), with its own ``init_mean`` / ``init_std`` and a per-start best-so-far, so a
start's elite memory holds that start's plans, not the plans of a basin another start found.
History rows carry the run-wide ``rollouts`` and a ``start`` column (0-based).

* **Restarts of a local method** (``restart_from: initial``, ``restart_limit``,
  ``stall_iterations: null``). A deterministic local search (SCP, IPOPT) that has converged
  would converge again from the best plan, so its restarts begin at the best of ``screen``
  draws from the initial distribution instead (the best-so-far not among them: a new basin),
  at most ``restart_limit`` times, each when the previous start has ended by itself (no
  stall test: a local method's own convergence test says when). Such a start takes all the
  budget left (``starts: 1``), so the first start is never cut short by a split.

A start that had all the budget left (the last planned start, or a restart) and ended on a
budget ends the run: what it left is what it judged too little for one more iteration.

Use it as a combinator (``MultiStart(inner, starts=3, screen=100)``, or ``_target_:
optimizers.multistart.MultiStart`` with an ``inner:`` block), or through the ``restarts:`` block
that :class:`~optimizers.gaussian.GaussianSearch`'s YAMLs (cem, pi2) accept, which builds the
same :class:`RestartPolicy`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from optimizers.base import (
    BUDGET_KEYS,
    BUDGET_STATUS_KEYS,
    Budget,
    Optimizer,
    OptimizeResult,
    covariance_root,
    finite_costs,
    from_plan,
    initial_covariance,
    to_plan,
)
from slambase.validation import check_scalar

#: the keys of a ``restarts:`` block
POLICY_KEYS = ("starts", "screen", "screen_scales", "restart_on_stall", "stall_iterations",
               "stall_fraction", "restart_from", "restart_limit")
#: where a restart's screen draws from: around the best plan so far, or the initial distribution
RESTART_FROM = ("best", "initial")
#: the restart policy of the default sampling searches (``conf/optimizer/cem.yaml`` and
#: ``pi2.yaml``, where each value's reason is written; the classes default to it so that code
#: and command line run the same search)
RESTARTS = {"starts": 1, "screen": 100, "screen_scales": 5, "restart_on_stall": True,
            "stall_iterations": 10, "stall_fraction": 0.6}
#: ratio between consecutive spreads of a multi-scale screen
SCALE_RATIO = 3.0


@dataclass(frozen=True)
class RestartPolicy:
    """How a run's budget is split across starts (see the module docstring).

    Args:
        starts: planned starts (>= 1).
        screen: plans drawn around the best plan so far before each restart on stall, the
            restart's mean being the best of them (0: one draw).
        screen_scales: the screen's draws are split over this many spreads ``init_std *
            3^-j``, ``j = 0 .. screen_scales - 1``, around ``init_mean``, and the start takes the
            spread of the draw it starts from (1: the initial spread only).
        restart_on_stall: end a start that stalls (``stall_iterations`` iterations in a row
            without a new best plan, or the inner search's own convergence) and restart, while
            budget is left: a screen around the best-so-far (at the same spreads) picks the
            restart's mean and spread.
        stall_iterations: the stall test's length (>= 1; ``None``: no stall test, a start ends
            only by itself) ...
        stall_fraction: ... or this fraction of the iterations the start's budget share allows,
            whichever is longer (>= 0; 0: ``stall_iterations`` alone): a larger budget affords
            a full-spread start a longer way to a distant basin.
        restart_from: ``"best"`` (a restart's screen draws around the best plan so far, which
            is among the candidates) or ``"initial"`` (from ``N(init_mean, init_std^2)``, the
            best draw taken even when it is worse than the best so far).
        restart_limit: the most restarts (``None``: as many as the budget allows).
        prefix: the config key the values came from (for error messages).
    """

    starts: int = 1
    screen: int = 0
    screen_scales: int = 1
    restart_on_stall: bool = False
    stall_iterations: int = 5
    stall_fraction: float = 0.0
    restart_from: str = "best"
    restart_limit: int | None = None
    prefix: str = "optimizer.restarts"

    def __post_init__(self):
        p = self.prefix
        object.__setattr__(self, "starts", check_scalar(f"{p}.starts", self.starts,
                                                        integer=True, minimum=1))
        object.__setattr__(self, "screen", check_scalar(f"{p}.screen", self.screen,
                                                        integer=True, nonnegative=True))
        object.__setattr__(self, "screen_scales", check_scalar(
            f"{p}.screen_scales", self.screen_scales, integer=True, minimum=1))
        if self.stall_iterations is not None:
            object.__setattr__(self, "stall_iterations", check_scalar(
                f"{p}.stall_iterations", self.stall_iterations, integer=True, minimum=1))
        if self.restart_limit is not None:
            object.__setattr__(self, "restart_limit", check_scalar(
                f"{p}.restart_limit", self.restart_limit, integer=True, nonnegative=True))
        if self.restart_from not in RESTART_FROM:
            raise ValueError(f"{p}.restart_from: expected one of {list(RESTART_FROM)}, "
                             f"got {self.restart_from!r}")
        object.__setattr__(self, "stall_fraction", check_scalar(
            f"{p}.stall_fraction", self.stall_fraction, nonnegative=True))
        if not isinstance(self.restart_on_stall, bool):
            raise ValueError(f"{p}.restart_on_stall: expected true or false, "
                             f"got {self.restart_on_stall!r}")

    @classmethod
    def from_config(cls, block, prefix: str = "optimizer.restarts") -> RestartPolicy | None:
        """A policy from a YAML block (a mapping of :data:`POLICY_KEYS`), ``None`` for null."""
        if block is None or isinstance(block, RestartPolicy):
            return block
        try:
            items = dict(block)
        except (TypeError, ValueError):
            raise ValueError(f"{prefix}: expected a mapping of {list(POLICY_KEYS)} or null, "
                             f"got {block!r}") from None
        unknown = sorted(set(items) - set(POLICY_KEYS))
        if unknown:
            raise ValueError(f"{prefix}.{unknown[0]}: unknown key (expected one of "
                             f"{list(POLICY_KEYS)})")
        return cls(**items, prefix=prefix)

    @property
    def trivial(self) -> bool:
        """One start from ``init_mean``, no restart: the inner search alone."""
        return self.starts == 1 and self.screen == 0 and not self.restart_on_stall


class StartView:
    """The run's problem as one start sees it: its own start distribution and best-so-far.

    Everything else (``evaluate`` and its charging, ``rollouts``, ``elapsed``, ``exhausted``,
    bounds, ``symbolic``, ...) is the run's :class:`~optimizers.base.BudgetedProblem`'s.
    """

    def __init__(self, problem, mean: np.ndarray, cov: np.ndarray, cost: float):
        self.__dict__.update(_run=problem, init_mean=mean, init_cov=cov,
                             init_std=np.sqrt(np.diag(cov)), best_theta=mean.copy(),
                             best_cost=float(cost))

    def __getattr__(self, name):
        return getattr(self.__dict__["_run"], name)

    def evaluate(self, thetas, rng=None):
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        terms = self._run.evaluate(thetas, rng)
        costs = finite_costs(terms.total)
        if costs.size and costs.min() < self.best_cost:
            i = int(np.argmin(costs))
            self.__dict__.update(best_cost=float(costs[i]),
                                 best_theta=np.clip(thetas[i], np.asarray(self.lower, float),
                                                    np.asarray(self.upper, float)))
        return terms


def multistart_minimize(owner: Optimizer, search, policy: RestartPolicy, problem,
                        rng: np.random.Generator, callback=None) -> OptimizeResult:
    """Run ``search(view, rng, callback)`` (one start of ``owner``'s method, which reads
    ``owner.budget``) over the starts of ``policy`` within ``owner.budget``; the best of all.

    ``problem`` is the run's :class:`~optimizers.base.BudgetedProblem` (start plan scored).
    """
    budget = owner.budget  # what Optimizer.run granted this run
    lower, upper = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
    mean0 = np.clip(np.asarray(problem.init_mean, float), lower, upper)
    cov0 = initial_covariance(problem)
    start_rollouts, rows = problem.rollouts, []
    status, population, start, cost0 = None, None, 0, problem.best_cost
    watch = {"best": np.inf, "stalls": 0, "limit": policy.stall_iterations}

    def on_row(row: dict):
        row = dict(row, iteration=len(rows) + 1, rollouts=problem.rollouts - start_rollouts,
                   best=problem.best_cost, start=start)
        rows.append(row)
        if callback is not None:
            callback(row)
        # the stall test of a restart policy: iterations in a row without a new run-wide best
        watch["stalls"] = watch["stalls"] + 1 if problem.best_cost >= watch["best"] else 0
        watch["best"] = min(watch["best"], problem.best_cost)
        if policy.restart_on_stall and watch["limit"] is not None and \
                watch["stalls"] >= watch["limit"] and \
                problem.exhausted(len(rows)) is None:
            raise _Stalled

    def left() -> dict:
        spent = problem.rollouts - start_rollouts
        return {"max_iterations": None if budget.max_iterations is None else
                budget.max_iterations - len(rows),
                "max_rollouts": None if budget.max_rollouts is None else
                budget.max_rollouts - spent,
                "max_wall_time_s": None if budget.max_wall_time_s is None else
                budget.max_wall_time_s - problem.elapsed()}

    try:
        while True:
            planned = start < policy.starts
            if not planned and (not policy.restart_on_stall or (
                    policy.restart_limit is not None and
                    start - policy.starts >= policy.restart_limit)):
                break
            remaining, spent = left(), problem.rollouts - start_rollouts
            share = {key: None if remaining[key] is None else
                     remaining[key] / (policy.starts - start) if planned else remaining[key]
                     for key in BUDGET_KEYS}
            if any(v is not None and v <= 0 for v in share.values()):
                break
            if planned and _too_small(share, owner.rollouts_per_iteration()):
                share = remaining  # a budget too small to split: this start takes it all
            if planned:  # the plain search from the initial distribution (fresh draws)
                mean, cov, cost = mean0, cov0, cost0
            else:  # a restart: a screen around the best plan so far picks mean and spread
                n = policy.screen if policy.screen else 1
                if share["max_rollouts"] is not None:  # keep at least half the share to search
                    n = max(1, min(n, int(share["max_rollouts"] // 2)))
                if policy.restart_from == "initial":
                    mean, cov, cost = _screen(problem, rng, mean0, np.inf, cov0, n,
                                              policy.screen_scales)
                    if not np.isfinite(cost):  # no draw is feasible: the initial mean again
                        mean, cost = mean0.copy(), cost0
                else:
                    mean, cov, cost = _screen(problem, rng, problem.best_theta.copy(),
                                              problem.best_cost, cov0, n, policy.screen_scales)
            iters = len(rows)
            owner.budget = Budget(
                max_iterations=None if share["max_iterations"] is None else
                max(1, int(share["max_iterations"])),
                max_rollouts=None if share["max_rollouts"] is None else
                max(1, int(share["max_rollouts"]) - (problem.rollouts - start_rollouts - spent)),
                max_wall_time_s=None if share["max_wall_time_s"] is None else
                max(share["max_wall_time_s"], 1e-9), origin=budget.origin)
            if owner.budget.exhausted(0, 0, 0.0, owner.rollouts_per_iteration()) is not None:
                break  # too little left for one iteration of a new start
            watch["best"], watch["stalls"] = problem.best_cost, 0
            watch["limit"] = None if policy.stall_iterations is None else max(
                policy.stall_iterations,
                policy.stall_fraction * _iterations(owner.budget, owner.rollouts_per_iteration()))
            try:
                result = search(StartView(problem, mean, cov, cost), rng, on_row)
                status = result.status
                if result.population is not None:
                    population = result.population
            except _Stalled:
                status, population = "stalled", problem.last_batch
            start += 1
            if len(rows) == iters:  # the start made no iteration: nothing more can be done
                break
            if problem.exhausted(len(rows)) is not None:
                break
            if (not planned or start == policy.starts) and status in BUDGET_STATUS_KEYS:
                break  # it had all that was left: the rest is too little for an iteration
    finally:
        owner.budget = budget
    final = problem.exhausted(len(rows)) or status
    # the rows as the base stamps them are the run's history (Optimizer.run keeps it)
    return OptimizeResult(problem.best_theta, problem.best_cost,
                          problem.rollouts - start_rollouts, len(rows), problem.elapsed(),
                          pd.DataFrame(rows), final, population, info={"starts": start})


def _iterations(budget: Budget, per_iteration: int) -> float:
    """The iterations a start's budget allows (0 when only the wall time bounds it)."""
    counts = [budget.max_iterations or np.inf,
              (budget.max_rollouts or np.inf) / max(1, per_iteration)]
    n = min(counts)
    return 0.0 if not np.isfinite(n) else float(n)


def _too_small(share: dict, per_iteration: int) -> bool:
    """Whether a share allows less than one iteration (of ``per_iteration`` rollouts)."""
    return (share["max_rollouts"] is not None and share["max_rollouts"] < per_iteration + 1) \
        or (share["max_iterations"] is not None and share["max_iterations"] < 1)


class _Stalled(Exception):
    """Raised from the history callback to end a start that has stalled."""


def _screen(problem, rng, centre, centre_cost, cov0, n, scales):
    """Draw ``n`` plans around ``centre`` (already scored: ``centre_cost``) from ``N(centre,
    (3^-j)^2 cov0)`` (``j < scales``, cycling) in one batch; ``(mean, cov, cost)`` of the
    start.

    The mean is the best of the draws and the centre. The spread is the largest at which some
    draw beats the centre: a scale at which better plans exist, the largest such so that a
    lucky small step does not shrink the search below the basin's size (when none beats it,
    the smallest: the centre is a local optimum at every coarser scale)."""
    lower, upper = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
    scale = SCALE_RATIO ** -(np.arange(n) % scales)
    unit = rng.standard_normal((n, centre.size)) @ covariance_root(cov0).T
    # drawn in the problem's sampling coordinates (its chart, if any), like the searches
    u_centre = from_plan(problem, centre)[0]
    draws = to_plan(problem, np.clip(u_centre + scale[:, None] * unit, lower, upper))
    costs = finite_costs(problem.evaluate(draws, rng).total)
    better = costs < centre_cost
    cov = (scale[better].max() if better.any() else scale.min()) ** 2 * cov0
    i = int(np.argmin(costs))
    if costs[i] < centre_cost:
        return draws[i], cov, float(costs[i])
    return centre.copy(), cov, float(centre_cost)


class MultiStart(Optimizer):
    """Any optimizer, run from several starts within one budget (see the module docstring).

    Args:
        inner: the optimizer of each start (its own budget keys are replaced per start).
        starts, screen, screen_scales, restart_on_stall, stall_iterations: the
            :class:`RestartPolicy`.
        max_iterations, max_rollouts, max_wall_time_s: the run's
            :class:`~optimizers.base.Budget`, split across the starts.
    """

    def __init__(self, inner: Optimizer, starts: int = 2, screen: int = 0,
                 screen_scales: int = 1, restart_on_stall: bool = False,
                 stall_iterations: int = 5,
                 max_iterations: int | None = None, max_rollouts: int | None = None,
                 max_wall_time_s: float | None = None):
        if not isinstance(inner, Optimizer):
            raise ValueError(f"optimizer.inner: expected an optimizers.base.Optimizer, "
                             f"got {type(inner).__name__}")
        self.inner = inner
        self.policy = RestartPolicy(starts, screen, screen_scales, restart_on_stall,
                                    stall_iterations, prefix="optimizer")
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)
        self.name = f"multistart({inner.name})"
        self.converges = inner.converges

    def rollouts_per_iteration(self) -> int:
        return self.inner.rollouts_per_iteration()

    def minimize(self, problem, rng: np.random.Generator, callback=None) -> OptimizeResult:
        own = self.inner.__dict__.get("budget")
        self.inner.budget = self.budget
        try:
            return multistart_minimize(self.inner, self.inner.minimize, self.policy, problem,
                                       rng, callback)
        finally:
            self.inner.budget = own
