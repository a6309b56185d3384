"""One SCP start (:mod:`activeslam.optimizers.scp`): linearise, solve the QP ladder, judge, step."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from activeslam.optimizers.trust_region import QuadraticModel, TrustRegionSubproblem

if TYPE_CHECKING:
    from activeslam.optimizers.casadi_tools import SymbolicModel
    from activeslam.optimizers.runner import Meter

#: SCP's history columns beyond the common ones (and the runner's ``start``)
SCP_COLUMNS = tuple(
    "current_cost candidate_cost radius accepted ratio predicted actual step solver_status "
    "candidates".split()
)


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
    """What the starts of one SCP run share: ``bounds``, the tightened ``(lbg, ubg)``; ``opt``,
    the SCP optimizer (``constraint_penalty``, ``solver``); ``lin_cost``, a linearisation's price.
    """

    def __init__(
        self, model: SymbolicModel, problem: Meter, bounds: tuple, opt: Any, lin_cost: int
    ) -> None:
        (lbg, ubg), penalty = bounds, opt.constraint_penalty
        self.model, self.lbg, self.ubg, self.rho, self.lin_cost = model, lbg, ubg, penalty, lin_cost
        self.dim = model.dim
        self.lower, self.upper = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
        std = np.asarray(problem.init_std, float)
        self.scale = np.where(std > 0, std, 1.0)
        self.rows_lo = np.flatnonzero(np.isfinite(lbg))
        self.rows_hi = np.flatnonzero(np.isfinite(ubg))
        n_lo, n_hi = self.rows_lo.size, self.rows_hi.size
        self.qp = TrustRegionSubproblem(self.dim, n_lo, n_hi, penalty, opt.solver)

    def violation(self, theta: np.ndarray) -> float:
        """L1 violation of the (tightened) symbolic constraints at ``theta``."""
        if self.model.n_constraints == 0:
            return 0.0
        g, lo, hi = self.model.constraint_values(theta), self.rows_lo, self.rows_hi
        if not np.all(np.isfinite(g)):
            return np.inf
        return _excess(self.lbg[lo] - g[lo], g[hi] - self.ubg[hi])

    def linear_violation(self, lin: Linearization, delta: np.ndarray) -> float:
        """L1 violation of the linearised constraints at the scaled step ``delta``."""
        jd = lin.jac @ delta
        return _excess(lin.b_lo - jd[self.rows_lo], jd[self.rows_hi] - lin.b_hi)


class Start:
    """One start's state and iteration (see the module docstring)."""

    def __init__(self, setup: Setup, view: Meter, model: QuadraticModel, radius: float) -> None:
        self.setup, self.view, self.model, self.radius = setup, view, model, radius
        self.theta: np.ndarray | None = None  # the current plan (set by reset)
        self.lin: Linearization | None = None  # its linearisation
        self.cost = self.merit = np.inf
        self.last_status = "not_solved"

    def linearize(self, theta: np.ndarray) -> Linearization | None:
        """Charged model data at ``theta`` (``None`` where anything is not finite)."""
        s, lo, hi = self.setup, self.setup.rows_lo, self.setup.rows_hi
        self.view.charge(s.lin_cost)
        lin = s.model.linearize(theta)
        hess = None
        if self.model.kind == "exact":
            hess = s.scale[:, None] * s.model.hessian(theta) * s.scale[None, :]
        if not lin.finite or (hess is not None and not np.all(np.isfinite(hess))):
            return None
        b_lo, b_hi = s.lbg[lo] - lin.g[lo], s.ubg[hi] - lin.g[hi]
        return Linearization(
            lin.cost, s.scale * lin.grad, lin.jac * s.scale[None, :], hess, b_lo, b_hi
        )

    def reset(self, theta: np.ndarray, cost: float) -> bool:
        """Begin at ``theta`` (numeric cost ``cost``); False when its linearisation fails."""
        lin = self.linearize(theta)
        if lin is None:
            return False
        self.theta, self.cost, self.lin = theta, cost, lin
        zero = np.zeros(self.setup.dim)
        self.merit = cost + self.setup.rho * self.setup.linear_violation(lin, zero)
        return True

    def subproblems(self, radii: list[float], statuses: Counter[str]) -> list[Step]:
        """The QP's steps at each radius of the ladder (failed solves left out)."""
        s, lin = self.setup, self.lin
        assert lin is not None and self.theta is not None, "subproblems: reset() first"
        factor = self.model.factor(lin.hess)
        viol = s.linear_violation(lin, np.zeros(s.dim))
        rows, steps = (lin.jac[s.rows_lo], lin.b_lo, lin.jac[s.rows_hi], lin.b_hi), []
        for r in radii:
            lo = np.minimum(np.maximum(-r, (s.lower - self.theta) / s.scale), 0.0)
            hi = np.maximum(np.minimum(r, (s.upper - self.theta) / s.scale), 0.0)
            delta, status = s.qp.solve(factor, lin.grad, lo, hi, *rows)
            statuses[status] += 1
            self.last_status = status
            if delta is None:
                continue
            pred = -float(lin.grad @ delta + 0.5 * np.sum((factor @ delta) ** 2))
            pred += s.rho * (viol - s.linear_violation(lin, delta))
            steps.append(Step(r, delta, pred, status))
        return steps

    def judge(self, steps: list[Step], costs: np.ndarray, candidates: np.ndarray) -> tuple:
        """``(ratios, actuals, merits)`` of the evaluated candidates."""
        rows = []
        for step, cost, theta in zip(steps, costs, candidates, strict=True):
            merit, actual, ratio = np.inf, np.nan, -np.inf
            if np.isfinite(cost):
                merit = cost + self.setup.rho * self.setup.violation(theta)
                actual = ratio = np.inf
                if np.isfinite(self.merit):
                    actual = self.merit - merit
                    ratio = actual / step.predicted if step.predicted > 0 else -np.inf
            rows.append((ratio, actual, merit))
        return tuple(list(column) for column in zip(*rows, strict=True))

    # opt: the SCP optimizer (its step rules); imported here, scp and scp_start would loop
    def iterate(self, steps: list[Step], opt: Any) -> tuple[dict, str | None]:
        """Score the steps in one batch and step; the history row and a stop reason or ``None``."""
        s, radius, stop = self.setup, self.radius, None
        assert self.lin is not None and self.theta is not None, "iterate: reset() first"
        if not steps:  # every subproblem failed: a rejected step
            self.radius *= opt.shrink
            failed = (np.inf, False, np.nan, np.nan, np.nan, np.nan)
            return self._row(radius, failed, self.last_status, 0), None
        deltas = np.array([st.delta for st in steps])
        candidates = np.clip(self.theta + s.scale * deltas, s.lower, s.upper)
        costs = self.view.evaluate(candidates)
        ratios, actuals, merits = self.judge(steps, costs, candidates)
        ok = [k for k in range(len(steps)) if ratios[k] >= opt.accept_ratio]
        # the acceptable candidate of lowest merit, else the smallest radius's
        k = min(ok, key=lambda i: merits[i]) if ok else int(np.argmin([st.radius for st in steps]))
        chosen = steps[k]
        size = float(np.max(np.abs(chosen.delta), initial=0.0))
        accepted = bool(ok)
        if accepted:
            stop = self.view.exhausted(s.lin_cost)  # keep the plan; stop after this row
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
        row = (float(costs[k]), accepted, ratios[k], chosen.predicted, actuals[k], size)
        return self._row(radius, row, chosen.status, len(steps)), stop

    def _row(self, radius: float, candidate: tuple, status: str, n: int) -> dict[str, Any]:
        """A row of :data:`SCP_COLUMNS`; ``candidate``: ``(cost, accepted, ratio, ..., step)``."""
        cost, accepted, *floats = candidate
        values = (self.cost, cost, radius, bool(accepted), *map(float, floats), status, n)
        return dict(zip(SCP_COLUMNS, values, strict=True))


def _excess(below: np.ndarray, above: np.ndarray) -> float:
    """``sum max(below, 0) + sum max(above, 0)``: an L1 violation."""
    return float(np.sum(np.maximum(below, 0.0)) + np.sum(np.maximum(above, 0.0)))
