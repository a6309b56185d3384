"""The planning problem every optimizer sees: plans ``theta (K, m)`` in, costs ``(K,)`` out.

``PlanningProblem`` ties a :class:`~activeslam.model.scenario.Scenario` (robots, landmarks, plan
space), an :class:`~activeslam.estimators.base.Estimator` and a cost together. Optimizers only
rely on the small protocol below (``dim``, ``lower``, ``upper``, ``init_mean``, ``init_std``,
``evaluate``), so test functions (quadratic, Rosenbrock) can stand in for it.

``evaluate`` counts every plan it rolls out in ``rollouts`` so that budgets are enforced and
reported in the same unit for every optimizer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np

from activeslam.core.types import Belief
from activeslam.estimators.base import Estimator
from activeslam.model.scenario import Scenario
from activeslam.planning.costs import (
    REQUIRED_TERMS,
    CostProtocol,
    CostTerms,
    GoalUncertaintyControl,
)
from activeslam.planning.space import SearchSpace
from activeslam.planning.symbolic import SymbolicCore, SymbolicPlan, build_symbolic
from activeslam.rollout.simulate import RolloutBatch, check_backend, check_device, simulate


@dataclass
class PlanningProblem:
    """Plans for ``scenario``, scored by ``cost`` on rollouts with ``estimator`` running along.

    Args:
        scenario: validated scenario.
        estimator: the filter run along every rollout.
        cost: a cost (the protocol of :class:`activeslam.planning.costs.Cost`:
            ``cost(batch, scenario) -> CostTerms``); feasibility is applied here, by
            :meth:`score`, identically for every cost.
        rollout_noise: simulate process and measurement noise in the planning rollouts (each
            sampled plan gets its own noise draw); ``False`` (default) plans on the
            deterministic belief rollout with maximum-likelihood measurements, which makes
            plan costs comparable across optimizers (gradient methods included).
        chunk_size: evaluate at most this many plans at once (bounds memory).
        backend: rollout backend, ``"auto"`` (default: the compiled kernel where one exists for
            the estimator, see :func:`activeslam.rollout.simulate.simulate`), ``"numpy"`` (force the
            reference path), ``"numba"`` (require the kernel) or ``"torch"`` (the reference
            code on torch tensors, on ``device``).
        device: where ``backend="torch"`` computes, ``"cpu"`` (default) or ``"cuda"``
            (:func:`activeslam.rollout.simulate.check_device`: a CUDA device without CUDA is an
            error).
        initial_belief: ``None`` (default): rollouts start at the scenario's initial state
            with its prior covariance. Else a belief ``mean (1, n)``, ``cov (1, n, n)`` the
            rollouts start from instead (a replan from the filter's current estimate,
            :mod:`activeslam.planning.closed_loop`).
        start_plan: ``None`` (default): the samplers start around the scenario's mean plan.
            Else a plan ``(m,)`` the search space is centred at (its origin), so that every
            optimizer starts there: a warm start.
        first_step: the step of the sensor's clock the rollouts begin at (default 0).
    """

    scenario: Scenario
    estimator: Estimator
    cost: CostProtocol
    rollout_noise: bool = False
    chunk_size: int = 256
    backend: str = "auto"
    device: str = "cpu"
    initial_belief: Belief | None = None
    start_plan: np.ndarray | None = None
    first_step: int = 0

    def __post_init__(self) -> None:
        # refused here, when the run is built, not at its first rollout
        check_backend(self.scenario.system, self.estimator, self.backend)
        self.device = check_device(self.backend, self.device)
        self.controls_map = self.scenario.controls_map()
        self.lower, self.upper = self.scenario.plan_bounds()
        self.init_mean, self.init_std = self.scenario.initial_distribution()
        if self.start_plan is not None:
            start = np.asarray(self.start_plan, dtype=float)
            if start.shape != self.init_mean.shape:
                raise ValueError(
                    f"start_plan: expected shape {self.init_mean.shape}, got {start.shape}"
                )
            self.init_mean = np.clip(start, self.lower, self.upper)
        # the samplers' start distribution N(init_mean, init_cov), shaped by the kinematics
        # (Scenario.initial_covariance); init_std stays the per-parameter scale (the units in
        # which gradient methods and the trust region measure a step)
        centre = None if self.start_plan is None else self.init_mean  # a warm start's plan
        self.init_cov = self.scenario.initial_covariance(centre)
        # ... drawn in end-point coordinates (activeslam/model/chart.py; None: the plan coordinates)
        self.chart = self.scenario.endpoint_chart(centre)
        # the standardized space every optimizer searches (activeslam/planning/space.py)
        self.space = SearchSpace.of(
            self.init_mean,
            self.init_cov,
            self.lower,
            self.upper,
            self.chart,
            self.controls_map.sequences(),
        )
        self.rollouts = 0

    @property
    def dim(self) -> int:
        """Plan dimension ``m``."""
        return self.controls_map.dim

    def clip(self, thetas: np.ndarray) -> np.ndarray:
        """Project plans onto the bounds (what :meth:`evaluate` does before a rollout)."""
        return np.clip(thetas, self.lower, self.upper)

    def symbolic(
        self,
        sharpness: float | None = None,
        *,
        time_sharpness: float | None = None,
        constraint_stride: int = 1,
        sensing: str = "sigmoid",
    ) -> SymbolicPlan:
        """The smoothed CasADi form of this problem for gradient methods (not counted here).

        Returns a :class:`~activeslam.planning.symbolic.SymbolicPlan`: ``cost(theta)`` (a CasADi
        scalar for an MX/SX/numeric ``theta (m, 1)``), ``constraints(theta)`` (obstacle
        clearances, a list of ``(expr, lower, upper)``), and ready ``cost_function``,
        ``cost_gradient_function``, ``constraint_function`` (+ ``lbg``, ``ubg``). ``sharpness``
        (1/m, ``None``: :data:`~activeslam.planning.symbolic.DEFAULT_SHARPNESS`) smooths the
        sensing range, ``time_sharpness`` (1/s, ``None``: ``sharpness * min V``) the segment
        boundaries; ``constraint_stride`` checks the clearance every that many steps; ``sensing``
        (``"sigmoid"`` or ``"smoothstep"``) the sensing-range weight. The sharpness-independent
        part (:class:`~activeslam.planning.symbolic.SymbolicCore`) is built once per problem and
        reused.
        """
        # SymbolicCore refuses, naming the cost, one without a symbolic form
        # (activeslam.planning.symbolic.check_symbolic_support)
        cost = cast(GoalUncertaintyControl, self.cost)
        cache = self.__dict__.setdefault("_symbolic_cores", {})
        key = (id(self.scenario), id(self.cost), repr(self.cost), int(constraint_stride), sensing)
        if key not in cache:
            cache[key] = SymbolicCore(
                self.scenario,
                cost,
                constraint_stride,
                sensing=sensing,
                estimator=self.estimator,
            )
        return build_symbolic(self.scenario, cost, sharpness, time_sharpness, core=cache[key])

    def simulate(
        self,
        thetas: np.ndarray,
        rng: np.random.Generator | None,
        record: bool = False,
        truth_noise_scale: float = 1.0,
    ) -> RolloutBatch:
        """Roll out plans ``thetas (K, m)`` (not counted in the budget); ``truth_noise_scale``:
        :func:`~activeslam.rollout.simulate.simulate`'s (the evaluation's model mismatch).
        """
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        sc, start = self.scenario, self.initial_belief
        x0 = sc.true_initial_state() if start is None else start.mean[0]
        prior_cov = sc.prior_cov() if start is None else start.cov[0]
        return simulate(
            sc.system,
            self.estimator,
            x0,
            prior_cov,
            self.controls_map.controls(thetas),
            rng,
            sc.obstacle_list,
            record,
            # torch keeps no recording (a handful of plans, for figures): the
            # reference records it; the kernel records by itself
            backend="numpy" if record and self.backend == "torch" else self.backend,
            device="cpu" if record else self.device,
            first_step=self.first_step,
            truth_noise_scale=truth_noise_scale,
        )

    def score(self, batch: RolloutBatch, margin: float | None = None) -> CostTerms:
        """The cost of a batch of rollouts, with feasibility applied.

        Calls ``cost(batch, scenario)``, checks what it returned (a :class:`CostTerms` with
        ``total (K,)`` and the terms :data:`~activeslam.planning.costs.REQUIRED_TERMS`, else a
        ``ValueError`` naming ``cost``), then marks a rollout that came within ``radius +
        margin`` of an obstacle infeasible (``margin``: the scenario's planning
        ``safety_margin``; the final evaluation passes 0, the paper's safety circle itself) and
        sets the total of every infeasible rollout, and every NaN total, to ``+inf``.
        """
        terms = self.cost(batch, self.scenario)
        name = type(self.cost).__name__
        if not isinstance(terms, CostTerms):
            raise ValueError(
                f"cost: {name} returned a {type(terms).__name__}, expected a "  # noqa: TRY004
                "CostTerms"
            )
        K = batch.K
        total = np.asarray(terms.total, dtype=float)
        if total.shape != (K,):
            raise ValueError(f"cost: {name} returned total of shape {total.shape}, expected ({K},)")
        missing = [t for t in REQUIRED_TERMS if t not in terms.terms]
        if missing:
            raise ValueError(
                f"cost: {name} returned no {', '.join(missing)} term(s); every cost "
                f"reports {', '.join(REQUIRED_TERMS)}"
            )
        for key, value in terms.terms.items():
            if np.shape(value) != (K,):
                raise ValueError(
                    f"cost: {name} term {key!r} has shape {np.shape(value)}, expected ({K},)"
                )
        margin = self.scenario.safety_margin if margin is None else float(margin)
        feasible = np.asarray(terms.feasible, bool) & (batch.min_clearance > margin)
        total = np.where(feasible & ~np.isnan(total), total, np.inf)
        return CostTerms(total, dict(terms.terms), feasible)

    def evaluate(self, thetas: np.ndarray, rng: np.random.Generator | None = None) -> CostTerms:
        """Costs of plans ``thetas (K, m)``: :class:`CostTerms` with ``total (K,)``.

        ``rng`` feeds the rollout noise when ``rollout_noise`` is on (ignored otherwise).
        Plans are projected onto the bounds before the rollout (optimizers are expected to stay
        inside the box); a plan with a non-finite entry costs ``+inf``.
        """
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        if thetas.shape[1] != self.dim:
            raise ValueError(f"thetas: expected shape (K, {self.dim}), got {thetas.shape}")
        if self.rollout_noise and rng is None:
            raise ValueError("rng: rollout_noise is on, so evaluate needs a Generator")
        noise = rng if self.rollout_noise else None
        out = []
        for start in range(0, thetas.shape[0], self.chunk_size):
            chunk = thetas[start : start + self.chunk_size]
            finite = np.all(np.isfinite(chunk), axis=1)
            safe = np.where(finite[:, None], self.clip(chunk), self.init_mean)
            terms = self.score(self.simulate(safe, noise))
            total = np.where(finite, terms.total, np.inf)
            out.append(CostTerms(total, terms.terms, terms.feasible & finite))
        self.rollouts += thetas.shape[0]
        return CostTerms(
            np.concatenate([c.total for c in out]),
            {k: np.concatenate([c.terms[k] for c in out]) for k in out[0].terms},
            np.concatenate([c.feasible for c in out]),
        )
