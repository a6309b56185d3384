"""Multi-start: one combinator that splits an optimizer's budget across several starts.

A local search (a sampling search that focuses, a gradient method) returns the best plan of the
basin it settles in. On the planning problems the basins differ a lot (which side of a landmark
to pass, whether to meet the other robot), and the start distribution decides which one a
single run reaches: a run that focuses early on a poor basin spends the rest of its budget
refining it, while best-of-N random draws, which never focus, see more basins. The remedy does
not depend on the method, so it lives here, once, for every optimizer, in three parts:

* :mod:`activeslam.optimizers.restart_policy` -- what to do: the planned starts, the stall test,
  the restarts (validated config);
* :mod:`activeslam.optimizers.screen` -- where a restart begins: the draws around the best plan so
  far (or the initial distribution) at several spreads;
* this module -- the run loop: each start's share of the budget (start ``i`` of ``n`` gets
  ``left / (n - i)`` of the rollouts, iterations and wall time the run was granted, less what
  was already spent, so a start that converged passes what it left on), the inner search on a
  :class:`StartView`, and the result.

The planned starts are the plain search from ``N(init_mean, C_0)`` (the problem's start
covariance, :func:`~activeslam.optimizers.base.initial_covariance`), each with its own draws: at
the full spread they are the part that explores, and find distant basins that no small step
reaches.

The result is the best plan any start evaluated: the problem the inner search sees is a view of
the run's :class:`~activeslam.optimizers.base.BudgetedProblem` (the same rollout count, budget
refusal and global best-so-far), with its own ``init_mean`` / ``init_std`` and a per-start
best-so-far, so a start's elite memory holds that start's plans, not the plans of a basin another
start found.
History rows carry the run-wide ``rollouts`` and a ``start`` column (0-based).

A start that had all the budget left (the last planned start, or a restart) and ended on a
budget ends the run: what it left is what it judged too little for one more iteration. A local
method's restarts (``restart_from: initial``) take all the budget left (``starts: 1``), so the
first start is never cut short by a split.

Use it as a combinator (``MultiStart(inner, starts=3, screen=100)``, or
``_target_: activeslam.optimizers.multistart.MultiStart`` with an ``inner:`` block), or through
the ``restarts:`` block that :class:`~activeslam.optimizers.gaussian.GaussianSearch`'s YAMLs (cem,
pi2) accept, which builds the same :class:`~activeslam.optimizers.restart_policy.RestartPolicy`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd

from activeslam.core.params import Instance, validated
from activeslam.core.types import CostTerms
from activeslam.optimizers.base import (
    BUDGET_KEYS,
    BUDGET_STATUS_KEYS,
    Budget,
    BudgetedProblem,
    Callback,
    Optimizer,
    OptimizeResult,
    Outcome,
    finite_costs,
    initial_covariance,
)
from activeslam.optimizers.restart_policy import (  # noqa: F401  (re-exported: optimizers import them here)
    POLICY_KEYS,
    RESTART_FROM,
    RESTARTS,
    RestartPolicy,
    too_small,
)
from activeslam.optimizers.screen import restart_start


class StartView:
    """The run's problem as one start sees it: its own start distribution, best-so-far and
    slice of the budget.

    Everything else (``evaluate`` and its charging, ``rollouts``, ``elapsed``, ``exhausted``,
    bounds, ``symbolic``, ...) is the run's :class:`~activeslam.optimizers.base.BudgetedProblem`'s.
    ``share`` is the :class:`~activeslam.optimizers.base.Budget` the combinator granted this start
    (the owner's ``budget`` while it runs), counted from the moment the view was made: a method
    whose own loop must stop before the run's budget refuses a batch (a gradient method that
    keeps rollouts back to score its plans, IPOPT that cannot be interrupted mid-iteration)
    asks :meth:`share_exhausted` rather than keeping its own start counters.
    """

    def __init__(self, problem, mean: np.ndarray, cov: np.ndarray, cost: float, share: Budget):
        self.__dict__.update(
            _run=problem,
            init_mean=mean,
            init_cov=cov,
            init_std=np.sqrt(np.diag(cov)),
            best_theta=mean.copy(),
            best_cost=float(cost),
            share=share,
            _begin=problem.rollouts,
            _t0=time.perf_counter(),
        )

    def share_spent(self) -> tuple[int, float]:
        """``(rollouts, seconds)`` this start has spent (its screen, charged before the view
        was made, is already taken off ``share``).
        """
        return self._run.rollouts - self._begin, time.perf_counter() - self._t0

    def share_exhausted(
        self, iterations: int, next_rollouts: int = 0, next_seconds: float = 0.0
    ) -> str | None:
        """The budget key of ``share`` that forbids this start, after ``iterations`` of its
        iterations (the method's count: only it knows when an iteration begins), to spend
        ``next_rollouts`` more rollouts and ``next_seconds`` more seconds; ``None`` if none.
        """
        rollouts, seconds = self.share_spent()
        return self.share.exhausted(iterations, rollouts, seconds + next_seconds, next_rollouts)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.__dict__["_run"], name)

    def evaluate(self, thetas: np.ndarray, rng: np.random.Generator | None = None) -> CostTerms:
        """The run's ``evaluate`` (charged to the run); also updates this start's best-so-far."""
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        terms = self._run.evaluate(thetas, rng)
        costs = finite_costs(terms.total)
        if costs.size and costs.min() < self.best_cost:
            i = int(np.argmin(costs))
            self.__dict__.update(
                best_cost=float(costs[i]),
                best_theta=np.clip(
                    thetas[i], np.asarray(self.lower, float), np.asarray(self.upper, float)
                ),
            )
        return terms


def multistart_minimize(
    owner: Optimizer,
    search: Callable[..., Outcome | OptimizeResult],
    policy: RestartPolicy,
    problem: BudgetedProblem,
    rng: np.random.Generator,
    callback: Callback | None = None,
) -> OptimizeResult:
    """Run ``search(view, rng, callback)`` (one start of ``owner``'s method, which reads
    ``owner.budget`` or, the same budget, the view's ``share``) over the starts of ``policy``
    within ``owner.budget``; the best of all.

    ``problem`` is the run's :class:`~activeslam.optimizers.base.BudgetedProblem` (start plan
    scored).
    """
    budget = owner.budget  # what Optimizer.run granted this run
    lower, upper = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
    mean0 = np.clip(np.asarray(problem.init_mean, float), lower, upper)
    cov0 = initial_covariance(problem)
    start_rollouts = problem.rollouts
    rows: list[dict[str, Any]] = []
    status, population, start, cost0 = None, None, 0, problem.best_cost
    watch: dict[str, Any] = {"best": np.inf, "stalls": 0, "limit": policy.stall_iterations}

    def on_row(row: dict[str, Any]) -> None:
        row = dict(
            row,
            iteration=len(rows) + 1,
            rollouts=problem.rollouts - start_rollouts,
            best=problem.best_cost,
            start=start,
        )
        rows.append(row)
        if callback is not None:
            callback(row)
        # the stall test of a restart policy: iterations in a row without a new run-wide best
        watch["stalls"] = watch["stalls"] + 1 if problem.best_cost >= watch["best"] else 0
        watch["best"] = min(watch["best"], problem.best_cost)
        if (
            policy.restart_on_stall
            and watch["limit"] is not None
            and watch["stalls"] >= watch["limit"]
            and problem.exhausted(len(rows)) is None
        ):
            raise _Stalled

    def left() -> dict:
        spent = problem.rollouts - start_rollouts
        return {
            "max_iterations": None
            if budget.max_iterations is None
            else budget.max_iterations - len(rows),
            "max_rollouts": None if budget.max_rollouts is None else budget.max_rollouts - spent,
            "max_wall_time_s": None
            if budget.max_wall_time_s is None
            else budget.max_wall_time_s - problem.elapsed(),
        }

    try:
        while True:
            planned = start < policy.starts
            if not planned and (
                not policy.restart_on_stall
                or (
                    policy.restart_limit is not None
                    and start - policy.starts >= policy.restart_limit
                )
            ):
                break
            remaining, spent = left(), problem.rollouts - start_rollouts
            share = {
                key: None
                if remaining[key] is None
                else remaining[key] / (policy.starts - start)
                if planned
                else remaining[key]
                for key in BUDGET_KEYS
            }
            if any(v is not None and v <= 0 for v in share.values()):
                break
            if planned and too_small(share, owner.rollouts_per_iteration()):
                share = remaining  # a budget too small to split: this start takes it all
            if planned:  # the plain search from the initial distribution (fresh draws)
                mean, cov, cost = mean0, cov0, cost0
            else:  # a restart: a screen (activeslam.optimizers.screen) picks mean and spread
                mean, cov, cost = restart_start(problem, rng, policy, share, mean0, cov0, cost0)
            iters = len(rows)
            # the screen's rollouts come out of this start's share
            owner.budget = _start_budget(
                share, problem.rollouts - start_rollouts - spent, budget.origin
            )
            if owner.budget.exhausted(0, 0, 0.0, owner.rollouts_per_iteration()) is not None:
                break  # too little left for one iteration of a new start
            watch["best"], watch["stalls"] = problem.best_cost, 0
            watch["limit"] = policy.stall_limit(owner.budget, owner.rollouts_per_iteration())
            try:
                result = search(StartView(problem, mean, cov, cost, owner.budget), rng, on_row)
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
    return OptimizeResult(
        problem.best_theta,
        problem.best_cost,
        problem.rollouts - start_rollouts,
        len(rows),
        problem.elapsed(),
        pd.DataFrame(rows),
        final,
        population,
        info={"starts": start},
    )


def _start_budget(share: dict, screened: int, origin) -> Budget:
    """The :class:`~activeslam.optimizers.base.Budget` a start runs on: its ``share`` (whole
    iterations and rollouts, at least one of each, so that a start that cannot run one iteration
    says so through its own budget test), less the ``screened`` rollouts its screen spent.
    """
    return Budget(
        max_iterations=None
        if share["max_iterations"] is None
        else max(1, int(share["max_iterations"])),
        max_rollouts=None
        if share["max_rollouts"] is None
        else max(1, int(share["max_rollouts"]) - screened),
        max_wall_time_s=None
        if share["max_wall_time_s"] is None
        else max(share["max_wall_time_s"], 1e-9),
        origin=origin,
    )


class _Stalled(Exception):
    """Raised from the history callback to end a start that has stalled."""


class MultiStart(Optimizer):
    """Any optimizer, run from several starts within one budget (see the module docstring).

    Args:
        inner: the optimizer of each start (its own budget keys are replaced per start).
        starts, screen, screen_scales, restart_on_stall, stall_iterations: the
            :class:`RestartPolicy`.
        max_iterations, max_rollouts, max_wall_time_s: the run's
            :class:`~activeslam.optimizers.base.Budget`, split across the starts.
    """

    _parameter_constraints = {
        "inner": [Instance(Optimizer, "an activeslam.optimizers.base.Optimizer")],
    }

    @validated
    def __init__(
        self,
        inner: Optimizer,
        starts: int = 2,
        screen: int = 0,
        screen_scales: int = 1,
        restart_on_stall: bool = False,
        stall_iterations: int | None = 5,
        max_iterations: int | None = None,
        max_rollouts: int | None = None,
        max_wall_time_s: float | None = None,
    ) -> None:
        self.inner = inner
        self.policy = RestartPolicy(
            starts, screen, screen_scales, restart_on_stall, stall_iterations
        )
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)
        self.name = f"multistart({inner.name})"
        self.converges = inner.converges

    def rollouts_per_iteration(self) -> int:
        """The inner method's."""
        return self.inner.rollouts_per_iteration()

    def minimize(
        self, problem: BudgetedProblem, rng: np.random.Generator, callback: Callback | None = None
    ) -> OptimizeResult:
        """The inner method's ``minimize`` run over the policy's starts, on this run's budget."""
        own = self.inner.__dict__.get("budget")
        self.inner.budget = self.budget
        try:
            return multistart_minimize(
                self.inner, self.inner.minimize, self.policy, problem, rng, callback
            )
        finally:
            self.inner.__dict__["budget"] = own  # None: an inner method without budget keys
