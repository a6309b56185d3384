"""Sequential convex programming (SCP): trust-region steps from convex QP subproblems.

Each iteration linearises the problem's ``symbolic(sharpness)`` form at the current plan
``theta_k`` (:class:`~activeslam.optimizers.casadi_tools.SymbolicModel`) and solves the
trust-region QP of :mod:`activeslam.optimizers.trust_region` at a ladder of radii (``r``, from 3
candidates on also ``grow r``, then ``shrink r, shrink^2 r, ...``), all candidates scored in one
``problem.evaluate`` call. A step is judged on the L1 merit ``f + rho v`` (``v`` the violation
of the tightened constraints, ``v_lin`` of their linearisation)::

    predicted = -(q^T delta + 1/2 delta^T B delta) + rho (v(0) - v_lin(delta))
    actual    = (f(theta_k) + rho v(theta_k)) - (f(theta_k + S delta) + rho v(theta_k + S delta))

with ``f`` the numeric cost. ``ratio = actual / predicted`` (a non-finite candidate ``-inf``, a
finite one after a non-finite current cost ``+inf``); the acceptable candidate of lowest merit
is taken when ``ratio >= accept_ratio``; the radius shrinks to ``shrink * min(r, |delta|_inf)``
when ``ratio < shrink_below`` or nothing is accepted, and grows to ``min(grow r, max_radius)``
when ``ratio > grow_above`` and the step reached the box (Conn, Gould & Toint, *Trust-Region
Methods*, 2000, ch. 6). A start has converged when ``r < min_radius`` or the predicted reduction
is at most ``pred_tol * max(1, |f_k|)``; restarts are the runner's (``restart_from: initial``).
History columns: ``docs/results.md``; why these choices: ``docs/decisions.md``.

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


class SequentialConvex:
    """Trust-region sequential convex programming (the module docstring).

    Every argument comes from ``conf/optimizer/scp.yaml``; none has a default here.

    Args:
        max_iterations, max_rollouts, max_wall_time_s: the budget (iterations: QP batches).
        hessian: the quadratic model, one of :data:`~activeslam.optimizers.trust_region.HESSIANS`.
        initial_radius, max_radius, min_radius: trust-region half-widths in units of
            ``init_std`` (``0 < min_radius < initial_radius <= max_radius``).
        shrink, grow: radius factors (``0 < shrink < 1 <= grow``).
        accept_ratio, shrink_below, grow_above: ratio thresholds
            (``0 <= accept_ratio <= shrink_below <= grow_above < 1``).
        pred_tol: converged when the predicted reduction <= ``pred_tol * max(1, |f_k|)``.
        proximal_weight: ``B = proximal_weight * I`` for ``hessian="proximal"`` (> 0).
        constraint_penalty: ``rho``, the L1 weight of the linearised constraints' slacks (> 0).
        constraint_margin: relative tightening of the constraint bounds (>= 0).
        solver: an installed cvxpy QP solver, e.g. ``"CLARABEL"`` or ``"OSQP"``.
        candidates: subproblems per iteration (the ladder of radii, >= 1).
        initial_samples: draws around each start it is screened against first (>= 0).
        restarts: further starts after one ends (>= 0; ``None``: until the budget is spent).
        restart_samples: draws screened for each restart, the best taken (>= 1).
        stall_tol, stall_patience: a start ends (``stalled``, and the runner restarts) when its
            cost fell by no more than ``stall_tol`` (relative) over the last ``stall_patience``
            iterations (``stall_tol`` 0: only when it did not fall at all).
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
        "stall_tol": [Real(0)],
        "stall_patience": [Integer(1)],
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
        stall_tol: float,
        stall_patience: int,
        sharpness: float | None,
        symbol: str,
    ) -> None:
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)
        # the relations between arguments, which a per-argument table cannot state
        _order("max_radius", max_radius, ">=", "initial_radius", initial_radius)
        _order("min_radius", min_radius, "<", "initial_radius", initial_radius)
        _order("shrink_below", shrink_below, ">=", "accept_ratio", accept_ratio)
        _order("grow_above", grow_above, ">=", "shrink_below", shrink_below)
        self.hessian, self.pred_tol, self.proximal_weight = hessian, pred_tol, proximal_weight
        self.initial_radius, self.min_radius = initial_radius, min_radius
        self.max_radius = max_radius
        self.shrink, self.grow = shrink, grow
        self.accept_ratio, self.shrink_below = accept_ratio, shrink_below
        self.grow_above = grow_above
        self.constraint_penalty, self.constraint_margin = constraint_penalty, constraint_margin
        self.solver = check_solver(solver)
        self.candidates, self.sharpness, self.symbol = candidates, sharpness, symbol
        self.initial_samples, self.restart_samples = initial_samples, restart_samples
        self.stall_tol, self.stall_patience = stall_tol, stall_patience
        self.restarts = RestartPolicy.local(screen=restart_samples, limit=restarts)
        self._run: tuple[Setup, _Tally] | None = None

    def descend(self, meter: Meter, rng: np.random.Generator) -> dict[str, Any]:
        """One start; the first start of a run compiles the symbolic model and the QP."""
        if meter.index == 0 or self._run is None:
            model = SymbolicModel(meter.problem, self.sharpness, self.symbol)
            bounds = tighten_bounds(model.lbg, model.ubg, self.constraint_margin)
            lin_cost = model.linearization_cost(GRADIENT_COST)
            if self.hessian == "exact":
                lin_cost += model.hessian_cost(GRADIENT_COST)
            setup = Setup(model, meter, bounds, self, lin_cost)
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
        start, trail = begun, [begun.cost]
        while True:
            if (reason := view.exhausted(1)) is not None:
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
            while len(steps) > 1 and view.exhausted(len(steps)) is not None:
                steps.pop()  # what the budget allows (at least one: checked above)
            row, stop = start.iterate(steps, self)
            tally.radius = start.radius
            if row["accepted"]:
                tally.accepted += 1
                tally.path.append(start.theta.copy())
            view.record(row)
            if stop is not None:
                return stop
            trail.append(start.cost)
            if len(trail) > self.stall_patience:
                old = trail[-1 - self.stall_patience]
                if np.isfinite(old) and old - start.cost <= self.stall_tol * abs(old):
                    return "stalled"

    def _begin(self, setup: Setup, tally: _Tally, view, rng):
        """A start at ``view.start_plan`` (already scored), screened against
        ``initial_samples`` draws around it; then linearised. A :class:`Start` or a reason.
        """
        model = QuadraticModel(self.hessian, setup.dim, self.proximal_weight)
        start = Start(setup, view, model, self.initial_radius)
        theta = np.clip(view.start_plan, setup.lower, setup.upper)
        cost = float(view.start_cost)
        n = self.initial_samples
        while n > 0 and view.exhausted(n + setup.lin_cost) is not None:
            n //= 2
        if n:
            draws = np.clip(view.draws(n, rng), setup.lower, setup.upper)
            costs = view.evaluate(draws)
            i = int(np.argmin(costs))
            if costs[i] < cost:  # ties: the start itself
                theta, cost = draws[i].copy(), float(costs[i])
        tally.path.append(theta.copy())
        if (reason := view.exhausted(setup.lin_cost)) is not None:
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


def _order(name: str, value: float, relation: str, other: str, bound: float) -> None:
    """``ParameterError`` naming ``name`` unless ``value >= bound`` (or ``<``) of ``other``."""
    if not (value >= bound if relation == ">=" else value < bound):
        raise ParameterError(name, f"a number {relation} {other} ({bound:g})", value)
