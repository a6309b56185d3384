"""Gradient baseline: IPOPT on the problem's smoothed CasADi form, multi-start, numpy-scored.

The problem's ``symbolic(sharpness)`` form (:mod:`activeslam.planning.symbolic` for the planning
problem, :meth:`activeslam.optimizers.problems.FunctionProblem.symbolic` for the test functions)
gives a smooth cost ``f(theta)`` and inequality constraints ``lbg <= g(theta) <= ubg`` (the
obstacle clearances). Each start solves::

    minimise_z   f(theta(z))    s.t.   lower <= theta(z) <= upper,   lbg' <= g(theta(z)) <= ubg'

with IPOPT (Waechter & Biegler, Math. Prog. 106, 2006; interior point, L-BFGS Hessian
approximation, monotone barrier update: the adaptive update lets the obstacle constraints'
barrier collapse early), in coordinates scaled by the sampling std, ``theta(z) = init_mean +
init_std * z`` (plan parameters mix seconds and rad/s^2), with ``bound_relax_factor = 0`` so
that every point IPOPT evaluates lies inside the box, and with the finite constraint bounds
tightened (:func:`activeslam.optimizers.casadi_tools.tighten_bounds`) so that a plan on the
boundary is still strictly feasible for the numpy check. The clearances are constrained every
``constraint_stride`` steps (where ``problem.symbolic`` takes that argument).

Starts: the first at the start plan; each of the ``restarts`` further ones, through the
runner's restarts (``restart_from: initial``), at a draw from the start distribution the
sampling methods use (``N(0, I)`` in the standardized space), once the previous start has
ended, with all the budget left. With a list of sharpness values a start is
solved at each in turn (a continuation: coarse smoothing first, each stage warm-started from
the plan the previous one handed on: its feasible iterate with the lowest smoothed objective).
A stage ends at IPOPT's own tests, at ``max_iter``, or when stalled (``stall_tol``,
``stall_patience``).

Scoring: the smoothed model is not the exact one (partial sightings just beyond the sensing
range lower its trace), so its optimum is not trusted blindly: the numpy ``problem.evaluate``
-- the cost every optimizer is judged by -- scores, per start, in one batch, up to
``score_iterates`` plans: the one the last stage handed on and iterates spread evenly along the
start's path. The run's result is the best plan evaluated.

Budget, in rollout-equivalents: each plan evaluated 1, each symbolic cost 1, each symbolic
gradient :data:`activeslam.optimizers.budget.GRADIENT_COST` (the one constant scp and
torch_adam are charged too), charged to the runner's meter as IPOPT asks for them
(:mod:`activeslam.optimizers.ipopt_callbacks`, which also stops IPOPT before the budget runs
out); ``max_iterations`` caps the IPOPT iterations of the
run, ``max_iter`` those of one stage.

History columns beyond the common ones, one row per IPOPT iteration (iteration 0 of a stage,
its start point, is not a row): ``objective`` (the smoothed objective at the iterate),
``stage_best`` (the lowest smoothed objective of the stage's feasible iterates so far),
``step_norm`` (the last step's length in theta units), ``constraint_fraction`` (the share of
the constraint rows the iterate satisfies), ``max_violation``, ``start``, ``stage``,
``sharpness`` (NaN: the problem's default) and ``ipopt_iter``. The common
``feasible_fraction`` is NaN on these rows: an IPOPT iteration evaluates no plan numerically.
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
EXTRA_COLUMNS = (
    "objective",
    "stage_best",
    "step_norm",
    "constraint_fraction",
    "max_violation",
    "start",
    "stage",
    "sharpness",
    "ipopt_iter",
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

    Every argument comes from ``conf/optimizer/casadi.yaml`` (where each value's reason is
    written); none has a default here, so the YAML is their only source.

    Args:
        restarts: starts after the first (the init mean), drawn from the initial distribution.
        sharpness: smoothing passed to ``problem.symbolic`` (``None``: the problem's default);
            a list solves each start at each value in turn (continuation).
        max_iter: IPOPT iterations per stage of one start.
        max_iterations, max_rollouts, max_wall_time_s: the
            :class:`~activeslam.optimizers.base.Budget` (iterations: IPOPT iterations; rollouts:
            rollout-equivalents).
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

        self.max_iter = max_iter
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)
        self.tol = tol
        self.constraint_margin = constraint_margin
        self.lbfgs_memory = lbfgs_memory
        self.constraint_stride = constraint_stride
        self.stall_tol = stall_tol
        self.stall_patience = stall_patience
        self.score_iterates = score_iterates
        self.ipopt_options = dict(ipopt_options or {})
        # the runner's restarts: each a draw from the start distribution (a screen of one),
        # with all the budget left
        self.restarts = RestartPolicy(
            starts=1,
            screen=1,
            restart_on_stall=restarts > 0,
            stall_iterations=None,
            restart_from="initial",
            restart_limit=restarts,
        )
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
        ledger, stop, visited, iterations = None, None, [], 0
        for i_stage, (fns, sharp) in enumerate(zip(run.stages, self.sharpness, strict=True)):
            ledger = self._ledger(meter, fns, ledger)
            labels = {
                "start": i_start,
                "stage": i_stage,
                "sharpness": np.nan if sharp is None else sharp,
            }
            monitor = StageMonitor(
                self,
                ledger,
                run.theta,
                fns[3],
                fns[4],
                labels,
                theta,
                iterations,
                run.pace,
                meter.record,
            )
            status, n_iter = self._solve(run, ledger, theta, fns, monitor, meter)
            iterations = monitor.iterations
            status = STALLED if monitor.stalled else status
            run.statuses.append(status)
            run.iterations.append(n_iter)
            visited += [it[0] for it in monitor.iterates]
            theta = monitor.handed_on(theta, run.lower, run.upper)
            if monitor.stop is not None or ledger.refused:
                stop = monitor.stop or ledger.refusal_reason()
                break
        assert ledger is not None, "a start has at least one stage"
        for key, n in (
            ("cost", ledger.n_cost),
            ("grad", ledger.n_grad),
            ("refused", ledger.n_refused),
        ):
            run.counts[key] += n
        run.start_status.append(status)
        n_score = int(min(ledger.reserve, meter.left()))
        ledger.reserve = 0
        if n_score >= 1:
            thetas = self._to_score(visited, theta, n_score, run.lower, run.upper)
            costs = meter.evaluate(thetas)
            run.scores.append(float(costs.min()))
            if costs.min() < run.best_score:
                run.best_score, run.best_start = float(costs.min()), i_start
        if stop is not None:
            return str(stop)
        return "converged" if status in SOLVED else f"ipopt_{status}"

    def _ledger(self, meter: Meter, fns, previous: Ledger | None) -> Ledger:
        """The start's ledger for a stage's Functions (its counts and reserve carried on)."""
        if previous is not None:
            previous.fns, previous.refused, previous._cache = fns[:2], False, []
            return previous
        ledger = Ledger(meter, fns[:2])
        ledger.reserve = self.score_iterates
        if np.isfinite(meter.left()):  # keep enough for at least one iteration
            room = int(meter.left()) - 1 - GRADIENT_COST
            ledger.reserve = max(1, min(self.score_iterates, room))
        return ledger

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
        objective = Objective("objective", ledger, scale, mean, run.lower, run.upper)
        g = ca.vec(g_fn(mean + scale * z)) if lbg.size else ca.MX(0, 1)
        lbg_t, ubg_t = tighten_bounds(lbg, ubg, self.constraint_margin)
        max_iter = int(max(1, min(self.max_iter, meter.iterations_left())))
        iterate_cb = Iterations("iterations", m, int(lbg.size), monitor)
        solver = ca.nlpsol(
            "casadi_gradient",
            "ipopt",
            {"x": z, "f": objective(z), "g": g},
            self._ipopt_options(max_iter, iterate_cb),
        )
        z_lo, z_hi = (run.lower - mean) / scale, (run.upper - mean) / scale
        solver(
            x0=np.clip((theta0 - mean) / scale, z_lo, z_hi),
            lbx=z_lo,
            ubx=z_hi,
            lbg=lbg_t,
            ubg=ubg_t,
        )
        stats = solver.stats()
        return str(stats.get("return_status", "unknown")), int(stats.get("iter_count", 0))

    @staticmethod
    def _to_score(visited, final, k: int, lower, upper) -> np.ndarray:
        """Up to ``k`` distinct plans of one start to score numerically: the plan its last stage
        handed on, and iterates spread evenly over its path (the last one included).
        """
        plans = [np.clip(np.asarray(final, float), lower, upper)]
        if k > 1 and visited:
            idx = np.unique(np.round(np.linspace(0, len(visited) - 1, k - 1)).astype(int))
            plans += [np.clip(np.asarray(visited[i], float), lower, upper) for i in idx[::-1]]
        out: list[Any] = []
        for plan in plans:
            if np.all(np.isfinite(plan)) and not any(np.array_equal(plan, p) for p in out):
                out.append(plan)
        return np.array(out[:k])
