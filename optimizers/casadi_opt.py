"""Gradient baseline: IPOPT on the problem's smoothed CasADi form, multi-start, numpy-scored.

The problem's ``symbolic(sharpness)`` form (:mod:`activeslam.symbolic` for the planning problem,
:meth:`optimizers.problems.FunctionProblem.symbolic` for the test functions) gives a smooth
cost ``f(theta)`` and inequality constraints ``lbg <= g(theta) <= ubg`` (the obstacle
clearances). Each start solves::

    minimise_z   f(theta(z))    s.t.   lower <= theta(z) <= upper,   lbg' <= g(theta(z)) <= ubg'

with IPOPT (interior point, L-BFGS Hessian approximation, monotone barrier update: the adaptive
update lets the obstacle constraints' barrier collapse early), in coordinates scaled by the
sampling std, ``theta(z) = init_mean + init_std * z`` (plan parameters mix seconds and
rad/s^2), with ``bound_relax_factor = 0`` so that every point IPOPT evaluates lies inside the
box, and with the finite constraint bounds tightened by ``constraint_margin * max(1, |bound|)``
so that a plan on the constraint boundary is still strictly feasible for the numpy check. The
clearances are constrained every ``constraint_stride`` steps (where ``problem.symbolic`` takes
that argument).

Starts: the first is ``init_mean`` (clipped to the bounds); each of the ``restarts`` further ones
is a draw from the same initial distribution the sampling methods use,
``N(init_mean, diag(init_std^2))`` clipped to the bounds, drawn from the ``rng`` argument (so a
seed fixes them). With a list of sharpness values a start is solved at each in turn (a
continuation: coarse smoothing first, each stage warm-started from the plan the previous one
handed on: its feasible iterate with the lowest smoothed objective). A stage ends at IPOPT's
own tests, at ``max_iter``, or when stalled (``stall_tol``, ``stall_patience``).

Scoring: the smoothed model is not the exact one (partial sightings just beyond the sensing
range lower its trace), so its optimum is not trusted blindly: the numpy ``problem.evaluate``
-- the cost every optimizer is judged by, exact sensing range, plans entering a safety circle
``+inf`` -- scores the start mean first, then per start, in one batch, up to
``score_iterates`` plans: the one the last stage handed on and iterates spread evenly along the
start's path. The best score is returned: never worse than the start mean, never a NaN/inf.

Budget, in rollout-equivalents (what ``problem.rollouts`` and ``result.rollouts`` count):

* each numeric ``problem.evaluate`` of K plans: K (counted by the problem);
* each symbolic cost evaluation at a new point: 1;
* each symbolic gradient (the cost and its reverse-mode gradient in one call):
  :data:`optimizers.casadi_tools.GRADIENT_COST` (5, the one constant SCP charges too; no key
  changes it, so "equal budget" means the same for both; its measurement is stated
  there); the obstacle clearances' value and Jacobian (a pose-only rollout, no covariance) are
  not charged separately (as in SCP).

The objective and its gradient run inside IPOPT through CasADi ``Callback`` s that charge every
evaluation to the run's count as it happens (via
:meth:`optimizers.base.BudgetedProblem.charge`; points already evaluated are served from a
small cache, uncharged). CasADi swallows exceptions raised inside IPOPT callbacks (it reports a
failed evaluation and carries on), so the ledger never relies on one: it checks the budget
first. The iteration callback stops IPOPT (``User_Requested_Stop``) once the budget left could
not pay for one more iteration at the dearest pace seen so far (the most rollout-equivalents,
and seconds, that any one iteration has taken, line search included), keeping the start's
scoring batch in reserve. As a last resort, an evaluation that would still exceed
``max_rollouts`` or come after ``max_wall_time_s`` (a line search longer than any before) is
refused: NaN, uncharged, which makes IPOPT back off and the callback stop it; CasADi then warns
"NaN detected", which the pace rule keeps out of ordinary runs. ``max_iterations`` caps the IPOPT
iterations summed over all starts, ``max_iter`` those of one stage. So
``result.rollouts <= max_rollouts``.

History: one row per IPOPT iteration (iteration 0 of a stage, its start point, is not a row):
``gamma`` the smoothed objective at the iterate, ``elite_mean_cost`` the lowest smoothed
objective of the stage's feasible iterates so far (``inf`` before the first), ``best`` the best
numpy score known so far (the start mean and the finished starts), ``std_norm`` the length of
the last step in theta units, ``feasible_fraction`` the share of the constraint rows the
iterate satisfies (1 without constraints), plus ``start``, ``stage``, ``sharpness`` (NaN: the
problem's default), ``ipopt_iter`` and ``max_violation``. ``info`` (the result row's
``optimizer_*`` columns): starts solved, best start (-1: the start mean), IPOPT's statuses
per stage, iterations, evaluation counts, the numpy scores per start, the build time.

Reference: Waechter & Biegler, "On the implementation of an interior-point filter line-search
algorithm for large-scale nonlinear programming", Math. Prog. 106 (2006); CasADi (Andersson et
al., Math. Prog. Comp. 11, 2019).
"""

from __future__ import annotations

import inspect
import time

import casadi as ca
import numpy as np
import pandas as pd

from optimizers.base import HISTORY_COLUMNS, Budget, Optimizer, OptimizeResult, finite_costs
from optimizers.casadi_tools import GRADIENT_COST, stack_constraints
from slambase.validation import check_scalar

#: history columns beyond the common ones
EXTRA_COLUMNS = ("start", "stage", "sharpness", "ipopt_iter", "max_violation")

#: the status of a stage stopped by the stall rule (``stall_tol``, ``stall_patience``)
STALLED = "Stalled"
#: stage statuses that count as solved
SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level", STALLED)


def _functions(sym, m: int):
    """``(cost, cost_and_gradient, constraints, lbg, ubg)`` of a symbolic form.

    Uses the form's ready ``cost_function`` / ``cost_gradient_function`` /
    ``constraint_function`` where it has them (the planning problem's), else builds them from
    ``cost(theta)`` and ``constraints(theta)`` on an MX symbol.
    """
    theta = ca.MX.sym("theta", m)
    f_fn = getattr(sym, "cost_function", None)
    fg_fn = getattr(sym, "cost_gradient_function", None)
    if f_fn is None or fg_fn is None:
        f = sym.cost(theta)
        if not isinstance(f, (ca.MX, ca.SX)) or f.numel() != 1:
            raise ValueError("problem.symbolic: cost(theta) must be a scalar CasADi expression")
        f_fn = ca.Function("cost", [theta], [f])
        fg_fn = ca.Function("cost_gradient", [theta], [f, ca.gradient(f, theta)])
    g_fn = getattr(sym, "constraint_function", None)
    if g_fn is not None:
        return f_fn, fg_fn, g_fn, np.asarray(sym.lbg, float), np.asarray(sym.ubg, float)
    g, lbg, ubg = stack_constraints(sym, theta)
    return f_fn, fg_fn, ca.Function("constraints", [theta], [g]), lbg, ubg


def _accepts(fn, name: str) -> bool:
    """Whether callable ``fn`` takes a keyword argument ``name``."""
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False
    return name in params or any(p.kind is p.VAR_KEYWORD for p in params.values())


class _Ledger:
    """Counts and caches the symbolic evaluations of one problem; refuses what the budget
    cannot pay for."""

    def __init__(self, optimizer, problem, start_rollouts: int, t0: float):
        self.opt, self.problem, self.start, self.t0 = optimizer, problem, start_rollouts, t0
        self.reserve = 0  # rollouts kept back for scoring the current start's plan
        self.n_cost = self.n_grad = self.n_refused = 0
        self.refused = False
        self.fns = None
        self._cache: list = []  # [(key, f, grad or None)], most recent last

    def spent(self) -> int:
        return self.problem.rollouts - self.start

    def affordable(self, k: int) -> bool:
        budget = self.opt.budget
        if budget.max_wall_time_s is not None and \
                time.perf_counter() - self.t0 >= budget.max_wall_time_s:
            return False
        return budget.max_rollouts is None or \
            self.spent() + k + self.reserve <= budget.max_rollouts

    def _charge(self, k: int):
        self.problem.charge(k)  # the BudgetedProblem of Optimizer.run

    def _lookup(self, key):
        for entry in self._cache:
            if entry[0] == key:
                return entry
        return None

    def _store(self, key, f, grad):
        self._cache = [e for e in self._cache if e[0] != key][-7:] + [(key, f, grad)]

    def value(self, theta: np.ndarray) -> float:
        key = theta.tobytes()
        hit = self._lookup(key)
        if hit is not None:
            return hit[1]
        if not self.affordable(1):
            self.refused = True
            self.n_refused += 1
            return float("nan")
        self._charge(1)
        self.n_cost += 1
        f = float(self.fns[0](theta))
        self._store(key, f, None)
        return f

    def gradient(self, theta: np.ndarray) -> np.ndarray:
        key = theta.tobytes()
        hit = self._lookup(key)
        if hit is not None and hit[2] is not None:
            return hit[2]
        cost = GRADIENT_COST
        if not self.affordable(cost):
            self.refused = True
            self.n_refused += 1
            return np.full(theta.shape, np.nan)
        self._charge(cost)
        self.n_grad += 1
        f, grad = self.fns[1](theta)
        grad = np.asarray(grad, float).ravel()
        self._store(key, float(f), grad)
        return grad


class _Objective(ca.Callback):
    """``z -> f(theta(z))`` evaluated (and charged) by the ledger; its Jacobian likewise."""

    def __init__(self, name, ledger, scale, shift, lower, upper):
        ca.Callback.__init__(self)
        self.ledger, self.scale, self.shift = ledger, scale, shift
        self.lower, self.upper = lower, upper
        self.m = scale.size
        self._jac = None
        self.construct(name, {})

    def theta(self, z) -> np.ndarray:
        return np.clip(self.shift + self.scale * np.asarray(z, float).ravel(),
                       self.lower, self.upper)

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.m, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(1, 1)

    def eval(self, arg):
        return [self.ledger.value(self.theta(arg[0]))]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = _ObjectiveGradient(name, self)
        return self._jac


class _ObjectiveGradient(ca.Callback):
    """``(z, f) -> df/dz (1, m)`` for :class:`_Objective`."""

    def __init__(self, name, objective):
        ca.Callback.__init__(self)
        self.objective = objective
        self.construct(name, {})

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.objective.m, 1) if i == 0 else ca.Sparsity.dense(1, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(1, self.objective.m)

    def eval(self, arg):
        obj = self.objective
        grad = obj.ledger.gradient(obj.theta(arg[0]))
        return [ca.DM(grad * obj.scale).T]


class _Iterations(ca.Callback):
    """IPOPT's iteration callback: records each iterate, stops IPOPT when told to."""

    def __init__(self, name, nx, ng, on_iterate):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.on_iterate = nx, ng, on_iterate
        self.construct(name, {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "stop"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        names = [ca.nlpsol_out(i) for i in range(ca.nlpsol_n_out())]
        values = dict(zip(names, arg, strict=True))
        stop = self.on_iterate(np.asarray(values["x"], float).ravel(), float(values["f"]),
                               np.asarray(values["g"], float).ravel())
        return [1 if stop else 0]


class CasadiGradient(Optimizer):
    """IPOPT (L-BFGS) on the problem's smoothed CasADi form, multi-start, numpy-scored.

    Args:
        restarts: starts after the first (the init mean), drawn from the initial distribution.
        sharpness: smoothing passed to ``problem.symbolic`` (``None``: the problem's default);
            a list solves each start at each value in turn (continuation).
        max_iter: IPOPT iterations per stage of one start.
        max_iterations, max_rollouts, max_wall_time_s: the :class:`~optimizers.base.Budget`
            (iterations: IPOPT iterations over all starts; rollouts: rollout-equivalents).
        tol: IPOPT's convergence tolerance (``tol``; ``acceptable_tol`` is 100x).
        constraint_margin: relative tightening of the finite constraint bounds (>= 0).
        lbfgs_memory: L-BFGS history length (IPOPT's ``limited_memory_max_history``).
        stall_tol, stall_patience: a stage stops (status ``Stalled``, counted as solved) when
            the smoothed objective stayed within a relative band of ``stall_tol`` over the last
            ``stall_patience`` iterations, all feasible (0: IPOPT's own tests only). (A
            best-so-far rule would stop too early with constraints: IPOPT's barrier first
            pushes feasible iterates away from the constraints, raising the objective.)
        constraint_stride: obstacle clearances are constrained every this many steps (and at
            the last), passed to ``problem.symbolic`` where it takes it (fewer constraints make
            a weaker barrier, which IPOPT crosses more easily; a violation between the checked
            steps is still caught by the numpy scoring).
        score_iterates: plans of each start scored by ``problem.evaluate`` (in one batch): the
            final one and iterates spread over the start's path (>= 1).
        ipopt_options: further IPOPT options by name (e.g. ``{mu_strategy: adaptive}``); they
            override the ones set here.
    """

    name = "casadi"

    def __init__(self, restarts: int = 2, sharpness=None, max_iter: int = 100,
                 max_iterations: int | None = 300, max_rollouts: int | None = None,
                 max_wall_time_s: float | None = None, tol: float = 1e-6,
                 constraint_margin: float = 1e-3,
                 lbfgs_memory: int = 10, score_iterates: int = 10,
                 stall_tol: float = 1e-4, stall_patience: int = 10, constraint_stride: int = 10,
                 ipopt_options: dict | None = None):
        self.restarts = check_scalar("optimizer.restarts", restarts, integer=True, minimum=0)
        if sharpness is None or isinstance(sharpness, (int, float)):
            stages = [sharpness]
        else:
            stages = list(sharpness)
            if not stages:
                raise ValueError("optimizer.sharpness: expected a number, null or a non-empty "
                                 "list of numbers")
        self.sharpness = [None if s is None else check_scalar("optimizer.sharpness", s,
                                                              positive=True) for s in stages]
        self.max_iter = check_scalar("optimizer.max_iter", max_iter, integer=True, minimum=1)
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)
        self.tol = check_scalar("optimizer.tol", tol, positive=True)
        self.constraint_margin = check_scalar("optimizer.constraint_margin", constraint_margin,
                                              nonnegative=True)
        self.lbfgs_memory = check_scalar("optimizer.lbfgs_memory", lbfgs_memory, integer=True,
                                         minimum=1)
        self.constraint_stride = check_scalar("optimizer.constraint_stride", constraint_stride,
                                              integer=True, minimum=1)
        self.stall_tol = check_scalar("optimizer.stall_tol", stall_tol, nonnegative=True)
        self.stall_patience = check_scalar("optimizer.stall_patience", stall_patience,
                                           integer=True, minimum=1)
        self.score_iterates = check_scalar("optimizer.score_iterates", score_iterates,
                                           integer=True, minimum=1)
        if ipopt_options is not None and not isinstance(ipopt_options, dict):
            raise ValueError(f"optimizer.ipopt_options: expected a mapping of IPOPT options, "
                             f"got {ipopt_options!r}")
        self.ipopt_options = dict(ipopt_options or {})

    # ------------------------------------------------------------------ pieces
    def rollouts_per_iteration(self) -> int:
        """A start's first cost and gradient, and one plan to score."""
        return 2 + GRADIENT_COST

    def _ipopt_options(self, max_iter: int, callback) -> dict:
        return {
            "ipopt.hessian_approximation": "limited-memory",
            "ipopt.mu_strategy": "monotone",
            "ipopt.limited_memory_max_history": self.lbfgs_memory,
            "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
            "ipopt.bound_relax_factor": 0.0, "ipopt.honor_original_bounds": "yes",
            "ipopt.tol": self.tol, "ipopt.acceptable_tol": 100 * self.tol,
            "ipopt.max_iter": int(max_iter), "iteration_callback": callback,
            "error_on_fail": False,
        } | {f"ipopt.{k}": v for k, v in self.ipopt_options.items()}

    def _stage(self, problem, sharpness):
        """Build one stage's symbolic Functions (``problem.symbolic``)."""
        if not callable(getattr(problem, "symbolic", None)):
            # ValueError, as for every unusable config combination (the app reports those)
            raise ValueError(f"problem: {type(problem).__name__} has no symbolic() "  # noqa: TRY004
                             "form, which the casadi optimizer needs")
        kwargs = {}
        if self.constraint_stride != 1 and _accepts(problem.symbolic, "constraint_stride"):
            kwargs["constraint_stride"] = self.constraint_stride
        sym = problem.symbolic(sharpness, **kwargs) if sharpness is not None or kwargs \
            else problem.symbolic()
        return _functions(sym, int(problem.dim))

    # -------------------------------------------------------------- the loop
    def minimize(self, problem, rng: np.random.Generator, callback=None) -> OptimizeResult:
        t0 = time.perf_counter()
        lower, upper = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
        mean = np.clip(np.asarray(problem.init_mean, float), lower, upper)
        scale = np.asarray(problem.init_std, float).copy()
        scale = np.where(scale > 0, scale, np.maximum(upper - lower, 1.0))
        m = mean.size
        start_rollouts = problem.rollouts
        ledger = _Ledger(self, problem, start_rollouts, t0)

        # the start mean is scored by Optimizer.run before this hook
        best_cost, best_theta, best_start = problem.best_cost, problem.best_theta.copy(), -1
        starts = [mean] + [np.clip(mean + scale * rng.standard_normal(m), lower, upper)
                           for _ in range(self.restarts)]

        t_build = time.perf_counter()
        stages = [self._stage(problem, s) for s in self.sharpness]
        build_s = time.perf_counter() - t_build

        rows: list = []
        statuses, ipopt_iters, candidate_costs, start_status = [], [], [], []
        stop_reason = None
        iterations = 0
        state: dict = {}
        pace = {"rollouts": 0, "seconds": 0.0}  # the most one IPOPT iteration has cost

        def on_iterate(z, f, g):
            nonlocal iterations
            theta = np.clip(mean + scale * z, lower, upper)
            lbg, ubg = state["lbg"], state["ubg"]
            viol = np.maximum(np.maximum(lbg - g, g - ubg), 0.0) if g.size else np.zeros(0)
            max_viol = float(viol.max()) if viol.size else 0.0
            feasible = max_viol <= 0.0
            state["iterates"].append((theta, f, feasible))
            k = state["ipopt_iter"]
            state["ipopt_iter"] += 1
            if feasible and np.isfinite(f):
                state["stage_best"] = min(state["stage_best"], f)
            if k > 0:  # iteration 0 is the start point, not an iteration
                iterations += 1
                row = {"iteration": iterations, "gamma": f, "best": best_cost,
                       "elite_mean_cost": state["stage_best"],
                       "std_norm": float(np.linalg.norm(theta - state["previous"])),
                       "rollouts": ledger.spent(),
                       "feasible_fraction": float(np.mean(viol <= 0.0)) if viol.size else 1.0,
                       "wall_time_s": time.perf_counter() - t0,
                       "start": state["start"], "stage": state["stage"],
                       "sharpness": state["sharpness"], "ipopt_iter": k,
                       "max_violation": max_viol}
                rows.append(row)
                if callback is not None:
                    callback(row)
                window = state["window"]  # objectives of the last iterates (None: infeasible)
                window.append(f if feasible and np.isfinite(f) else None)
                del window[: -1 - self.stall_patience]
                if self.stall_tol > 0 and len(window) > self.stall_patience and \
                        None not in window and \
                        max(window) - min(window) <= self.stall_tol * max(abs(f), 1e-12):
                    state["stalled"] = True
            state["previous"] = theta
            if ledger.refused or state["stalled"]:
                return True
            # Stop while the budget can still pay for the next iteration at the dearest pace
            # seen so far (its line search included): an evaluation refused mid-iteration
            # must hand IPOPT a NaN, which it survives but CasADi reports as a warning.
            spent, now = ledger.spent(), time.perf_counter()
            pace["rollouts"] = max(pace["rollouts"], spent - state["mark"][0])
            pace["seconds"] = max(pace["seconds"], now - state["mark"][1])
            state["mark"] = (spent, now)
            need = max(1 + GRADIENT_COST, pace["rollouts"])
            reason = self.budget.exhausted(iterations, spent, now - t0 + pace["seconds"],
                                           need + ledger.reserve)
            if reason is not None:
                state["stop"] = reason
                return True
            return False

        for i_start, z_theta in enumerate(starts):
            # a start needs its first cost and gradient, plus one rollout to score a plan
            reason = self.budget.exhausted(iterations, ledger.spent(), time.perf_counter() - t0,
                                           2 + GRADIENT_COST)
            if reason is not None:
                stop_reason = stop_reason or reason
                break
            ledger.reserve = self.score_iterates
            if self.budget.max_rollouts is not None:  # keep enough for at least one iteration
                room = self.budget.max_rollouts - ledger.spent() - 2 \
                    - GRADIENT_COST
                ledger.reserve = max(1, min(self.score_iterates, room))
            theta = z_theta
            visited = []  # every iterate of this start (all stages), in order
            for i_stage, (fns, sharp) in enumerate(zip(stages, self.sharpness, strict=True)):
                f_fn, fg_fn, _, lbg, ubg = fns
                ledger.fns = (f_fn, fg_fn)
                ledger.refused = False
                state.update(start=i_start, stage=i_stage,
                             sharpness=np.nan if sharp is None else sharp,
                             lbg=lbg, ubg=ubg, iterates=[], ipopt_iter=0, stop=None,
                             stage_best=np.inf, previous=theta, window=[], stalled=False,
                             mark=(ledger.spent(), time.perf_counter()))
                status, n_iter = self._solve(problem, ledger, theta, mean, scale, lower, upper,
                                             fns, on_iterate, iterations)
                if state["stalled"]:
                    status = STALLED
                statuses.append(status)
                ipopt_iters.append(n_iter)
                visited += [it[0] for it in state["iterates"]]
                theta = self._pick(state["iterates"], theta, lower, upper)
                if state["stop"] is not None or ledger.refused:
                    stop_reason = stop_reason or state["stop"] or self._refusal_reason(ledger)
                    break
            start_status.append(status)
            n_score = ledger.reserve
            if self.budget.max_rollouts is not None:
                n_score = min(n_score, self.budget.max_rollouts - ledger.spent())
            ledger.reserve = 0
            thetas = self._to_score(visited, theta, max(n_score, 1), lower, upper)
            costs = finite_costs(problem.evaluate(thetas, rng).total)
            i_best = int(np.argmin(costs))
            candidate_costs.append(float(costs[i_best]))
            if costs[i_best] < best_cost:
                best_cost, best_theta, best_start = float(costs[i_best]), thetas[i_best].copy(), \
                    i_start
            if stop_reason is not None:
                break

        status = stop_reason
        if status is None:  # the budget allowed every start: report the best start's solve
            best_status = start_status[max(best_start, 0)] if start_status else "not_started"
            status = "converged" if best_status in SOLVED else f"ipopt_{best_status}"
        history = pd.DataFrame(rows, columns=list(HISTORY_COLUMNS) + list(EXTRA_COLUMNS))
        info = {
            "starts_solved": len(candidate_costs), "best_start": best_start,
            "ipopt_status": ";".join(statuses), "ipopt_iterations": int(sum(ipopt_iters)),
            "cost_evaluations": ledger.n_cost, "gradient_evaluations": ledger.n_grad,
            "refused_evaluations": ledger.n_refused,
            "sharpness": ";".join("default" if s is None else f"{s:g}" for s in self.sharpness),
            "candidate_costs": ";".join(f"{c:.6g}" for c in candidate_costs),
            "symbolic_build_s": build_s,
        }
        return OptimizeResult(best_theta, best_cost, problem.rollouts - start_rollouts,
                              iterations, time.perf_counter() - t0, history, status, None, info)

    def _refusal_reason(self, ledger) -> str:
        budget = self.budget
        if budget.max_wall_time_s is not None and \
                time.perf_counter() - ledger.t0 >= budget.max_wall_time_s:
            return "max_wall_time"
        return "max_rollouts"

    def _solve(self, problem, ledger, theta0, mean, scale, lower, upper, fns, on_iterate,
               iterations_so_far):
        """One IPOPT solve from ``theta0``; returns ``(ipopt status, iterations)``."""
        _, _, g_fn, lbg, ubg = fns
        z = ca.MX.sym("z", mean.size)
        objective = _Objective("objective", ledger, scale, mean, lower, upper)
        theta_expr = mean + scale * z
        g = ca.vec(g_fn(theta_expr)) if lbg.size else ca.MX(0, 1)
        lbg_t, ubg_t = lbg.copy(), ubg.copy()
        lo, hi = np.isfinite(lbg), np.isfinite(ubg)
        lbg_t[lo] += self.constraint_margin * np.maximum(1.0, np.abs(lbg[lo]))
        ubg_t[hi] -= self.constraint_margin * np.maximum(1.0, np.abs(ubg[hi]))
        max_iter = self.max_iter
        if self.budget.max_iterations is not None:
            max_iter = max(1, min(max_iter, self.budget.max_iterations - iterations_so_far))
        iterate_cb = _Iterations("iterations", mean.size, int(lbg.size), on_iterate)
        nlp = {"x": z, "f": objective(z), "g": g}
        solver = ca.nlpsol("casadi_gradient", "ipopt", nlp,
                           self._ipopt_options(max_iter, iterate_cb))
        z_lo, z_hi = (lower - mean) / scale, (upper - mean) / scale
        z0 = np.clip((theta0 - mean) / scale, z_lo, z_hi)
        solver(x0=z0, lbx=z_lo, ubx=z_hi, lbg=lbg_t, ubg=ubg_t)
        stats = solver.stats()
        return str(stats.get("return_status", "unknown")), int(stats.get("iter_count", 0))

    @staticmethod
    def _pick(iterates, fallback, lower, upper) -> np.ndarray:
        """The plan a stage hands on: the feasible iterate with the lowest finite objective,
        else the last iterate with a finite objective, else ``fallback``."""
        finite = [(theta, f, ok) for theta, f, ok in iterates if np.isfinite(f)]
        feasible = [(theta, f) for theta, f, ok in finite if ok]
        if feasible:
            theta = min(feasible, key=lambda item: item[1])[0]
        elif finite:
            theta = finite[-1][0]
        else:
            theta = fallback
        return np.clip(np.asarray(theta, float), lower, upper)

    @staticmethod
    def _to_score(visited, final, k: int, lower, upper) -> np.ndarray:
        """Up to ``k`` distinct plans of one start to score numerically: the plan its last stage
        handed on, and iterates spread evenly over its path (the last one included)."""
        plans = [np.clip(np.asarray(final, float), lower, upper)]
        if k > 1 and visited:
            idx = np.unique(np.round(np.linspace(0, len(visited) - 1, k - 1)).astype(int))
            plans += [np.clip(np.asarray(visited[i], float), lower, upper) for i in idx[::-1]]
        out = []
        for plan in plans:
            if np.all(np.isfinite(plan)) and not any(np.array_equal(plan, p) for p in out):
                out.append(plan)
        return np.array(out[:k])
