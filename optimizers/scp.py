"""Sequential convex programming (SCP): trust-region steps from convex QP subproblems.

Each iteration linearises the problem's ``symbolic(sharpness)`` form at the current plan
``theta_k`` (cost, gradient, constraint values and Jacobian, compiled by
:class:`activeslam.optimizers.casadi_tools.SymbolicModel`) and solves the trust-region QP of
:mod:`activeslam.optimizers.trust_region` (a quadratic model of the cost, the constraints
linearised with L1 slacks of weight ``rho = constraint_penalty``, the trust region and the bounds
as one box).
The constraint bounds are tightened by ``constraint_margin * max(1, |bound|)``, so a plan on a
linearised boundary stays feasible for the numeric check (which discards plans *on* a safety
circle).

Step acceptance: the *actual* reduction is measured with the numeric ``problem.evaluate`` --
what every optimizer is judged by, and the only form that knows about discarded
(infinite-cost) plans, NaN costs and the exact, unsmoothed sensing range (accepting on the
smoothed cost would optimise a different problem) -- against the model's *predicted*
reduction of the L1 merit ``f + rho * violation``::

    predicted = -(q^T delta + 1/2 delta^T B delta) + rho (v(0) - v_lin(delta))
    actual    = (f(theta_k) + rho v(theta_k)) - (f(theta_k + S delta) + rho v(theta_k + S delta))

(``v`` the L1 violation of the symbolic constraints, ``v_lin`` of their linearisation).
``ratio = actual / predicted``; a non-finite candidate cost gives ``-inf``, a finite one after
a non-finite current cost ``+inf``. A step is accepted when ``ratio >= accept_ratio``; the
radius shrinks to ``shrink * min(r, |delta|_inf)`` when ``ratio < shrink_below`` or the step is
rejected, and grows to ``min(grow * r, max_radius)`` when ``ratio > grow_above`` and the step
reached the box (Conn, Gould & Toint, *Trust-Region Methods*, SIAM 2000, ch. 6). A failed QP
and a non-finite linearisation at an accepted plan count as rejections.

A ladder of radii (``candidates > 1``): the QP is solved at ``r``, from 3 candidates on also at
``grow r``, then at ``shrink r, shrink^2 r, ...``, and all steps are evaluated in *one*
``evaluate`` call, the acceptable candidate of lowest merit taken (backtracking and expansion
without extra calls: a batched rollout's wall time is dominated by its per-time-step loop,
``benchmarks/bench_rollout.py``); the radius is then updated from that candidate's.

Starts: a start has converged when ``r < min_radius`` or the predicted reduction is at most
``pred_tol * max(1, |f_k|)``. SCP is local: the basin it ends in is set by its start, so the
run goes on with ``restarts`` further starts through the runner's restarts (``restart_from:
initial``): each begins at the best of ``restart_samples`` draws from the start distribution
(``N(0, I)`` in the standardized space) and has all the budget left. With ``initial_samples`` a
start is first screened against that many draws from the start distribution around it (one
batch).

Budget (rollout-equivalents, :mod:`activeslam.optimizers.budget`, charged to the runner's
meter): each plan evaluated 1; each linearisation
:data:`~activeslam.optimizers.budget.GRADIENT_COST` (the constant casadi and torch_adam are
charged too); each exact Hessian ``GRADIENT_COST * m``; ``max_iterations``
counts batches of subproblems. History columns beyond the common ones: ``current_cost`` (the
accepted plan's numeric cost after the iteration), ``candidate_cost`` (the chosen candidate's;
the smallest radius's when none was accepted), ``radius`` (at the start of the iteration, units
of ``init_std``), ``accepted``, ``ratio``, ``predicted``, ``actual``, ``step`` (``|delta|_inf``),
``solver_status``, ``candidates`` (evaluated) and ``start``.

Reference: Mao, Szmuk & Acikmese, "Successive convexification of non-convex optimal control
problems" (2016).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from activeslam.core.params import Integer, Options, ParameterError, Real, validated
from activeslam.optimizers.budget import GRADIENT_COST, Budget
from activeslam.optimizers.casadi_tools import SymbolicModel, tighten_bounds
from activeslam.optimizers.restart_policy import RestartPolicy
from activeslam.optimizers.runner import Meter
from activeslam.optimizers.scp_start import Setup, Start
from activeslam.optimizers.trust_region import HESSIANS, QuadraticModel, check_solver

#: history columns beyond the common ones (and the runner's ``start``)
SCP_COLUMNS = (
    "current_cost",
    "candidate_cost",
    "radius",
    "accepted",
    "ratio",
    "predicted",
    "actual",
    "step",
    "solver_status",
    "candidates",
)


class SequentialConvex:
    """Trust-region sequential convex programming (see the module docstring for the method).

    Every argument comes from ``conf/optimizer/scp.yaml`` (each value's meaning is written there,
    the history of the paper-silent ones in ``docs/decisions.md``); none has a default here, so
    the YAML is their only source.

    Args:
        max_iterations, max_rollouts, max_wall_time_s: the
            :class:`~activeslam.optimizers.base.Budget`.
        hessian: the quadratic model, one of :data:`~activeslam.optimizers.trust_region.HESSIANS`.
        initial_radius, max_radius, min_radius: trust-region half-widths in units of
            ``init_std`` (``0 < min_radius < initial_radius <= max_radius``).
        shrink, grow: radius factors (``0 < shrink < 1 <= grow``).
        accept_ratio, shrink_below, grow_above: ratio thresholds
            (``0 <= accept_ratio <= shrink_below <= grow_above < 1``).
        pred_tol: converged when the predicted reduction <= ``pred_tol * max(1, |f_k|)``.
        proximal_weight: ``B = proximal_weight * I`` for ``hessian="proximal"`` (> 0).
        constraint_penalty: L1 weight of the linearised constraints' slacks (> 0).
        constraint_margin: relative tightening of the constraint bounds (>= 0).
        solver: an installed cvxpy QP solver, e.g. ``"CLARABEL"`` or ``"OSQP"``.
        candidates: subproblems per iteration (the ladder of radii, >= 1).
        initial_samples: draws each start is screened against (>= 0).
        restarts: further starts after one ends (>= 0; ``None``: until the budget is spent).
        restart_samples: draws screened for each restart, the best taken (>= 1).
        sharpness: smoothing passed to ``problem.symbolic`` (``None``: the problem's default).
        symbol: CasADi symbol type, ``"SX"`` or ``"MX"``.

    Raises:
        ValueError: naming ``optimizer.<key>`` for an invalid argument.
    """

    name = "scp"
    converges = True

    _parameter_constraints = {
        "hessian": [Options(HESSIANS)],
        "initial_radius": [Real(0, closed="neither")],
        "max_radius": [Real(0, closed="neither")],
        "min_radius": [Real(0, closed="neither")],
        "shrink": [Real(0, 1, closed="neither")],
        "grow": [Real(1)],
        "accept_ratio": [Real(0, 1, closed="left")],
        "shrink_below": [Real(0, 1, closed="left")],
        "grow_above": [Real(0, 1, closed="left")],
        "pred_tol": [Real(0)],
        "proximal_weight": [Real(0, closed="neither")],
        "constraint_penalty": [Real(0, closed="neither")],
        "constraint_margin": [Real(0)],
        "candidates": [Integer(1)],
        "initial_samples": [Integer(0)],
        "restarts": [Integer(0), None],
        "restart_samples": [Integer(1)],
        "sharpness": [Real(0, closed="neither"), None],
        "symbol": [Options(("SX", "MX"))],
    }

    @validated
    def __init__(
        self,
        *,
        max_iterations: int | None,
        max_rollouts: int | None,
        max_wall_time_s: float | None,
        hessian: str,
        initial_radius: float,
        max_radius: float,
        min_radius: float,
        shrink: float,
        grow: float,
        accept_ratio: float,
        shrink_below: float,
        grow_above: float,
        pred_tol: float,
        proximal_weight: float,
        constraint_penalty: float,
        constraint_margin: float,
        solver: str,
        candidates: int,
        initial_samples: int,
        restarts: int | None,
        restart_samples: int,
        sharpness: float | None,
        symbol: str,
    ) -> None:
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)
        self.hessian = hessian
        # the relations between arguments, which a per-argument table cannot state
        _at_least("max_radius", max_radius, "initial_radius", initial_radius)
        _below("min_radius", min_radius, "initial_radius", initial_radius)
        _at_least("shrink_below", shrink_below, "accept_ratio", accept_ratio)
        _at_least("grow_above", grow_above, "shrink_below", shrink_below)
        self.initial_radius, self.max_radius, self.min_radius = (
            initial_radius,
            max_radius,
            min_radius,
        )
        self.shrink, self.grow = shrink, grow
        self.accept_ratio, self.shrink_below, self.grow_above = (
            accept_ratio,
            shrink_below,
            grow_above,
        )
        self.pred_tol = pred_tol
        self.proximal_weight = proximal_weight
        self.constraint_penalty = constraint_penalty
        self.constraint_margin = constraint_margin
        self.solver = check_solver(solver)
        self.candidates = candidates
        self.initial_samples = initial_samples
        self.restart_samples = restart_samples
        self.sharpness = sharpness
        self.symbol = symbol
        # the runner's restarts: each start has all that is left
        self.restarts = RestartPolicy(
            starts=1,
            screen=restart_samples,
            restart_on_stall=restarts != 0,
            stall_iterations=None,
            restart_from="initial",
            restart_limit=restarts,
        )
        self._run: tuple[Setup, _Tally] | None = None

    def descend(self, meter: Meter, rng: np.random.Generator) -> dict[str, Any]:
        """One start; the first start of a run compiles the symbolic model and the QP."""
        if meter.index == 0 or self._run is None:
            model = SymbolicModel(meter.problem, self.sharpness, self.symbol)
            lbg, ubg = tighten_bounds(model.lbg, model.ubg, self.constraint_margin)
            setup = Setup(
                model,
                meter,
                lbg,
                ubg,
                self.constraint_penalty,
                self.solver,
                model.linearization_cost(GRADIENT_COST)
                + (model.hessian_cost(GRADIENT_COST) if self.hessian == "exact" else 0),
            )
            self._run = (setup, _Tally())
        setup, tally = self._run
        status = self._search(setup, tally, meter, rng)
        info = {
            "status": status,
            "accepted_steps": tally.accepted,
            "final_radius": float(tally.radius),
            "hessian": self.hessian,
            "symbolic_rollouts": meter.charged,
            "numeric_rollouts": meter.rollouts - meter.charged,
            "population": np.array(tally.path) if tally.path else None,
        }
        return info | {f"solver_{k}": int(v) for k, v in sorted(tally.statuses.items())}

    # ------------------------------------------------------------- one start
    def _search(self, setup: Setup, tally: _Tally, view: Meter, rng) -> str:
        """One start from ``view.start_plan``; why it ended."""
        begun = self._begin(setup, tally, view, rng)
        if isinstance(begun, str):
            return begun
        start = begun
        while True:
            reason = start.exhausted(1)
            if reason is not None:
                return reason
            steps = None
            if start.radius >= self.min_radius:
                steps = start.subproblems(self._radii(start.radius), tally.statuses)
                if (
                    steps
                    and steps[0].radius == start.radius
                    and steps[0].predicted <= self.pred_tol * max(1.0, abs(start.lin.f_model))
                ):
                    steps = None
            if steps is None:
                return "converged"
            while len(steps) > 1 and start.exhausted(len(steps)) is not None:
                steps.pop()  # what the budget allows (at least one: checked above)
            row, stop = start.iterate(steps, self, rng)
            tally.radius = start.radius
            if row["accepted"]:
                tally.accepted += 1
                tally.path.append(start.theta.copy())
            view.record(row)
            if stop is not None:
                return stop

    def _begin(self, setup: Setup, tally: _Tally, view, rng):
        """A start at ``view.start_plan`` (already scored), screened against
        ``initial_samples`` draws around it; then linearised. A :class:`Start` or a reason.
        """
        start = Start(
            setup,
            view,
            QuadraticModel(self.hessian, setup.dim, self.proximal_weight),
            self.initial_radius,
        )
        theta, cost = (
            np.clip(view.start_plan, setup.lower, setup.upper),
            float(view.start_cost),
        )
        n = self.initial_samples
        while n > 0 and start.exhausted(n + setup.lin_cost) is not None:
            n //= 2
        if n:
            draws = np.clip(view.draws(n, rng), setup.lower, setup.upper)
            costs = view.evaluate(draws)
            i = int(np.argmin(costs))
            if costs[i] < cost:  # ties: the start itself
                theta, cost = draws[i].copy(), float(costs[i])
        tally.path.append(theta.copy())
        reason = start.exhausted(setup.lin_cost)
        if reason is not None:
            return reason
        if not start.reset(theta, cost):
            return "gradient_not_finite"
        return start

    def _radii(self, radius: float) -> list[float]:
        """The ladder: ``r``; with ``candidates >= 3`` also ``min(grow r, max_radius)``; then
        ``r shrink, r shrink^2, ...`` (at least ``min_radius``), ``candidates`` in all.
        """
        radii = [radius]
        if self.candidates >= 3 and self.grow > 1 and radius < self.max_radius:
            radii.append(min(self.grow * radius, self.max_radius))
        smaller = radius * self.shrink
        while len(radii) < self.candidates and smaller >= self.min_radius:
            radii.append(smaller)
            smaller *= self.shrink
        return radii


@dataclass
class _Tally:
    """SCP's own counts over a run's starts (for ``result.info`` and the figures)."""

    accepted: int = 0
    radius: float = np.nan
    statuses: Counter = field(default_factory=Counter)
    path: list = field(default_factory=list)  # the starts and the accepted plans


def _at_least(name: str, value: float, other: str, bound: float) -> None:
    """``ParameterError`` naming ``name`` unless ``value >= bound`` (the argument ``other``)."""
    if not value >= bound:
        raise ParameterError(name, f"a number >= {other} ({bound:g})", value)


def _below(name: str, value: float, other: str, bound: float) -> None:
    """``ParameterError`` naming ``name`` unless ``value < bound`` (the argument ``other``)."""
    if not value < bound:
        raise ParameterError(name, f"a number < {other} ({bound:g})", value)
