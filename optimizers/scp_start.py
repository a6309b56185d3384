"""One start of SCP (:mod:`activeslam.optimizers.scp`): linearise, solve the QP ladder, judge, step.

:class:`Setup` holds what every start of a run shares (the compiled symbolic model, the QP,
the scaled bounds, the tightened constraint bounds); :class:`Start` is one start's state -- the
accepted plan, its numeric cost and L1 merit, its scaled linearisation, the trust-region radius
and the quadratic model -- and its iteration, :meth:`Start.iterate`. The method, its
acceptance test and its radius rule are described in :mod:`activeslam.optimizers.scp`; the QP
and the quadratic models in :mod:`activeslam.optimizers.trust_region`.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from activeslam.optimizers.trust_region import QuadraticModel, TrustRegionSubproblem

if TYPE_CHECKING:
    from activeslam.optimizers.casadi_tools import SymbolicModel
    from activeslam.optimizers.runner import Meter


@dataclass
class Linearization:
    """The model data at one plan, in scaled coordinates (``theta = theta_k + S delta``)."""

    f_model: float  # the smoothed cost
    grad: np.ndarray  # S grad f
    jac: np.ndarray  # J S
    hess: np.ndarray | None  # S H S (hessian="exact")
    b_lo: np.ndarray  # lbg - g on the rows with a finite lower bound
    b_hi: np.ndarray  # ubg - g on the rows with a finite upper bound


@dataclass
class Step:
    """A candidate step of one iteration: its radius, scaled step, predicted reduction."""

    radius: float
    delta: np.ndarray
    predicted: float
    status: str


class Setup:
    """What the starts of one SCP run share."""

    def __init__(
        self,
        model: SymbolicModel,
        problem: Meter,
        lbg: np.ndarray,
        ubg: np.ndarray,
        penalty: float,
        solver: str,
        lin_cost: int,
    ) -> None:
        self.model, self.lbg, self.ubg, self.rho, self.lin_cost = model, lbg, ubg, penalty, lin_cost
        self.dim = model.dim
        self.lower = np.asarray(problem.lower, float)
        self.upper = np.asarray(problem.upper, float)
        std = np.asarray(problem.init_std, float)
        self.scale = np.where(std > 0, std, 1.0)
        self.rows_lo, self.rows_hi = (
            np.flatnonzero(np.isfinite(lbg)),
            np.flatnonzero(np.isfinite(ubg)),
        )
        self.qp = TrustRegionSubproblem(
            self.dim, self.rows_lo.size, self.rows_hi.size, penalty, solver
        )

    def violation(self, theta: np.ndarray) -> float:
        """L1 violation of the (tightened) symbolic constraints at ``theta``."""
        if self.model.n_constraints == 0:
            return 0.0
        g = self.model.constraint_values(theta)
        if not np.all(np.isfinite(g)):
            return np.inf
        return float(
            np.sum(np.maximum(self.lbg[self.rows_lo] - g[self.rows_lo], 0.0))
            + np.sum(np.maximum(g[self.rows_hi] - self.ubg[self.rows_hi], 0.0))
        )

    def linear_violation(self, lin: Linearization, delta: np.ndarray) -> float:
        """L1 violation of the linearised constraints at the scaled step ``delta``."""
        jd = lin.jac @ delta
        return float(
            np.sum(np.maximum(lin.b_lo - jd[self.rows_lo], 0.0))
            + np.sum(np.maximum(jd[self.rows_hi] - lin.b_hi, 0.0))
        )


class Start:
    """One start's state and iteration (see the module docstring)."""

    #: the current plan and its linearisation (``None`` until :meth:`reset` succeeds)
    theta: np.ndarray | None
    lin: Linearization | None

    def __init__(self, setup: Setup, view: Meter, model: QuadraticModel, radius: float) -> None:
        self.setup, self.view, self.model, self.radius = setup, view, model, radius
        self.theta = self.lin = None
        self.cost = self.merit = np.inf
        self.iterations = 0
        self.last_status = "not_solved"

    def exhausted(self, n: int) -> str | None:
        """The reason the runner's budget (the start's
        :class:`~activeslam.optimizers.runner.Meter`) forbids spending ``n`` more.
        """
        return self.view.exhausted(n)

    def linearize(self, theta: np.ndarray) -> Linearization | None:
        """Charged model data at ``theta`` (``None`` where anything is not finite)."""
        s = self.setup
        self.view.charge(s.lin_cost)
        lin = s.model.linearize(theta)
        hess = None
        if self.model.kind == "exact":
            hess = s.scale[:, None] * s.model.hessian(theta) * s.scale[None, :]
        if not lin.finite or (hess is not None and not np.all(np.isfinite(hess))):
            return None
        return Linearization(
            lin.cost,
            s.scale * lin.grad,
            lin.jac * s.scale[None, :],
            hess,
            s.lbg[s.rows_lo] - lin.g[s.rows_lo],
            s.ubg[s.rows_hi] - lin.g[s.rows_hi],
        )

    def reset(self, theta: np.ndarray, cost: float) -> bool:
        """Begin at ``theta`` (numeric cost ``cost``); False when its linearisation fails."""
        lin = self.linearize(theta)
        if lin is None:
            return False
        self.theta, self.cost, self.lin = theta, cost, lin
        self.merit = cost + self.setup.rho * self.setup.linear_violation(
            lin, np.zeros(self.setup.dim)
        )
        return True

    def subproblems(self, radii: list[float], statuses: Counter[str]) -> list[Step]:
        """The QP's steps at each radius of the ladder (failed solves left out)."""
        s, lin = self.setup, self.lin
        assert lin is not None and self.theta is not None, "subproblems: reset() first"
        factor = self.model.factor(lin.hess)
        viol = s.linear_violation(lin, np.zeros(s.dim))
        steps = []
        for r in radii:
            lo = np.minimum(np.maximum(-r, (s.lower - self.theta) / s.scale), 0.0)
            hi = np.maximum(np.minimum(r, (s.upper - self.theta) / s.scale), 0.0)
            delta, status = s.qp.solve(
                factor, lin.grad, lo, hi, lin.jac[s.rows_lo], lin.b_lo, lin.jac[s.rows_hi], lin.b_hi
            )
            statuses[status] += 1
            self.last_status = status
            if delta is None:
                continue
            pred = -float(lin.grad @ delta + 0.5 * np.sum((factor @ delta) ** 2))
            pred += s.rho * (viol - s.linear_violation(lin, delta))
            steps.append(Step(r, delta, pred, status))
        return steps

    def judge(
        self, steps: list[Step], costs: np.ndarray, candidates: np.ndarray
    ) -> tuple[list[float], list[float], list[float]]:
        """``(ratios, actuals, merits)`` of the evaluated candidates."""
        ratios, actuals, merits = [], [], []
        for step, cost, theta in zip(steps, costs, candidates, strict=True):
            if not np.isfinite(cost):
                merit, actual, ratio = np.inf, np.nan, -np.inf
            else:
                merit = cost + self.setup.rho * self.setup.violation(theta)
                if not np.isfinite(self.merit):
                    actual = ratio = np.inf
                else:
                    actual = self.merit - merit
                    ratio = actual / step.predicted if step.predicted > 0 else -np.inf
            ratios.append(ratio)
            actuals.append(actual)
            merits.append(merit)
        return ratios, actuals, merits

    # opt: the SCP optimizer (its step rules); imported here, scp and scp_start would loop
    def iterate(
        self, steps: list[Step], opt: Any, rng: np.random.Generator | None
    ) -> tuple[dict, str | None]:
        """Evaluate the steps in one batch, take the best acceptable one, update the radius
        and the model. Returns the history row and a stop reason (or ``None``).
        """
        s, radius, stop = self.setup, self.radius, None
        assert self.lin is not None and self.theta is not None, "iterate: reset() first"
        self.iterations += 1
        if not steps:  # every subproblem failed: a rejected step
            self.radius *= opt.shrink
            return self._row(
                radius, np.inf, False, np.nan, np.nan, np.nan, np.nan, self.last_status, 0
            ), None
        candidates = np.clip(
            self.theta + s.scale * np.array([st.delta for st in steps]), s.lower, s.upper
        )
        costs = self.view.evaluate(candidates)
        ratios, actuals, merits = self.judge(steps, costs, candidates)
        ok = [k for k in range(len(steps)) if ratios[k] >= opt.accept_ratio]
        k = (
            min(ok, key=lambda i: merits[i])
            if ok
            else min(range(len(steps)), key=lambda i: steps[i].radius)
        )  # else: the smallest
        chosen = steps[k]
        size = float(np.max(np.abs(chosen.delta), initial=0.0))
        accepted = bool(ok)
        if accepted:
            stop = self.exhausted(s.lin_cost)  # keep the plan; stop after this row
            new = None if stop is not None else self.linearize(candidates[k])
            if new is not None:
                self.model.update((candidates[k] - self.theta) / s.scale, new.grad - self.lin.grad)
                self.lin = new
            accepted = new is not None or stop is not None  # else: as if rejected
            if accepted:
                self.theta, self.cost, self.merit = candidates[k].copy(), float(costs[k]), merits[k]
        if not accepted or ratios[k] < opt.shrink_below:
            self.radius = opt.shrink * min(chosen.radius, size)
        elif ratios[k] > opt.grow_above and size >= 0.99 * chosen.radius:
            self.radius = min(opt.grow * chosen.radius, opt.max_radius)
        else:
            self.radius = chosen.radius
        return self._row(
            radius,
            float(costs[k]),
            accepted,
            ratios[k],
            chosen.predicted,
            actuals[k],
            size,
            chosen.status,
            len(steps),
        ), stop

    def _row(
        self,
        radius: float,
        candidate_cost: float,
        accepted: bool,
        ratio: float,
        predicted: float,
        actual: float,
        step: float,
        solver_status: str,
        n_candidates: int,
    ) -> dict:
        return {
            "current_cost": self.cost,
            "candidate_cost": candidate_cost,
            "radius": radius,
            "accepted": bool(accepted),
            "ratio": float(ratio),
            "predicted": float(predicted),
            "actual": float(actual),
            "step": float(step),
            "solver_status": solver_status,
            "candidates": n_candidates,
        }
