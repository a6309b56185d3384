"""Gradient baseline: IPOPT on the problem's smoothed CasADi form, multi-start, numpy-scored.

Each start solves, in coordinates scaled by the sampling std (``theta(z) = init_mean + init_std
* z``)::

    minimise_z   f(theta(z))    s.t.   lower <= theta(z) <= upper,   lbg' <= g(theta(z)) <= ubg'

with ``f``, ``g`` from ``problem.symbolic(sharpness)`` and ``lbg'``, ``ubg'`` the tightened
bounds (:func:`~activeslam.optimizers.casadi_tools.tighten_bounds`), by IPOPT (Waechter &
Biegler, Math. Prog. 106, 2006; L-BFGS, monotone barrier, ``bound_relax_factor = 0``). A list of
sharpness values solves each start at each in turn, warm-started from the plan the previous
stage handed on. Each start then scores up to ``score_iterates`` of its plans with
``problem.evaluate``; the result is the best plan evaluated. Restarts are the runner's
(``restart_from: initial``). Budget and history columns: ``docs/plugins.md``,
``docs/results.md``; why these choices: ``docs/decisions.md``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from activeslam.core.params import Instance, Integer, ParameterError, Real, check, validated
from activeslam.optimizers.budget import BUDGET_STATUS_KEYS, GRADIENT_COST, Budget
from activeslam.optimizers.casadi_tools import stage_functions, tighten_bounds
from activeslam.optimizers.ipopt_callbacks import Iterations, Ledger, Objective, StageMonitor
from activeslam.optimizers.restart_policy import RestartPolicy
from activeslam.optimizers.runner import Meter

#: history columns beyond the common ones
EXTRA_COLUMNS = tuple(
    "objective stage_best step_norm constraint_fraction max_violation start stage sharpness "
    "ipopt_iter".split()
)

#: the status of a stage stopped by the stall rule (``stall_tol``, ``stall_patience``)
STALLED = "Stalled"
#: stage statuses that count as solved
SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level", STALLED)


@dataclass
class _Run:
    """What the starts of one run share: the compiled stages, the box, the pace, the tallies."""

    stages: list
    lower: np.ndarray
    upper: np.ndarray
    mean: np.ndarray  # the scaled coordinates' origin and unit
    scale: np.ndarray
    best_score: float  # the best numeric score so far (the start mean's first)
    pace: dict = field(default_factory=lambda: {"rollouts": 0, "seconds": 0.0})
    statuses: list = field(default_factory=list)  # IPOPT's, per stage
    iterations: list = field(default_factory=list)  # IPOPT's, per stage
    start_status: list = field(default_factory=list)  # the last stage's, per start
    scores: list = field(default_factory=list)  # the best numeric score, per start
    best_start: int = -1
    counts: dict = field(default_factory=lambda: {"cost": 0, "grad": 0, "refused": 0})
    build_s: float = 0.0  # seconds to build the stages' CasADi functions

    def theta(self, z) -> np.ndarray:
        return np.clip(
            self.mean + self.scale * np.asarray(z, float).ravel(), self.lower, self.upper
        )


class CasadiGradient:
    """IPOPT (L-BFGS) on the problem's smoothed CasADi form, multi-start, numpy-scored.

    Every argument comes from ``conf/optimizer/casadi.yaml``; none has a default here.

    Args:
        restarts: starts after the first, each from a draw of the start distribution.
        sharpness: smoothing passed to ``problem.symbolic`` (``None``: the problem's default);
            a list solves each start at each value in turn (continuation).
        max_iter: IPOPT iterations per stage of one start.
        max_iterations, max_rollouts, max_wall_time_s: the budget (iterations: IPOPT's).
        tol: IPOPT's ``tol`` (``acceptable_tol`` is 100x).
        constraint_margin: relative tightening of the finite constraint bounds (>= 0).
        lbfgs_memory: IPOPT's ``limited_memory_max_history``.
        stall_tol, stall_patience: a stage stops (``Stalled``, counted as solved) when the
            smoothed objective stayed within a relative band of ``stall_tol`` over the last
            ``stall_patience`` iterations, all feasible (0: IPOPT's own tests only).
        constraint_stride: obstacle clearances constrained every this many steps (and at the
            last), where ``problem.symbolic`` takes it.
        score_iterates: plans of each start scored by ``problem.evaluate`` (>= 1).
        ipopt_options: further IPOPT options by name, overriding the ones set here.
    """

    name = "casadi"
    converges = True

    _parameter_constraints = {
        "restarts": [Integer(0)],
        "max_iter": [Integer(1)],
        "tol": [Real(0, closed="neither")],
        "constraint_margin": [Real(0)],
        "lbfgs_memory": [Integer(1)],
        "constraint_stride": [Integer(1)],
        "stall_tol": [Real(0)],
        "stall_patience": [Integer(1)],
        "score_iterates": [Integer(1)],
        "ipopt_options": [Instance(dict, "a mapping of IPOPT options"), None],
    }
    #: one stage's smoothing (``sharpness`` is one of these or a non-empty list of them)
    _stage_sharpness = (Real(0, closed="neither"), None)

    @validated
    def __init__(
        self,
        *,
        restarts: int,
        sharpness: float | Sequence[float | None] | None,
        max_iter: int,
        max_iterations: int | None,
        max_rollouts: int | None,
        max_wall_time_s: float | None,
        tol: float,
        constraint_margin: float,
        lbfgs_memory: int,
        score_iterates: int,
        stall_tol: float,
        stall_patience: int,
        constraint_stride: int,
        ipopt_options: dict[str, Any] | None,
    ) -> None:
        # a list of stages is not one table entry: each stage is checked as a scalar would be
        if isinstance(sharpness, list | tuple):
            if not sharpness:
                raise ParameterError("sharpness", "a number, null or a non-empty list", sharpness)
            names = [f"sharpness[{i}]" for i in range(len(sharpness))]
            stages = list(sharpness)
        else:
            names, stages = ["sharpness"], [sharpness]
        self.sharpness = [
            check(name, s, self._stage_sharpness) for name, s in zip(names, stages, strict=True)
        ]

        self.max_iter, self.tol, self.lbfgs_memory = max_iter, tol, lbfgs_memory
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)
        self.constraint_margin, self.constraint_stride = constraint_margin, constraint_stride
        self.stall_tol, self.stall_patience = stall_tol, stall_patience
        self.score_iterates = score_iterates
        self.ipopt_options = dict(ipopt_options or {})
        self.restarts = RestartPolicy.local(screen=1, limit=restarts)
        self._run: _Run | None = None

    # ------------------------------------------------------------- one start
    def descend(self, meter: Meter, rng: np.random.Generator) -> dict[str, Any]:
        """One start from ``meter.start_plan``: its stages, then its plans scored numerically.
        The first start of a run builds the stages' CasADi functions; the status is the
        budget's or the best start's IPOPT status.
        """
        if meter.index == 0 or self._run is None:
            t_build = time.perf_counter()
            lower, upper = np.asarray(meter.lower, float), np.asarray(meter.upper, float)
            scale = np.asarray(meter.init_std, float)
            self._run = _Run(
                [stage_functions(meter.problem, s, self.constraint_stride) for s in self.sharpness],
                lower,
                upper,
                np.clip(np.asarray(meter.init_mean, float), lower, upper),
                np.where(scale > 0, scale, np.maximum(upper - lower, 1.0)),
                float(meter.start_cost),
            )
            self._run.build_s = time.perf_counter() - t_build
        run = self._run
        status = self._search(run, meter, rng)
        if status not in BUDGET_STATUS_KEYS and status != "interrupted":
            best = run.start_status[max(run.best_start, 0)]
            status = "converged" if best in SOLVED else f"ipopt_{best}"
        return {
            "status": status,
            "starts_solved": len(run.scores),
            "best_start": run.best_start,
            "ipopt_status": ";".join(run.statuses),
            "ipopt_iterations": int(sum(run.iterations)),
            "cost_evaluations": run.counts["cost"],
            "gradient_evaluations": run.counts["grad"],
            "refused_evaluations": run.counts["refused"],
            "sharpness": ";".join("default" if s is None else f"{s:g}" for s in self.sharpness),
            "candidate_costs": ";".join(f"{c:.6g}" for c in run.scores),
            "symbolic_build_s": run.build_s,
        }

    def _search(self, run: _Run, meter: Meter, rng: np.random.Generator) -> str:
        """One start's stages, then its plans scored numerically; why it ended."""
        i_start = len(run.start_status)
        theta = np.clip(meter.start_plan, run.lower, run.upper)
        ledger, stop, visited = Ledger(meter, self._reserve(meter)), None, []
        for i_stage, (fns, sharp) in enumerate(zip(run.stages, self.sharpness, strict=True)):
            ledger.stage(fns[:2])
            sharpness = np.nan if sharp is None else sharp
            labels = {"start": i_start, "stage": i_stage, "sharpness": sharpness}
            monitor = StageMonitor(
                self, ledger, run.theta, fns[3], fns[4], labels, theta, run.pace, meter.record
            )
            status, n_iter = self._solve(run, ledger, theta, fns, monitor, meter)
            status = STALLED if monitor.stalled else status
            run.statuses.append(status)
            run.iterations.append(n_iter)
            visited += [it[0] for it in monitor.iterates]
            theta = monitor.handed_on(theta, run.lower, run.upper)
            if monitor.stop is not None or ledger.refused:
                stop = monitor.stop or ledger.refusal_reason()
                break
        run.counts["cost"] += ledger.n_cost
        run.counts["grad"] += ledger.n_grad
        run.counts["refused"] += ledger.n_refused
        run.start_status.append(status)
        n_score = int(min(ledger.reserve, meter.left()))
        ledger.reserve = 0
        if n_score >= 1:
            costs = meter.evaluate(self._to_score(visited, theta, n_score, run.lower, run.upper))
            run.scores.append(float(costs.min()))
            if costs.min() < run.best_score:
                run.best_score, run.best_start = float(costs.min()), i_start
        if stop is not None:
            return str(stop)
        return "converged" if status in SOLVED else f"ipopt_{status}"

    def _reserve(self, meter: Meter) -> int:
        """Rollouts a start keeps back to score its plans (enough left for one iteration)."""
        if not np.isfinite(meter.left()):
            return self.score_iterates
        return max(1, min(self.score_iterates, int(meter.left()) - 1 - GRADIENT_COST))

    def _ipopt_options(self, max_iter: int, callback) -> dict:
        return {
            "ipopt.hessian_approximation": "limited-memory",
            "ipopt.mu_strategy": "monotone",
            "ipopt.limited_memory_max_history": self.lbfgs_memory,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "ipopt.bound_relax_factor": 0.0,
            "ipopt.honor_original_bounds": "yes",
            "ipopt.tol": self.tol,
            "ipopt.acceptable_tol": 100 * self.tol,
            "ipopt.max_iter": int(max_iter),
            "iteration_callback": callback,
            "error_on_fail": False,
        } | {f"ipopt.{k}": v for k, v in self.ipopt_options.items()}

    def _solve(self, run: _Run, ledger, theta0, fns, monitor, meter: Meter):
        """One IPOPT solve from ``theta0``; returns ``(ipopt status, iterations)``."""
        _, _, g_fn, lbg, ubg = fns
        mean, scale, m = run.mean, run.scale, run.mean.size
        z = ca.MX.sym("z", m)
        objective = Objective("objective", ledger, run.theta, scale)
        g = ca.vec(g_fn(mean + scale * z)) if lbg.size else ca.MX(0, 1)
        lbg_t, ubg_t = tighten_bounds(lbg, ubg, self.constraint_margin)
        max_iter = int(max(1, min(self.max_iter, meter.iterations_left())))
        options = self._ipopt_options(max_iter, Iterations("iterations", m, int(lbg.size), monitor))
        solver = ca.nlpsol("casadi_gradient", "ipopt", {"x": z, "f": objective(z), "g": g}, options)
        z_lo, z_hi = (run.lower - mean) / scale, (run.upper - mean) / scale
        x0 = np.clip((theta0 - mean) / scale, z_lo, z_hi)
        solver(x0=x0, lbx=z_lo, ubx=z_hi, lbg=lbg_t, ubg=ubg_t)
        stats = solver.stats()
        return str(stats.get("return_status", "unknown")), int(stats.get("iter_count", 0))

    @staticmethod
    def _to_score(visited, final, k: int, lower, upper) -> np.ndarray:
        """Up to ``k`` distinct finite plans of one start: the plan its last stage handed on,
        then iterates spread evenly over its path, the last one first.
        """
        plans = [final]
        if k > 1 and visited:
            idx = np.unique(np.round(np.linspace(0, len(visited) - 1, k - 1)).astype(int))
            plans += [visited[i] for i in idx[::-1]]
        out: list[Any] = []
        for plan in (np.clip(np.asarray(p, float), lower, upper) for p in plans):
            if np.all(np.isfinite(plan)) and not any(np.array_equal(plan, p) for p in out):
                out.append(plan)
        return np.array(out[:k])
