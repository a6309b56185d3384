"""The smoothed planning problem as CasADi Functions, for IPOPT and SCP.

The cost of a plan ``theta`` as a differentiable CasADi expression: the smoothed belief rollout
of :mod:`activeslam.rollout.smoothed`, whose docstring has the maths (the recursion per step, the
smoothing, the skipped sightings, the cost and the obstacle clearances). Every piece of a step is
a function of that module, called here with :data:`CASADI_OPS`; this module adds the plumbing:

* the state of a step is packed: robot poses (3R), turn rates (R), the lower triangle of ``P``
  (column-major; the update is computed on it and mirrored, so ``P`` stays exactly symmetric),
  the information gain and the sum of ``omega^2 dt`` so far;
* one ``casadi.Function`` of SX pieces per step (the prediction, the sighting weights, one
  update per sighting), called once per step: the MX graph holds ``N`` call nodes, not ``N``
  unrolled copies of the step's scalar operations;
* a sighting weighted below ``skip_below`` is an ``if_else`` with short-circuit, so neither it
  nor its derivative is computed;
* the obstacle clearances (:meth:`SymbolicPlan.constraints`) come from a cheap pose-only
  rollout (``mapaccum`` of the pose step).

The covariance is the EKF's and the Joseph-form EKF's (:data:`MODELLED_ESTIMATORS`); any other
estimator (the UKF, a subclass, a plug-in), or a cost without its own ``symbolic_uncertainty``
(:func:`activeslam.planning.costs.symbolic_uncertainty_of`), is refused with a ``ValueError`` naming
``estimator`` or ``cost``: never planned silently with a substitute.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import casadi as ca
import numpy as np

from activeslam.core.ops import casadi_ops
from activeslam.core.params import Integer, Options, Real, check, validate_fields, validated
from activeslam.estimators.ekf import EKF, JosephEKF
from activeslam.model import equations as model
from activeslam.planning.costs import symbolic_uncertainty_of
from activeslam.rollout import smoothed

if TYPE_CHECKING:
    from activeslam.estimators.base import Estimator
    from activeslam.model.scenario import Scenario
    from activeslam.planning.costs import GoalUncertaintyControl, SymbolicUncertainty


#: default sensing-range smoothing, 1/m: the sigmoid goes from 0.05 to 0.95 over +-0.3 m
DEFAULT_SHARPNESS = 10.0
#: sightings weighted below this are skipped (not computed, nor differentiated)
DEFAULT_SKIP_BELOW = 1e-12


#: the ops namespace of the model's equations on CasADi
CASADI_OPS = casadi_ops()


#: the estimator classes whose covariance recursion the symbolic rollout reproduces (exact types)
MODELLED_ESTIMATORS = (EKF, JosephEKF)


def check_symbolic_support(cost: object, estimator: Estimator | None = None) -> SymbolicUncertainty:
    """The cost's symbolic uncertainty term; ``ValueError`` naming ``cost`` or ``estimator``
    when the symbolic rollout does not model them (never a silent substitute).
    """
    if estimator is not None and type(estimator) not in MODELLED_ESTIMATORS:
        raise ValueError(
            f"estimator: the gradient optimizers (casadi, scp) plan on a symbolic EKF / Joseph-EKF "
            f"model and have none of {type(estimator).__name__}; choose estimator=ekf or "
            "joseph_ekf, or a sampling optimizer (cem, pi2, random)"
        )
    term = symbolic_uncertainty_of(cost)
    if term is None:
        raise ValueError(
            f"cost: the gradient optimizers (casadi, scp) need a symbolic form of "
            f"{type(cost).__name__} (a symbolic_uncertainty method defined in its own class) "
            "and it has none; use a sampling optimizer (cem, pi2, random) or add one"
        )
    return term


class SymbolicCore:
    """The sharpness-independent CasADi Functions of one scenario and cost (built once).

    Sharpness values are inputs of these Functions, so one build serves every smoothing level
    (:class:`SymbolicPlan` binds them).

    Args:
        scenario: :class:`~activeslam.model.scenario.Scenario`.
        cost: a cost with a symbolic form (:func:`check_symbolic_support`).
        constraint_stride: check obstacle clearance every this many steps (and at step N).
        skip_below: a sighting weighted below this is skipped (0: apply every sighting).
        sensing: the sensing-range weight, ``"sigmoid"`` or ``"smoothstep"``.
        estimator: the planning problem's estimator, checked against :data:`MODELLED_ESTIMATORS`
            (``None``: not checked, for callers that only want the EKF model).
    """

    _parameter_constraints = {
        "constraint_stride": [Integer(1)],
        "skip_below": [Real(0)],
        "sensing": [Options(set(model.SENSING_WEIGHTS))],
    }

    @validated
    def __init__(
        self,
        scenario: Scenario,
        cost: GoalUncertaintyControl,
        constraint_stride: int = 1,
        skip_below: float = DEFAULT_SKIP_BELOW,
        sensing: str = "sigmoid",
        estimator: Estimator | None = None,
    ) -> None:
        self.symbolic_uncertainty = check_symbolic_support(cost, estimator)
        self.cost, self.scenario = cost, scenario
        self.sensing = sensing
        self.skip_below = skip_below
        self.constraint_stride = constraint_stride
        self.goal_weight = float(cost.goal_weight)
        self.control_weight = float(cost.control_weight)
        system = scenario.system
        ctl = scenario.controls_map()
        self.system, self.controls_map = system, ctl
        self.R, self.n, self.S, self.N = system.n_robots, system.n, ctl.segments, ctl.horizon_steps
        self.dim = ctl.dim
        self.speeds = np.asarray(ctl.speeds, float)
        self.n_cov = self.n * (self.n + 1) // 2  # packed lower triangle (column-major)
        self._cov_sparsity = ca.Sparsity.lower(self.n)
        self.pose_step = self._build_pose_step()
        self.step = self._build_step()
        self._build_rollouts()

    # ----------------------------------------------------------------- layout
    def _slices(self):
        """The state of a step: robot poses (3R) and turn rates (R), the packed covariance,
        the information gain and the sum of ``omega^2 dt`` so far.
        """
        m, nc = 4 * self.R, self.n_cov
        return slice(0, m), slice(m, m + nc), m + nc, m + nc + 1

    @property
    def state_size(self) -> int:
        """Length of a step's state: poses and turn rates ``4R``, packed covariance, two sums."""
        return 4 * self.R + self.n_cov + 2

    # ------------------------------------------------------------------- step
    def _build_step(self) -> ca.Function:
        """``(state, acc (R,), sharpness, sense) -> state'``: one predict and, at a sensing step
        (``sense`` 1, else 0), all sequential updates, each an ``if_else`` on its weight.
        """
        R, dt = self.R, self.system.dt
        sl_motion, sl_cov, i_ig, i_csq = self._slices()
        predict, weights, updates = self._predict_fn(), self._weights_fn(), self._update_fns()
        state = ca.MX.sym("state", self.state_size)
        acc, sharp, sense = ca.MX.sym("acc", R), ca.MX.sym("sharpness"), ca.MX.sym("sense")
        p = predict(state[: 3 * R], state[sl_cov])
        motion, omega_mean = self.pose_step(state[sl_motion], acc)
        pose = motion[: 3 * R]
        trace_pred = ca.sum1(p[self._diag_index])
        w = weights(pose, sharp) * sense
        for j, update in enumerate(updates):
            p = update(w[j] >= self.skip_below if self.skip_below > 0 else 1, p, pose, w[j])
        ig = state[i_ig] + ca.sum1(p[self._diag_index]) - trace_pred
        csq = state[i_csq] + ca.sumsqr(omega_mean) * dt
        out = ca.vertcat(motion, p, ig, csq)
        return ca.Function(
            "belief_step",
            [state, acc, sharp, sense],
            [out],
            ["state", "acc", "sharpness", "sense"],
            ["next"],
        )

    @property
    def _diag_index(self) -> list:
        """Positions of the diagonal entries in the packed lower triangle."""
        rows, cols = self._cov_sparsity.get_triplet()
        return np.flatnonzero(np.equal(rows, cols)).tolist()

    def _unpacked(self, p):
        return ca.tril2symm(ca.SX(self._cov_sparsity, p))

    def _packed(self, P):
        """``(n, n)`` symmetric (SX, DM) -> its packed lower triangle, the state's layout."""
        return ca.project(ca.tril(P), self._cov_sparsity).nz[:]

    def _predict_fn(self) -> ca.Function:
        """``(poses (3R,), packed P) -> packed Phi P Phi^T + Q``, both at the pre-step pose
        (:func:`activeslam.rollout.smoothed.prediction`, eq. 11).
        """
        system, R, n, dt = self.system, self.R, self.n, self.system.dt
        pose, p = ca.SX.sym("pose", 3 * R), ca.SX.sym("cov", self.n_cov)
        Phi = ca.SX.eye(n)  # identity outside the heading columns of the robot blocks
        Q = ca.SX(n, n)
        for r in range(R):
            var1, var2 = (float(v) for v in system.wheel_increment_var[r])  # sigma_c^2 dt, m^2
            (Phi[3 * r, 3 * r + 2], Phi[3 * r + 1, 3 * r + 2]), q = smoothed.prediction(
                CASADI_OPS,
                pose[3 * r + 2],
                float(self.speeds[r]),
                dt,
                system.wheel_base,
                var1,
                var2,
            )
            Q[3 * r : 3 * r + 3, 3 * r : 3 * r + 3] = ca.vertcat(*[ca.horzcat(*row) for row in q])
        P = self._unpacked(p)
        return ca.Function("predict", [pose, p], [self._packed(Phi @ P @ Phi.T + Q)])

    def _geometry(self, pose: Any, j: int) -> tuple[Any, Any, Any]:
        """:func:`activeslam.rollout.smoothed.sighting_geometry` of sighting ``j`` at
        ``pose (3R,)``.
        """
        xs, ys, phis = ([pose[3 * r + i] for r in range(self.R)] for i in range(3))
        return smoothed.sighting_geometry(
            xs,
            ys,
            phis,
            self.system.landmarks,
            self.system.pairs[j],
        )

    def _weights_fn(self) -> ca.Function:
        """``(poses, sharpness) -> s (J,)``: every sighting's smoothed weight."""
        pose, sharp = ca.SX.sym("pose", 3 * self.R), ca.SX.sym("sharpness")
        w = [
            smoothed.sighting_weight(
                CASADI_OPS,
                self.sensing,
                sharp,
                *self._geometry(pose, j)[1:],
                self.system.sensing_range,
            )
            for j in range(self.system.n_measurements)
        ]
        return ca.Function("sighting_weights", [pose, sharp], [ca.vertcat(*w)])

    def _update_fns(self) -> list:
        """Per sighting ``j`` a Function ``(apply?, packed P, poses, s_j) -> packed P'``,
        :func:`activeslam.rollout.smoothed.sighting_update` (the identity when not applied).
        """
        system = self.system
        p, pose = ca.SX.sym("cov", self.n_cov), ca.SX.sym("pose", 3 * self.R)
        weight = ca.SX.sym("weight")
        keep = ca.Function("no_sighting", [p, pose, weight], [p])
        out = []
        for j in range(system.n_measurements):
            P = self._unpacked(p)
            rows = model.relative_position_jacobian(CASADI_OPS, *self._geometry(pose, j))
            Hs = ca.vertcat(*[ca.horzcat(*row) for row in rows])
            cols = [int(i) for i in system.measurement_columns(j)]
            U = P[:, cols] @ Hs.T  # P H^T, (n, 2)
            Sm = Hs @ P[cols, cols] @ Hs.T + ca.DM(system.measurement_noise(j))
            P_new = smoothed.sighting_update(
                CASADI_OPS, P, U[:, 0], U[:, 1], Sm[0, 0], Sm[0, 1], Sm[1, 0], Sm[1, 1], weight
            )
            update = ca.Function(f"sighting_{j}", [p, pose, weight], [self._packed(P_new)])
            out.append(ca.Function.if_else(f"maybe_sighting_{j}", update, keep))
        return out

    def _build_pose_step(self) -> ca.Function:
        """``(poses+omegas (4R,), acc (R,)) -> (next (4R,), mean turn rates (R,))``: the motion
        (:func:`activeslam.rollout.smoothed.pose_step`), for the belief step and the constraints.
        """
        R, dt = self.R, self.system.dt
        state, acc = ca.SX.sym("pose_state", 4 * R), ca.SX.sym("acc", R)
        poses: list[Any] = []
        omegas: list[Any] = []
        means: list[Any] = []
        for r in range(R):
            pose, omega, mean = smoothed.pose_step(
                CASADI_OPS,
                state[3 * r],
                state[3 * r + 1],
                state[3 * r + 2],
                state[3 * R + r],
                acc[r],
                float(self.speeds[r]),
                dt,
            )
            poses += pose
            omegas.append(omega)
            means.append(mean)
        return ca.Function(
            "pose_step", [state, acc], [ca.vertcat(*poses, *omegas), ca.vertcat(*means)]
        )

    # -------------------------------------------------------------- controls
    def accelerations(self, theta: Any, time_sharpness: Any) -> Any:
        """Smoothed mean step accelerations ``(R, N)`` of ``theta (m, 1)``
        (:func:`activeslam.rollout.smoothed.step_accelerations` per robot).
        """
        ctl, width = self.controls_map, 2 * self.S - 1
        t0, t1 = ca.DM(np.arange(self.N) * ctl.dt), ca.DM(np.arange(1, self.N + 1) * ctl.dt)
        return ca.vertcat(
            *[
                smoothed.step_accelerations(
                    CASADI_OPS,
                    [theta[width * r + i] for i in range(width)],
                    ctl,
                    t0,
                    t1,
                    time_sharpness,
                ).T
                for r in range(self.R)
            ]
        )

    def _build_rollouts(self):
        R, N = self.R, self.N
        sc = self.scenario
        theta = ca.MX.sym("theta", self.dim)
        sharp = ca.MX.sym("sharpness")
        tsharp = ca.MX.sym("time_sharpness")
        acc = self.accelerations(theta, tsharp)  # (R, N)
        omega0 = np.asarray(self.controls_map.initial_omega, float)
        final = ca.vertcat(
            ca.DM(sc.starts.ravel()), ca.DM(omega0), self._packed(ca.DM(sc.prior_cov())), 0.0, 0.0
        )  # the state at t_0
        # One call node of the step Function per step, chained (an O(N)-node MX graph; the SX
        # work stays inside the step), rather than ``step.fold(N)``: reverse mode through a fold
        # re-runs the steps' forward pass once more.
        sensing = self.system.sensing_steps(N)
        for k in range(N):
            final = self.step(final, acc[:, k], sharp, float(sensing[k]))
        _, sl_cov, i_ig, i_csq = self._slices()
        pose = final[: 3 * R]
        P = ca.tril2symm(ca.MX(self._cov_sparsity, final[sl_cov]))
        goal_sq = smoothed.goal_distance_sq(
            [pose[3 * r] for r in range(R)], [pose[3 * r + 1] for r in range(R)], sc.targets
        )
        total, goal, uncertainty, control = smoothed.cost_terms(
            self, goal_sq, P, final[i_ig], final[i_csq]
        )
        #: (theta, sharpness, time_sharpness) -> total, goal, uncertainty, control, trace,
        #: information gain, final covariance (n, n), final poses (3R,)
        self.terms_function = ca.Function(
            "terms",
            [theta, sharp, tsharp],
            [total, goal, uncertainty, control, ca.trace(P), final[i_ig], ca.densify(P), pose],
            ["theta", "sharpness", "time_sharpness"],
            [
                "total",
                "goal",
                "uncertainty",
                "control",
                "trace",
                "information_gain",
                "cov",
                "poses",
            ],
        )
        self.cost_function = ca.Function(
            "cost",
            [theta, sharp, tsharp],
            [total],
            ["theta", "sharpness", "time_sharpness"],
            ["cost"],
        )
        # clearances: squared distances of every robot to every obstacle at the checked steps
        self.constraint_steps = steps = smoothed.constraint_steps(N, self.constraint_stride)
        obstacles = sc.obstacle_list
        self.n_constraints = len(steps) * R * len(obstacles)
        states, _ = self.pose_step.mapaccum(N)(
            ca.DM(np.concatenate([sc.starts.ravel(), omega0])), acc
        )  # (4R, N): column k-1 = step k
        cols = [int(k) - 1 for k in steps]
        exprs = [
            smoothed.clearance_sq(states[3 * r, cols], states[3 * r + 1, cols], obs).T
            for r in range(R)
            for obs in obstacles
        ]
        self.constraint_lower = [
            smoothed.clearance_bound(obs, sc.safety_margin) for _ in range(R) for obs in obstacles
        ]
        self.clearance_function = ca.Function(
            "clearance_sq",
            [theta, tsharp],
            [ca.horzcat(*exprs) if exprs else ca.MX(len(steps), 0)],
            ["theta", "time_sharpness"],
            ["distance_sq"],
        )

    def default_time_sharpness(self, sharpness: float) -> float:
        """Segment-boundary sharpness, 1/s: ``sharpness * min V`` (the same blur in metres)."""
        return float(sharpness) * float(self.speeds.min())


@dataclass
class SymbolicPlan:
    """What ``PlanningProblem.symbolic(sharpness)`` returns: the smoothed problem at one
    smoothing level.

    Attributes:
        core: the :class:`SymbolicCore` (shared between smoothing levels).
        sharpness: sensing-range smoothing, 1/m.
        time_sharpness: segment-boundary smoothing, 1/s.
        cost_function: ``casadi.Function`` ``theta (m, 1) -> cost (1, 1)``.
        cost_gradient_function: ``casadi.Function`` ``theta -> (cost, gradient (m, 1))``
            (reverse mode: one forward and one backward sweep).
        constraint_function: ``casadi.Function`` ``theta -> g (n_g, 1)``, all clearances
            stacked (robot-major, then obstacle, then step); ``lbg``, ``ubg`` its bounds ``(n_g,)``.
    """

    core: SymbolicCore
    sharpness: float
    time_sharpness: float

    _parameter_constraints: ClassVar[dict] = {
        "sharpness": [Real(0, closed="neither")],
        "time_sharpness": [Real(0, closed="neither")],
    }

    def __post_init__(self) -> None:
        validate_fields(self)
        core = self.core
        theta = ca.MX.sym("theta", core.dim)
        f = core.cost_function(theta, self.sharpness, self.time_sharpness)
        self.cost_function = ca.Function("cost", [theta], [f], ["theta"], ["cost"])
        self.cost_gradient_function = ca.Function(
            "cost_gradient", [theta], [f, ca.gradient(f, theta)], ["theta"], ["cost", "gradient"]
        )
        g = ca.vec(core.clearance_function(theta, self.time_sharpness))
        self.constraint_function = ca.Function("constraints", [theta], [g], ["theta"], ["g"])
        n_per = len(core.constraint_steps)
        self.lbg = np.repeat(np.asarray(core.constraint_lower, float), n_per)
        self.ubg = np.full(self.lbg.shape, np.inf)

    @property
    def dim(self) -> int:
        """Plan dimension ``m``."""
        return self.core.dim

    # ------------------------------------------------------- the shared interface
    def cost(self, theta: Any) -> Any:
        """Smoothed cost of ``theta (m, 1)`` (MX, SX or numeric): a scalar expression. An MX
        ``theta`` keeps one call of the cost Function; an SX one inlines all ``N`` steps into one
        scalar graph (large for 1000+ steps: prefer MX or :attr:`cost_gradient_function`).
        """
        return self.core.cost_function(theta, self.sharpness, self.time_sharpness)

    def constraints(self, theta: Any) -> list[tuple[Any, float, float]]:
        """Obstacle clearances: a list of ``(expr (n_steps, 1), lower, upper)``, one per robot
        and obstacle (robot-major): ``expr`` the squared distances to the obstacle centre at the
        checked steps (:attr:`SymbolicCore.constraint_steps`), ``lower = (radius +
        safety_margin)^2`` and ``upper = inf`` (floats, broadcast over the rows). Empty
        without obstacles.
        """
        D = self.core.clearance_function(theta, self.time_sharpness)
        return [(D[:, i], lo, np.inf) for i, lo in enumerate(self.core.constraint_lower)]

    def torch_cost(self, thetas: Any) -> tuple[Any, Any]:
        """The smoothed cost of K plans on torch, for autograd: ``(cost (K,), violation (K,))``
        with ``violation`` the summed squared shortfall of the obstacle clearances
        (:func:`activeslam.rollout.smoothed.rollout`; ``thetas`` a float64 tensor ``(K, m)``).
        """
        total, violation, _ = smoothed.rollout(
            self.core, thetas, self.sharpness, self.time_sharpness
        )
        return total, violation

    # ----------------------------------------------------------- numeric helpers
    def terms(self, theta: np.ndarray) -> dict[str, Any]:
        """Numeric smoothed terms of one plan ``theta (m,)``: ``total``, ``goal``,
        ``uncertainty``, ``control``, ``trace``, ``information_gain`` (floats), ``cov (n, n)``
        and ``poses (R, 3)`` at ``T``.
        """
        res = self.core.terms_function.call(
            {
                "theta": np.asarray(theta, float).reshape(-1, 1),
                "sharpness": self.sharpness,
                "time_sharpness": self.time_sharpness,
            }
        )
        terms: dict[str, Any] = {
            k: float(res[k])
            for k in ("total", "goal", "uncertainty", "control", "trace", "information_gain")
        }
        terms["cov"] = np.asarray(res["cov"], float)
        terms["poses"] = np.asarray(res["poses"], float).reshape(self.core.R, 3)
        return terms


def build_symbolic(
    scenario: Scenario,
    cost: GoalUncertaintyControl,
    sharpness: float | None = None,
    time_sharpness: float | None = None,
    constraint_stride: int = 1,
    core: SymbolicCore | None = None,
    estimator: Estimator | None = None,
) -> SymbolicPlan:
    """The :class:`SymbolicPlan` of a scenario and cost (``sharpness=None``: the default)."""
    core = core or SymbolicCore(scenario, cost, constraint_stride, estimator=estimator)
    sharpness = DEFAULT_SHARPNESS if sharpness is None else sharpness
    sharpness = check("sharpness", sharpness, [Real(0, closed="neither")])

    if time_sharpness is None:
        time_sharpness = core.default_time_sharpness(sharpness)
    return SymbolicPlan(core, sharpness, time_sharpness)
