"""Sequential convex programming (SCP): trust-region steps from convex QP subproblems (cvxpy).

Around the current plan ``theta_k`` the method solves, in coordinates scaled by the problem's
``init_std`` (``theta = theta_k + S delta``, ``S = diag(init_std)``, so that one unit is one
sampling std of that parameter -- plan parameters mix seconds and rad/s^2)::

    minimise_delta   q_k^T delta + 1/2 delta^T B_k delta + rho (1^T s_lo + 1^T s_hi)
    subject to       -r <= delta_i <= r                            (trust region, a box)
                     lower <= theta_k + S delta <= upper           (the parameter bounds)
                     c_k + J_k S delta + s_lo >= lbg,  s_lo >= 0   (linearised constraints)
                     c_k + J_k S delta - s_hi <= ubg,  s_hi >= 0

with ``q_k = S grad f(theta_k)`` and ``c_k, J_k`` the constraint values and Jacobian from the
problem's ``symbolic(sharpness)`` form (obstacle clearances for the planning problem), compiled
by :class:`optimizers.casadi_tools.SymbolicModel`. The slacks (an exact L1 penalty, weight
``rho = constraint_penalty``) keep the QP feasible when the linearised constraints and the box
have no common point (e.g. a start inside a safety circle); with a large enough ``rho`` they
are zero whenever the hard QP is feasible. ``lbg, ubg`` are tightened by
``constraint_margin * max(1, |bound|)`` (a plan on a safety circle is discarded by the numeric
check). The QP is built once with cvxpy parameters (DPP) and
re-solved with ``solver`` (CLARABEL by default; OSQP works too).

The quadratic model ``B_k`` (``hessian=``):

* ``"bfgs"`` (default): damped BFGS (Powell's damping, Nocedal & Wright, *Numerical
  Optimization*, proc. 18.2) from the gradients at accepted plans, first scaled by
  ``y^T y / s^T y`` (their eq. 6.20). Positive definite by construction, so the QP is convex,
  and it needs no derivative beyond the gradient the linearisation computes anyway.
* ``"exact"``: the CasADi Hessian of the (smoothed) cost, projected onto the PSD cone
  (eigenvalues floored at ``1e-8 max(1, |lambda|_max)``). Newton-fast per iteration but charged
  ``m`` gradients per linearisation.
* ``"proximal"``: ``B = proximal_weight * I`` -- projected-gradient steps with a trust region.

BFGS is the default: on a quadratic it recovers the curvature the exact Hessian gives, at the
price of one gradient per linearisation instead of ``m`` (the exact Hessian is charged ``m``
gradients), and it needs no second derivatives of the problem; the proximal model zig-zags on
ill-conditioned problems (``tests/test_scp.py::test_bfgs_needs_fewer_rollouts_than_proximal``
checks the ordering; the optimizer comparison study, ``conf/study/compare_optimizers.yaml``,
measures the options on the planning scenarios).

Step acceptance: the *actual* reduction is measured with the numeric ``problem.evaluate`` -- what
every optimizer is judged by, and the only form that knows about discarded (infinite-cost)
plans, NaN costs and the exact, unsmoothed sensing range (the smoothed cost can differ from it
by a large factor at the default sharpness, see :mod:`activeslam.symbolic`: accepting on the
smoothed cost would optimise a different problem) -- against the model's *predicted* reduction
of the L1 merit ``f + rho * violation``::

    predicted = -(q^T delta + 1/2 delta^T B delta) + rho (v(0) - v_lin(delta))
    actual    = (f(theta_k) + rho v(theta_k)) - (f(theta_k + S delta) + rho v(theta_k + S delta))

(``v`` the L1 violation of the symbolic constraints, ``v_lin`` of their linearisation; both
zero without constraints). ``ratio = actual / predicted``; a non-finite candidate cost gives
``ratio = -inf``, a finite one after a non-finite current cost ``+inf``. A step is accepted when
``ratio >= accept_ratio``; the radius shrinks to ``shrink * min(r, |delta|_inf)`` when
``ratio < shrink_below`` or the step is rejected, and grows to ``min(grow * r, max_radius)`` when
``ratio > grow_above`` and the step reached the box. A failed QP (solver error, infeasible,
non-finite step) and a non-finite linearisation at an accepted plan count as rejections.
Candidates are clipped to the bounds before evaluation.

``candidates > 1`` solves the subproblem at several radii -- ``r``, from 3 candidates on also
``grow r``, then ``shrink r, shrink^2 r, ...`` -- and evaluates all steps in *one* ``evaluate``
call (a ladder of trust regions in one batch: backtracking and expansion without extra calls),
taking the acceptable candidate of lowest merit; the radius is then updated from that
candidate's radius (from the smallest one when none was accepted). A batched rollout's wall time
is dominated by the per-time-step loop, not by the number of plans
(``benchmarks/bench_rollout.py`` measures it), so evaluating the ladder in one call makes
rejections nearly free in wall time.

Starts: the first from ``init_mean`` (clipped); with ``initial_samples`` the start is screened in
the same batch against that many draws from ``N(init_mean, diag(init_std^2))`` (clipped, from
the ``rng`` argument) and the lowest cost is taken. A start stops when ``r < min_radius`` or
``predicted <= pred_tol * max(1, |f_k|)`` (status ``converged``); then each of ``restarts``
further starts is the best of ``restart_samples`` such draws (one batch).

SCP is a local method: on the planning problem the basin it ends in is set by its start, and
neither start dominates (``two_robot_obstacle``'s initial plan crosses the safety circle, and
repairing it locally can end in a loop near the starts, while elsewhere ``init_mean`` is the
better basin). Hence the YAML's default: a start from ``init_mean`` and one restart from the
best of 50 draws (the optimizer comparison study reports the resulting costs).

Budget (:class:`~optimizers.base.Budget`), in rollout-equivalents (:mod:`optimizers.casadi_tools`,
the accounting the CasADi baseline shares): each numeric evaluation 1 per plan; each
linearisation :data:`~optimizers.casadi_tools.GRADIENT_COST` (a gradient, the constant the
CasADi baseline charges too; constraint values and Jacobians come from a
pose-only rollout and are not charged); each exact Hessian ``GRADIENT_COST * m``. Symbolic work
is charged to the run (:meth:`~optimizers.base.BudgetedProblem.charge`); ``max_iterations`` counts subproblem batches.
The result is the best numerically evaluated plan (the start mean included: never worse than
the start).

History (one row per iteration, i.e. per batch of subproblems): the common columns with
``gamma`` = the current accepted plan's numeric cost after the iteration, ``elite_mean_cost`` =
the numeric cost of the iteration's chosen candidate (the smallest-radius one when none was
accepted; ``inf`` when discarded or NaN), ``feasible_fraction`` = the share of the iteration's
candidates with a finite cost, ``std_norm`` = the trust region's size in parameter units,
``radius * ||init_std||_2`` (the norm of the box's half-widths, comparable with the Gaussian
searches' ``sqrt(trace(cov))``); plus ``radius`` (in units of ``init_std``, at the start of the
iteration), ``accepted``, ``ratio``, ``predicted``, ``actual``, ``step`` (``|delta|_inf``),
``solver_status``, ``start`` (0, then one per restart) and ``candidates`` (evaluated). ``info``
(the result row's ``optimizer_*`` columns): ``accepted_steps``, ``final_radius``, ``starts``,
``hessian``, ``numeric_rollouts``, ``symbolic_rollouts`` and ``solver_<status>`` counts.

Reference: Conn, Gould & Toint, *Trust-Region Methods* (SIAM 2000), ch. 6 and 15; Mao, Szmuk &
Acikmese, "Successive convexification of non-convex optimal control problems" (2016).
"""

from __future__ import annotations

import time
import warnings
from collections import Counter

import cvxpy as cp
import numpy as np
import pandas as pd

from optimizers.base import HISTORY_COLUMNS, Budget, Optimizer, OptimizeResult, finite_costs
from optimizers.casadi_tools import GRADIENT_COST, SymbolicModel
from slambase.linalg import psd_sqrt
from slambase.validation import check_scalar

#: history columns beyond the common ones
SCP_COLUMNS = ("radius", "accepted", "ratio", "predicted", "actual", "step", "solver_status",
               "start", "candidates")
HESSIANS = ("bfgs", "exact", "proximal")
#: cvxpy solvers that take a convex QP (one of them must be installed to be chosen)
QP_SOLVERS = ("CLARABEL", "OSQP", "SCS", "PIQP", "PROXQP", "ECOS", "CVXOPT", "GUROBI", "MOSEK")


class TrustRegionSubproblem:
    """The convex QP of one SCP iteration, built once with cvxpy parameters and re-solved.

    Variables ``delta (m,)`` (scaled step) and slacks; parameters: the Hessian factor ``F``
    (``B = F^T F``), the gradient ``q (m,)``, the box ``lo <= delta <= hi`` (trust region and
    bounds together), and the linearised constraint rows ``A_lo delta + s_lo >= b_lo``,
    ``A_hi delta - s_hi <= b_hi``. The problem is DPP (parameters enter affinely), so cvxpy
    canonicalises it once and later solves only refill the numbers.

    Args:
        dim: ``m``.
        n_lower, n_upper: numbers of linearised rows with a finite lower / upper bound.
        penalty: the slacks' L1 weight ``rho``.
        solver: a cvxpy QP solver name (``"CLARABEL"``, ``"OSQP"``, ...).
    """

    def __init__(self, dim: int, n_lower: int, n_upper: int, penalty: float, solver: str):
        self.solver = solver
        self.delta = cp.Variable(dim, name="delta")
        self.factor = cp.Parameter((dim, dim), name="factor")
        self.grad = cp.Parameter(dim, name="grad")
        self.lo = cp.Parameter(dim, name="lo")
        self.hi = cp.Parameter(dim, name="hi")
        objective = 0.5 * cp.sum_squares(self.factor @ self.delta) + self.grad @ self.delta
        constraints = [self.delta >= self.lo, self.delta <= self.hi]
        self.a_lo = self.b_lo = self.a_hi = self.b_hi = None
        if n_lower:
            self.a_lo, self.b_lo = cp.Parameter((n_lower, dim)), cp.Parameter(n_lower)
            slack = cp.Variable(n_lower, nonneg=True)
            constraints.append(self.a_lo @ self.delta + slack >= self.b_lo)
            objective = objective + penalty * cp.sum(slack)
        if n_upper:
            self.a_hi, self.b_hi = cp.Parameter((n_upper, dim)), cp.Parameter(n_upper)
            slack = cp.Variable(n_upper, nonneg=True)
            constraints.append(self.a_hi @ self.delta - slack <= self.b_hi)
            objective = objective + penalty * cp.sum(slack)
        self.problem = cp.Problem(cp.Minimize(objective), constraints)

    def solve(self, factor, grad, lo, hi, a_lo=None, b_lo=None, a_hi=None, b_hi=None):
        """Solve for the step; returns ``(delta (m,) or None, status)``.

        ``delta`` is ``None`` unless the solver reports ``optimal`` / ``optimal_inaccurate``
        with a finite step; ``status`` is cvxpy's status or ``"solver_error"``.
        """
        self.factor.value, self.grad.value = factor, grad
        self.lo.value, self.hi.value = lo, hi
        if self.a_lo is not None:
            self.a_lo.value, self.b_lo.value = a_lo, b_lo
        if self.a_hi is not None:
            self.a_hi.value, self.b_hi.value = a_hi, b_hi
        try:
            with warnings.catch_warnings():  # "may be inaccurate": the status says so
                warnings.simplefilter("ignore", UserWarning)
                self.problem.solve(solver=self.solver)
        except (cp.error.SolverError, ValueError, ArithmeticError):
            return None, "solver_error"
        status = str(self.problem.status)
        delta = self.delta.value
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or delta is None or \
                not np.all(np.isfinite(delta)):
            return None, status
        return np.clip(np.asarray(delta, float), lo, hi), status


def _psd_factor(matrix: np.ndarray) -> np.ndarray:
    """``F`` with ``F^T F`` = the PSD projection of the symmetric part of ``matrix``
    (eigenvalues floored at ``1e-8 max(1, |lambda|_max)``, so the QP stays strictly convex)."""
    return psd_sqrt(matrix, method="eigh", floor=1e-8).T


def _damped_bfgs(B: np.ndarray, s: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Powell-damped BFGS update of ``B`` with step ``s`` and gradient change ``y``
    (Nocedal & Wright, proc. 18.2): stays symmetric positive definite."""
    Bs = B @ s
    sBs = float(s @ Bs)
    if not sBs > 0 or not np.isfinite(sBs):
        return B
    sy = float(s @ y)
    theta = 1.0 if sy >= 0.2 * sBs else 0.8 * sBs / (sBs - sy)
    r = theta * y + (1.0 - theta) * Bs
    B = B - np.outer(Bs, Bs) / sBs + np.outer(r, r) / float(s @ r)
    return 0.5 * (B + B.T)


class SequentialConvex(Optimizer):
    """Trust-region sequential convex programming (see the module docstring for the method).

    Args:
        max_iterations, max_rollouts, max_wall_time_s: the :class:`~optimizers.base.Budget`
            (iterations = batches of subproblems; rollouts = rollout-equivalents).
        hessian: quadratic model: ``"bfgs"`` (damped BFGS), ``"exact"`` (PSD-projected CasADi
            Hessian) or ``"proximal"`` (``proximal_weight * I``).
        initial_radius: starting trust-region half-width, in units of ``init_std`` (> 0).
        max_radius: largest half-width (>= ``initial_radius``).
        min_radius: a start has converged when the radius falls below this (> 0).
        shrink: rejected/poor steps: ``r <- shrink * min(r, |delta|_inf)`` (in (0, 1)).
        grow: good steps on the box: ``r <- min(grow * r, max_radius)`` (>= 1).
        accept_ratio: accept a step when actual / predicted reduction >= this (in [0, 1)).
        shrink_below: shrink when the ratio is below this (>= ``accept_ratio``, < 1).
        grow_above: grow when the ratio is above this (>= ``shrink_below``, < 1).
        pred_tol: converged when the predicted reduction <= ``pred_tol * max(1, |f_k|)`` (>= 0).
        proximal_weight: ``B = proximal_weight * I`` for ``hessian="proximal"`` (> 0).
        constraint_penalty: L1 weight of the linearised constraints' slacks (> 0).
        constraint_margin: constraint bounds tightened by ``constraint_margin * max(1, |bound|)``
            (>= 0), so that a step onto the linearised boundary stays feasible for the numeric
            check (the planning problem discards plans *on* the safety circle).
        solver: cvxpy QP solver, e.g. ``"CLARABEL"`` or ``"OSQP"`` (must be installed).
        candidates: subproblems per iteration, at radii ``r``, (from 3 on) ``grow r``, then
            ``shrink r, shrink^2 r, ...``, whose steps are evaluated in one batch (the batched
            rollout costs about as much wall time as one plan); the acceptable candidate with
            the lowest merit is taken (integer >= 1).
        initial_samples: screen the first start (``init_mean``) against this many draws from
            ``N(init_mean, init_std^2)`` in one batch and start from the lowest cost (>= 0).
        restarts: extra starts after a start converges (>= 0).
        restart_samples: draws screened in one batch for each restart; it starts from the
            lowest cost (>= 1; 1: a plain random restart).
        sharpness: passed to ``problem.symbolic`` (smoothing of the sensing range; ``None``:
            the problem's default; > 0 otherwise).
        symbol: CasADi symbol type for the symbolic form, ``"SX"`` or ``"MX"``.

    Raises:
        ValueError: naming ``optimizer.<key>`` for an invalid argument.
    """

    name = "scp"

    def __init__(self, max_iterations: int | None = 200, max_rollouts: int | None = None,
                 max_wall_time_s: float | None = None, hessian: str = "bfgs",
                 initial_radius: float = 1.0, max_radius: float = 10.0,
                 min_radius: float = 1e-4, shrink: float = 0.25, grow: float = 2.0,
                 accept_ratio: float = 1e-3, shrink_below: float = 0.25,
                 grow_above: float = 0.75, pred_tol: float = 1e-10,
                 proximal_weight: float = 1.0, constraint_penalty: float = 1e4,
                 constraint_margin: float = 1e-3,
                 solver: str = "CLARABEL", candidates: int = 4, initial_samples: int = 0,
                 restarts: int = 1, restart_samples: int = 50, sharpness: float | None = 100.0,
                 symbol: str = "MX"):
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)
        if hessian not in HESSIANS:
            raise ValueError(f"optimizer.hessian: expected one of {list(HESSIANS)}, "
                             f"got {hessian!r}")
        self.hessian = hessian
        self.initial_radius = check_scalar("optimizer.initial_radius", initial_radius,
                                           positive=True)
        self.max_radius = check_scalar("optimizer.max_radius", max_radius,
                                       minimum=self.initial_radius)
        self.min_radius = check_scalar("optimizer.min_radius", min_radius, positive=True)
        if self.min_radius >= self.initial_radius:
            raise ValueError(f"optimizer.min_radius: expected a value < initial_radius "
                             f"({self.initial_radius}), got {min_radius!r}")
        self.shrink = check_scalar("optimizer.shrink", shrink, open_interval=(0.0, 1.0))
        self.grow = check_scalar("optimizer.grow", grow, minimum=1.0)
        self.accept_ratio = check_scalar("optimizer.accept_ratio", accept_ratio,
                                         nonnegative=True)
        if self.accept_ratio >= 1:
            raise ValueError(f"optimizer.accept_ratio: expected a value in [0, 1), "
                             f"got {accept_ratio!r}")
        self.shrink_below = self._ratio("shrink_below", shrink_below, self.accept_ratio)
        self.grow_above = self._ratio("grow_above", grow_above, self.shrink_below)
        self.pred_tol = check_scalar("optimizer.pred_tol", pred_tol, nonnegative=True)
        self.proximal_weight = check_scalar("optimizer.proximal_weight", proximal_weight,
                                            positive=True)
        self.constraint_penalty = check_scalar("optimizer.constraint_penalty",
                                               constraint_penalty, positive=True)
        self.constraint_margin = check_scalar("optimizer.constraint_margin", constraint_margin,
                                              nonnegative=True)
        if not isinstance(solver, str) or solver.upper() not in QP_SOLVERS:
            raise ValueError(f"optimizer.solver: expected a cvxpy QP solver "
                             f"({', '.join(QP_SOLVERS)}), got {solver!r}")
        if solver.upper() not in cp.installed_solvers():
            raise ValueError(f"optimizer.solver: {solver!r} is not installed; installed: "
                             f"{cp.installed_solvers()}")
        self.solver = solver.upper()
        self.candidates = check_scalar("optimizer.candidates", candidates, integer=True,
                                       minimum=1)
        self.initial_samples = check_scalar("optimizer.initial_samples", initial_samples,
                                            integer=True, nonnegative=True)
        self.restarts = check_scalar("optimizer.restarts", restarts, integer=True,
                                     nonnegative=True)
        self.restart_samples = check_scalar("optimizer.restart_samples", restart_samples,
                                            integer=True, minimum=1)
        self.sharpness = None if sharpness is None else check_scalar(
            "optimizer.sharpness", sharpness, positive=True)
        if symbol not in ("SX", "MX"):
            raise ValueError(f"optimizer.symbol: expected 'SX' or 'MX', got {symbol!r}")
        self.symbol = symbol

    def rollouts_per_iteration(self) -> int:
        """Its first start's batch, the first linearisation and one candidate."""
        return 2 + GRADIENT_COST

    def _radii(self, radius: float) -> list[float]:
        """Trust-region radii tried in one iteration: ``r``; with ``candidates >= 3`` also a
        larger ``min(grow r, max_radius)``; then ``r shrink, r shrink^2, ...`` (at least
        ``min_radius``), ``candidates`` in all."""
        radii = [radius]
        if self.candidates >= 3 and self.grow > 1 and radius < self.max_radius:
            radii.append(min(self.grow * radius, self.max_radius))
        smaller = radius * self.shrink
        while len(radii) < self.candidates and smaller >= self.min_radius:
            radii.append(smaller)
            smaller *= self.shrink
        return radii

    @staticmethod
    def _ratio(key: str, value, minimum: float) -> float:
        value = check_scalar(f"optimizer.{key}", value, minimum=minimum)
        if value >= 1:
            raise ValueError(f"optimizer.{key}: expected a value < 1, got {value!r}")
        return value

    # ------------------------------------------------------------------ model
    def _model_factor(self, B: np.ndarray | None, hess_z: np.ndarray | None, m: int):
        if self.hessian == "proximal":
            return np.sqrt(self.proximal_weight) * np.eye(m)
        if self.hessian == "exact":
            return _psd_factor(hess_z)
        return np.linalg.cholesky(B + 1e-12 * max(1.0, float(np.trace(B)) / m) * np.eye(m)).T

    # ------------------------------------------------------------------- loop
    def minimize(self, problem, rng: np.random.Generator, callback=None) -> OptimizeResult:
        t0 = time.perf_counter()
        model = SymbolicModel(problem, self.sharpness, self.symbol)
        m, rho = model.dim, self.constraint_penalty
        lower, upper = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
        init_mean = np.clip(np.asarray(problem.init_mean, float), lower, upper)
        init_std = np.asarray(problem.init_std, float)
        scale = np.where(init_std > 0, init_std, 1.0)
        scale_norm = float(np.linalg.norm(scale))
        constrained = model.n_constraints > 0
        # bounds tightened by the margin, so a plan on the linearised boundary stays feasible
        with np.errstate(invalid="ignore"):  # (0 * inf on infinite bounds: kept infinite)
            lbg = np.where(np.isfinite(model.lbg), model.lbg + self.constraint_margin *
                           np.maximum(1.0, np.abs(model.lbg)), model.lbg)
            ubg = np.where(np.isfinite(model.ubg), model.ubg - self.constraint_margin *
                           np.maximum(1.0, np.abs(model.ubg)), model.ubg)
        rows_lo, rows_hi = np.flatnonzero(np.isfinite(lbg)), np.flatnonzero(np.isfinite(ubg))
        qp = TrustRegionSubproblem(m, rows_lo.size, rows_hi.size, rho, self.solver)
        lin_cost = model.linearization_cost(GRADIENT_COST) + \
            (model.hessian_cost(GRADIENT_COST) if self.hessian == "exact" else 0)
        per_candidate = 1  # its rollout (constraint values are not charged)
        spent = {"numeric": 0, "symbolic": 0}
        rows, path, statuses = [], [], Counter()
        iteration, n_accepted, start_index = 0, 0, 0

        def used() -> int:
            return spent["numeric"] + spent["symbolic"]

        def stop_before(n: int) -> str | None:
            return self.budget.exhausted(iteration, used(), time.perf_counter() - t0, n)

        def charge(n: int):
            spent["symbolic"] += n
            problem.charge(n)  # the BudgetedProblem of Optimizer.run

        def evaluate(thetas: np.ndarray) -> np.ndarray:
            spent["numeric"] += thetas.shape[0]
            return finite_costs(problem.evaluate(thetas, rng).total)

        def violation(theta: np.ndarray) -> float:
            if not constrained:
                return 0.0
            g = model.constraint_values(theta)
            if not np.all(np.isfinite(g)):
                return np.inf
            return float(np.sum(np.maximum(lbg[rows_lo] - g[rows_lo], 0.0)) +
                         np.sum(np.maximum(g[rows_hi] - ubg[rows_hi], 0.0)))

        def linearize(theta: np.ndarray) -> dict | None:
            """Scaled model data at ``theta`` (``None`` where anything is not finite)."""
            charge(lin_cost)
            lin = model.linearize(theta)
            hess_z = None
            if self.hessian == "exact":
                hess_z = scale[:, None] * model.hessian(theta) * scale[None, :]
            if not lin.finite or (hess_z is not None and not np.all(np.isfinite(hess_z))):
                return None
            return {"f_model": lin.cost, "grad": scale * lin.grad,
                    "jac": lin.jac * scale[None, :], "hess": hess_z,
                    "b_lo": lbg[rows_lo] - lin.g[rows_lo], "b_hi": ubg[rows_hi] - lin.g[rows_hi]}

        def linear_violation(lin: dict, delta: np.ndarray) -> float:
            """L1 violation of the linearised constraints at the scaled step ``delta``."""
            jd = lin["jac"] @ delta
            return float(np.sum(np.maximum(lin["b_lo"] - jd[rows_lo], 0.0)) +
                         np.sum(np.maximum(jd[rows_hi] - lin["b_hi"], 0.0)))

        best = {"theta": init_mean.copy(), "cost": np.inf}

        def keep_best(thetas: np.ndarray, costs: np.ndarray):
            i = int(np.argmin(costs))
            if costs[i] < best["cost"]:
                best["theta"], best["cost"] = thetas[i].copy(), float(costs[i])

        def begin(first: bool):
            """A start: the init mean (first start) or a draw from N(init_mean, init_std^2),
            screened against ``initial_samples`` more draws in one batch; then linearised.
            Returns ``(theta, cost, merit, lin)`` or a stop reason."""
            n_draws = self.initial_samples if first else self.restart_samples
            while n_draws > 0 and stop_before(int(first) + n_draws + lin_cost) is not None:
                n_draws //= 2
            draws = np.clip(init_mean + init_std * rng.standard_normal((n_draws, m)),
                            lower, upper)
            batch = np.vstack([init_mean[None], draws]) if first else draws
            if batch.shape[0] == 0:
                return "max_rollouts"
            costs = evaluate(batch)
            keep_best(batch, costs)
            i = int(np.argmin(costs))  # ties: the first (the init mean on the first start)
            theta, cost = batch[i].copy(), float(costs[i])
            path.append(theta.copy())
            reason = stop_before(lin_cost)
            if reason is not None:
                return reason
            lin = linearize(theta)
            if lin is None:
                return "gradient_not_finite"
            merit = cost + rho * linear_violation(lin, np.zeros(m))
            return theta, cost, merit, lin

        state = begin(first=True)
        status = state if isinstance(state, str) else None
        if status is None:
            theta, f_cur, merit_cur, lin = state
        radius, B, first_update = self.initial_radius, np.eye(m), True
        while status is None:
            status = stop_before(per_candidate)
            if status is not None:
                break
            # --- subproblems on the ladder of radii (see _radii)
            steps = []  # (radius, delta, predicted, solver status)
            converged = radius < self.min_radius
            if not converged:
                factor = self._model_factor(B, lin["hess"], m)
                viol_cur = linear_violation(lin, np.zeros(m))
                for r_j in self._radii(radius):
                    lo = np.minimum(np.maximum(-r_j, (lower - theta) / scale), 0.0)
                    hi = np.maximum(np.minimum(r_j, (upper - theta) / scale), 0.0)
                    delta, solver_status = qp.solve(factor, lin["grad"], lo, hi,
                                                    lin["jac"][rows_lo], lin["b_lo"],
                                                    lin["jac"][rows_hi], lin["b_hi"])
                    statuses[solver_status] += 1
                    if delta is None:
                        continue
                    pred = -float(lin["grad"] @ delta + 0.5 * np.sum((factor @ delta) ** 2))
                    pred += rho * (viol_cur - linear_violation(lin, delta))
                    steps.append((r_j, delta, pred, solver_status))
                if steps and steps[0][0] == radius and \
                        steps[0][2] <= self.pred_tol * max(1.0, abs(lin["f_model"])):
                    converged = True
            if converged:  # this start is done: restart if allowed, else stop
                if start_index < self.restarts and stop_before(1 + lin_cost) is None:
                    start_index += 1
                    state = begin(first=False)
                    if isinstance(state, str):
                        status = state if state != "gradient_not_finite" else "converged"
                        break
                    theta, f_cur, merit_cur, lin = state
                    radius, B, first_update = self.initial_radius, np.eye(m), True
                    continue
                status = "converged"
                break
            while len(steps) > 1 and stop_before(len(steps) * per_candidate) is not None:
                steps.pop()  # what the budget allows (at least one: checked above)
            iteration += 1
            row_radius = radius
            if not steps:  # every subproblem failed: a rejected step
                radius *= self.shrink
                rows.append(self._row(iteration, f_cur, best["cost"], np.inf, row_radius,
                                      scale_norm, used(), 0.0, t0, False, np.nan, np.nan,
                                      np.nan, np.nan, solver_status, start_index, 0))
                if callback is not None:
                    callback(rows[-1])
                continue
            # --- evaluate every candidate in one batch; keep the best acceptable one
            candidates = np.clip(theta + scale * np.array([s[1] for s in steps]), lower, upper)
            costs = evaluate(candidates)
            keep_best(candidates, costs)
            ratios, actuals, merits = [], [], []
            for k, (_, _, pred, _) in enumerate(steps):
                if not np.isfinite(costs[k]):
                    merit, actual, ratio = np.inf, np.nan, -np.inf
                else:
                    merit = costs[k] + rho * violation(candidates[k])
                    if not np.isfinite(merit_cur):
                        actual = ratio = np.inf
                    else:
                        actual = merit_cur - merit
                        ratio = actual / pred if pred > 0 else -np.inf
                ratios.append(ratio)
                actuals.append(actual)
                merits.append(merit)
            ok = [k for k in range(len(steps)) if ratios[k] >= self.accept_ratio]
            k = min(ok, key=lambda i: merits[i]) if ok else \
                min(range(len(steps)), key=lambda i: steps[i][0])  # else: the smallest
            r_k, delta_k, pred_k, status_k = steps[k]
            step = float(np.max(np.abs(delta_k), initial=0.0))
            accepted = bool(ok)
            if accepted:
                new_lin = None
                if stop_before(lin_cost) is not None:  # keep the plan; stop after this row
                    status = stop_before(lin_cost)
                else:
                    new_lin = linearize(candidates[k])
                if new_lin is not None:
                    if self.hessian == "bfgs":
                        s_z, y_z = (candidates[k] - theta) / scale, new_lin["grad"] - lin["grad"]
                        if first_update and float(s_z @ y_z) > 0:
                            B = float(y_z @ y_z) / float(s_z @ y_z) * np.eye(m)
                            first_update = False
                        B = _damped_bfgs(B, s_z, y_z)
                    lin = new_lin
                accepted = new_lin is not None or status is not None
                if accepted:  # (not: no finite linearisation there -- as if rejected)
                    theta, f_cur, merit_cur = candidates[k].copy(), float(costs[k]), merits[k]
                    n_accepted += 1
                    path.append(theta.copy())
            if not accepted or ratios[k] < self.shrink_below:
                radius = self.shrink * min(r_k, step)
            elif ratios[k] > self.grow_above and step >= 0.99 * r_k:
                radius = min(self.grow * r_k, self.max_radius)
            else:
                radius = r_k
            rows.append(self._row(iteration, f_cur, best["cost"], float(costs[k]), row_radius,
                                  scale_norm, used(), float(np.isfinite(costs).mean()), t0,
                                  accepted, ratios[k], pred_k, actuals[k], step, status_k,
                                  start_index, len(steps)))
            if callback is not None:
                callback(rows[-1])

        history = pd.DataFrame(rows, columns=list(HISTORY_COLUMNS) + list(SCP_COLUMNS))
        info = {"accepted_steps": n_accepted, "final_radius": float(radius),
                "starts": start_index + 1, "hessian": self.hessian,
                "numeric_rollouts": spent["numeric"], "symbolic_rollouts": spent["symbolic"]}
        info.update({f"solver_{k}": int(v) for k, v in sorted(statuses.items())})
        return OptimizeResult(best["theta"], best["cost"], used(), iteration,
                              time.perf_counter() - t0, history, status, np.array(path), info)

    @staticmethod
    def _row(iteration, gamma, best, candidate_cost, radius, scale_norm, rollouts, feasible,
             t0, accepted, ratio, predicted, actual, step, solver_status, start, n_candidates):
        return {"iteration": iteration, "gamma": gamma, "best": best,
                "elite_mean_cost": candidate_cost, "std_norm": radius * scale_norm,
                "rollouts": rollouts, "feasible_fraction": feasible,
                "wall_time_s": time.perf_counter() - t0, "radius": radius,
                "accepted": bool(accepted), "ratio": float(ratio), "predicted": float(predicted),
                "actual": float(actual), "step": float(step), "solver_status": solver_status,
                "start": start, "candidates": n_candidates}
