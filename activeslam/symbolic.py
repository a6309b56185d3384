"""The planning problem written for CasADi: a smoothed, differentiable belief rollout.

Gradient-based planners (the CasADi/IPOPT baseline, SCP) need the cost of a plan ``theta`` as a
differentiable expression. This module builds it from the *same* definitions the numpy problem
uses -- :class:`~activeslam.scenario.Scenario` (starts, targets, landmarks, obstacles and
``safety_margin``, prior covariance), :class:`~activeslam.system.System` (``dt``, speeds, wheel
base, wheel and measurement noise, sensing range, the sighting order ``pairs``),
:class:`~activeslam.controls.PiecewiseAcceleration` (eq. 29, durations by stick breaking) and the cost (:class:`~activeslam.costs.TerminalTrace` or
:class:`~activeslam.costs.InformationGain` with their weights) -- as the deterministic belief
rollout the planners optimise: noise-free truth equal to the mean and maximum-likelihood
measurements, so the mean follows the nominal motion and only the covariance is filtered.

The model's equations -- motion, its Jacobian, ``g0`` and ``Q``, the sighting Jacobian, the
sensing margin and the smoothed weights -- are not written here: they are
:mod:`activeslam.model`'s, the ones the numpy :class:`~activeslam.system.System` (and so every
estimator and the torch backend) evaluates, called with :data:`CASADI_OPS`. What this module adds
is the symbolic plumbing: the packed covariance state, the chained ``casadi.Function`` graph, the
smoothing and the skipped sightings.

Per step ``k`` (one ``casadi.Function`` of SX pieces, called once per step: the graph holds
``N`` call nodes, not ``N`` unrolled copies of the step's scalar operations)::

    pose' = f(pose, V, omega_k + a_k dt/2)                    eqs. (13)-(17), (21)-(22)
    P     = Phi P Phi^T + g0 diag(sigma_c^2 dt) g0^T          eq. (11), g0 of eq. (18), Q ~ dt
    if step k is a sensing step (System.sensing_steps):
      for j in system.pairs order (eqs. 20, 23-26):           sequential updates, eq. (28)
        U = P H_j^T,  S = H_j P H_j^T + R_j
        P = P - s_j U S^-1 U^T
    omega_{k+1} = omega_k + a_k dt                           eq. (29), a_k: mean of a(t) over the step
    (the pose step turns at the step's mean rate omega_k + a_k dt/2, as in controls.py)

``P - U S^-1 U^T`` is the Joseph form, eq. (12), at the optimal gain (``K = U S^-1``:
``(I-KH)P(I-KH)^T + K R K^T = P - U S^-1 U^T``). Only the lower triangle is computed and
mirrored, so ``P`` stays exactly symmetric.

Smoothing (``sharpness`` in 1/m; the exact model is the limit ``sharpness -> inf``):

* sensing range: sighting ``j`` is weighted by
  ``s_j = sigmoid(sharpness * (sensing_range^2 - d_j^2) / (2 sensing_range))``, ``d_j`` the
  observer-target distance. Near the boundary ``(r^2 - d^2) / (2r) = (r - d)(r + d) / (2r)
  ~ r - d`` (so ``sharpness`` is the slope per metre there), and unlike ``r - d`` it is smooth at
  ``d = 0``. The update ``P - s U S^-1 U^T = (1 - s) P + s P_Joseph`` is a convex combination of
  two PSD matrices (PSD for every ``s`` in [0, 1]) and is exact at ``s`` in {0, 1}, i.e. equals the
  numpy filter (``visible = d^2 <= r^2``) wherever the sigmoid saturates.
* segment membership: the acceleration is
  ``a(t) = a_1 + sum_{i<S} (a_{i+1} - a_i) sigmoid(time_sharpness * (t - e_i))`` with
  ``e_i`` the segment ends (stick breaking, as in controls.py), and a step takes its mean over ``[t_k, t_{k+1}]``
  (a softplus difference, see :meth:`SymbolicCore.accelerations`); the exact map takes the
  mean of the piecewise-constant ``a(t)`` (:mod:`activeslam.controls`).
  ``time_sharpness`` (1/s) defaults to ``sharpness * min_r V_r``: the same blur of
  ``1/sharpness`` metres, measured along the path. Without it the cost would be piecewise
  constant in the durations (zero gradient).
* ``sigmoid(z) = (1 + tanh(z/2)) / 2``: overflow-free, and exactly 0 or 1 in floating point
  once ``|z| > ~40``, so a large sharpness reproduces the numpy model to round-off
  (``tests/test_symbolic.py``).
* caveat: the sigmoid's tail leaks information -- a landmark 0.3 m beyond the range still gets
  ``s = 0.05`` at sharpness 10, i.e. a measurement with ~4.5x the noise std, and the trace term
  sums that over hundreds of steps, so the smoothed cost flatters a plan. Gradient planners
  must therefore judge plans with the numpy model (they score iterates). The alternative
  ``sensing="smoothstep"`` (a cubic step of the same slope, exactly 0 / 1 beyond
  ``3 / sharpness`` m of the boundary) has no tail.
* a sighting whose weight is below ``skip_below`` (default 1e-12) is skipped: an ``if_else``
  with short-circuit, so neither it nor its derivative is computed. Only the few targets near
  a robot cost anything.

Cost (symbolic, same weights as the numpy cost)::

    goal_weight sum_r ||p*_r - p_r(T)||^2 + uncertainty + 1/2 control_weight sum_k omega_k^2 dt
    uncertainty = cost.symbolic_uncertainty(P_T, sum_k [trace(P_k|k) - trace(P_k|k-1)], scenario)

e.g. ``w_trace trace(P_T)`` (terminal_trace), ``w_info sum_k [...]`` (information_gain),
``w_logdet log det`` (log_det, by :func:`cholesky_log_det`). A cost without its own
``symbolic_uncertainty`` (:func:`activeslam.costs.symbolic_uncertainty_of`) is refused with a
``ValueError`` naming it: never a silent substitute.

Obstacles are not in the cost (the numpy cost makes a plan that enters a safety circle
infinite); :meth:`SymbolicPlan.constraints` gives them as smooth inequalities
``(x_r(t_k) - c_x)^2 + (y_r(t_k) - c_y)^2 >= (radius + safety_margin)^2`` for every robot and
obstacle at steps ``k = stride, 2 stride, ..., N`` (and ``N``), from a cheap pose-only rollout.

Estimators: the symbolic covariance is the EKF's, which is also the Joseph-form EKF's (the two
are identical at the optimal gain, above). Exactly these two classes are modelled
(:data:`MODELLED_ESTIMATORS`); any other estimator -- the UKF (sigma points), a subclass or a
plug-in -- is refused with a ``ValueError`` naming ``estimator`` rather than planned silently
with the EKF model.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import casadi as ca
import numpy as np

from activeslam import model
from activeslam.costs import symbolic_uncertainty_of
from estimators.ekf import EKF, JosephEKF
from slambase.validation import check_scalar

#: default sensing-range smoothing, 1/m: the sigmoid goes from 0.05 to 0.95 over +-0.3 m
DEFAULT_SHARPNESS = 10.0
#: sightings weighted below this are skipped (not computed, nor differentiated)
DEFAULT_SKIP_BELOW = 1e-12


#: the ops namespace of :mod:`activeslam.model`'s equations on CasADi ``SX`` / ``MX`` / ``DM``
#: (CasADi's own names differ from the array API's: ``fmax``, ``fabs``...)
CASADI_OPS = SimpleNamespace(
    sin=ca.sin, cos=ca.cos, tanh=ca.tanh, exp=ca.exp, log1p=ca.log1p, abs=ca.fabs,
    maximum=ca.fmax, clip=lambda x, lo, hi: ca.fmin(ca.fmax(x, lo), hi))
#: sensing-range weights by name (:data:`activeslam.model.SENSING_WEIGHTS`)
SENSING_WEIGHTS = model.SENSING_WEIGHTS


#: the estimator classes whose covariance recursion the symbolic rollout reproduces (exact types)
MODELLED_ESTIMATORS = (EKF, JosephEKF)


def check_symbolic_support(cost, estimator=None):
    """The cost's symbolic uncertainty term; ``ValueError`` naming ``cost`` or ``estimator``
    when the symbolic rollout does not model them (never a silent substitute)."""
    if estimator is not None and type(estimator) not in MODELLED_ESTIMATORS:
        raise ValueError(
            f"estimator: the gradient optimizers (casadi, scp) plan on a symbolic EKF / Joseph-EKF "
            f"model and have none of {type(estimator).__name__}; choose estimator=ekf or "
            "joseph_ekf, or a sampling optimizer (cem, pi2, random)")
    term = symbolic_uncertainty_of(cost)
    if term is None:
        raise ValueError(
            f"cost: the gradient optimizers (casadi, scp) need a symbolic form of "
            f"{type(cost).__name__} (a symbolic_uncertainty method defined in its own class) "
            "and it has none; use a sampling optimizer (cem, pi2, random) or add one")
    return term


def _log_det_function(n: int) -> ca.Function:
    """``A (n, n) SPD -> log det A = 2 sum_i log L_ii`` by an unrolled Cholesky (SX)."""
    A = ca.SX.sym("A", n, n)
    L = [[None] * n for _ in range(n)]
    logdet = 0
    for j in range(n):
        diag = A[j, j] - sum((L[j][k] * L[j][k] for k in range(j)), ca.SX(0))
        L[j][j] = ca.sqrt(diag)
        logdet = logdet + ca.log(diag)  # 2 log L_jj
        for i in range(j + 1, n):
            L[i][j] = (A[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), ca.SX(0))) / L[j][j]
    return ca.Function("log_det", [A], [logdet])


_LOG_DET = {}


def cholesky_log_det(S):
    """``log det S`` of a symmetric positive definite CasADi matrix ``S (n, n)`` (MX or SX)."""
    n = int(S.shape[0])
    if n not in _LOG_DET:
        _LOG_DET[n] = _log_det_function(n)
    return _LOG_DET[n](S)


class SymbolicCore:
    """The sharpness-independent CasADi Functions of one scenario and cost (built once).

    Sharpness values are inputs of these Functions, so one build serves every smoothing level
    (:class:`SymbolicPlan` binds them).

    Args:
        scenario: :class:`~activeslam.scenario.Scenario`.
        cost: a cost with a symbolic form (:func:`check_symbolic_support`).
        constraint_stride: check obstacle clearance every this many steps (and at step N).
        skip_below: a sighting whose weight ``s_j`` is below this is not applied (its update,
            at most ``skip_below`` times a full update, is dropped; 0: apply every sighting).
        sensing: the sensing-range weight, ``"sigmoid"`` or ``"smoothstep"`` (see the module).
        estimator: the planning problem's estimator, checked against :data:`MODELLED_ESTIMATORS`
            (``None``: not checked, for callers that only want the EKF model).
    """

    def __init__(self, scenario, cost, constraint_stride: int = 1,
                 skip_below: float = DEFAULT_SKIP_BELOW, sensing: str = "sigmoid",
                 estimator=None):
        self.symbolic_uncertainty = check_symbolic_support(cost, estimator)
        self.cost, self.scenario = cost, scenario
        if sensing not in SENSING_WEIGHTS:
            raise ValueError(f"sensing: expected one of {sorted(SENSING_WEIGHTS)}, got {sensing!r}")
        self.sensing = sensing
        self.skip_below = check_scalar("skip_below", skip_below, nonnegative=True)
        self.constraint_stride = check_scalar("constraint_stride", constraint_stride,
                                              integer=True, minimum=1)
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
        self.step = self._build_step()
        self.pose_step = self._build_pose_step()
        self._build_rollouts()

    # ----------------------------------------------------------------- layout
    #: accumulated state of one step: robot poses (3R), omegas (R), packed covariance,
    #: information gain so far, sum of omega^2 dt so far
    def _slices(self):
        R, nc = self.R, self.n_cov
        return (slice(0, 3 * R), slice(3 * R, 4 * R), slice(4 * R, 4 * R + nc),
                4 * R + nc, 4 * R + nc + 1)

    @property
    def state_size(self) -> int:
        return 4 * self.R + self.n_cov + 2

    def pack(self, P: np.ndarray) -> np.ndarray:
        """``(n, n)`` symmetric -> packed lower triangle ``(n(n+1)/2,)`` (the state's layout)."""
        rows, cols = self._cov_sparsity.get_triplet()
        return np.asarray(P, float)[rows, cols]

    def unpack(self, p) -> np.ndarray:
        """Packed lower triangle -> ``(n, n)`` symmetric numpy array."""
        return np.asarray(ca.tril2symm(ca.DM(self._cov_sparsity, ca.DM(p))), float)

    # ------------------------------------------------------------------- step
    def _build_step(self) -> ca.Function:
        """``(state, acc (R,), sharpness) -> state'``: one predict + all sequential updates.

        An MX Function of SX pieces: the prediction, the sighting weights ``s_j`` and one
        update per sighting. A sighting whose weight is below ``skip_below`` is skipped (an
        ``if_else`` with short-circuit, so neither it nor its derivative is computed): with a
        handful of the ``J`` targets near a robot at any time, that is most of them.
        """
        R, nc = self.R, self.n_cov
        sl_pose, sl_omega, sl_cov, i_ig, i_csq = self._slices()
        predict, weights, updates = self._predict_fn(), self._weights_fn(), self._update_fns()
        state = ca.MX.sym("state", self.state_size)
        acc = ca.MX.sym("acc", R)
        sharp = ca.MX.sym("sharpness")
        sense = ca.MX.sym("sense")  # 1 at a sensing step, 0 otherwise (no update)
        omega = state[sl_omega]
        omega_mean = omega + 0.5 * self.system.dt * acc  # the step's mean rotational speed
        pose, p = predict(state[sl_pose], omega_mean, state[sl_cov])
        trace_pred = ca.sum1(p[self._diag_index])
        w = weights(pose, sharp) * sense
        for j, update in enumerate(updates):
            if self.skip_below > 0:
                p = update(w[j] >= self.skip_below, p, pose, w[j])
            else:
                p = update(1, p, pose, w[j])
        ig = state[i_ig] + ca.sum1(p[self._diag_index]) - trace_pred
        csq = state[i_csq] + ca.sumsqr(omega_mean) * self.system.dt
        out = ca.vertcat(pose, omega + acc * self.system.dt, p, ig, csq)
        assert out.numel() == self.state_size and nc == p.numel()
        return ca.Function("belief_step", [state, acc, sharp, sense], [out],
                           ["state", "acc", "sharpness", "sense"], ["next"])

    @property
    def _diag_index(self) -> list:
        """Positions of the diagonal entries in the packed lower triangle."""
        rows, cols = self._cov_sparsity.get_triplet()
        return [k for k, (i, j) in enumerate(zip(rows, cols, strict=True)) if i == j]

    def _unpacked(self, p):
        return ca.tril2symm(ca.SX(self._cov_sparsity, p))

    def _packed(self, P):
        return ca.project(ca.tril(P), self._cov_sparsity).nz[:]

    def _predict_fn(self) -> ca.Function:
        """``(poses (3R,), omegas (R,), packed P) -> (poses', packed Phi P Phi^T + Q)``, eq. (11)."""
        system, R, n, dt = self.system, self.R, self.n, self.system.dt
        pose = ca.SX.sym("pose", 3 * R)
        omega = ca.SX.sym("omega", R)
        p = ca.SX.sym("cov", self.n_cov)
        P = self._unpacked(p)
        Phi = ca.SX.eye(n)  # identity outside the heading columns of the robot blocks
        Q = ca.SX(n, n)
        new_pose = []
        for r in range(R):
            x, y, phi = pose[3 * r], pose[3 * r + 1], pose[3 * r + 2]
            V = float(self.speeds[r])
            new_pose += model.motion(CASADI_OPS, x, y, phi, V, omega[r], dt)
            Phi[3 * r, 3 * r + 2], Phi[3 * r + 1, 3 * r + 2] = model.motion_jacobian(
                CASADI_OPS, phi, V, dt)
            var1, var2 = (float(v) for v in system.wheel_increment_var[r])  # sigma_c^2 dt, m^2
            q = model.process_noise(model.noise_gain(CASADI_OPS, phi, system.wheel_base),
                                    var1, var2)
            for i in range(3):
                for l in range(3):
                    Q[3 * r + i, 3 * r + l] = q[i][l]
        P = Phi @ P @ Phi.T + Q
        return ca.Function("predict", [pose, omega, p], [ca.vertcat(*new_pose), self._packed(P)])

    def _geometry(self, pose, j):
        """Observer heading and the target offset ``(phi_r, dx, dy)`` of sighting ``j``."""
        R, lms = self.R, self.system.landmarks
        obs, tgt = (int(v) for v in self.system.pairs[j])
        if tgt < R:
            tx, ty = pose[3 * tgt], pose[3 * tgt + 1]
        else:
            tx, ty = float(lms[tgt - R, 0]), float(lms[tgt - R, 1])
        return pose[3 * obs + 2], tx - pose[3 * obs], ty - pose[3 * obs + 1]

    def _weights_fn(self) -> ca.Function:
        """``(poses, sharpness) -> s (J,)``: the smoothed sensing-range indicator of each
        sighting, ``sigmoid(sharpness (r^2 - d^2) / (2 r))``."""
        pose = ca.SX.sym("pose", 3 * self.R)
        sharp = ca.SX.sym("sharpness")
        w = []
        for j in range(self.system.n_measurements):
            _, dx, dy = self._geometry(pose, j)
            margin = model.sensing_margin(dx, dy, self.system.sensing_range)  # ~ r - d, m
            w.append(SENSING_WEIGHTS[self.sensing](CASADI_OPS, sharp * margin))
        return ca.Function("sighting_weights", [pose, sharp], [ca.vertcat(*w)])

    def _update_fns(self) -> list:
        """Per sighting ``j`` a Function ``(skip?, packed P, poses, s_j) -> packed P'`` with
        ``P' = P - s_j U S^-1 U^T`` (``U = P H_j^T``, ``S = H_j P H_j^T + R_j``), eq. (28)."""
        system = self.system
        p = ca.SX.sym("cov", self.n_cov)
        pose = ca.SX.sym("pose", 3 * self.R)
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
            a, b, cc, d = Sm[0, 0], Sm[0, 1], Sm[1, 0], Sm[1, 1]
            Sinv = ca.vertcat(ca.horzcat(d, -b), ca.horzcat(-cc, a)) / (a * d - b * cc)
            P_new = P - (weight * (U @ Sinv)) @ U.T
            update = ca.Function(f"sighting_{j}", [p, pose, weight], [self._packed(P_new)])
            out.append(ca.Function.if_else(f"maybe_sighting_{j}", update, keep))
        return out

    def _build_pose_step(self) -> ca.Function:
        """``(poses+omegas (4R,), acc (R,)) -> next``: the motion alone (for the constraints)."""
        R, dt = self.R, self.system.dt
        state = ca.SX.sym("pose_state", 4 * self.R)
        acc = ca.SX.sym("acc", R)
        out = []
        for r in range(R):
            x, y, phi = state[3 * r], state[3 * r + 1], state[3 * r + 2]
            omega_mean = state[3 * R + r] + 0.5 * dt * acc[r]  # the step's mean turn rate
            out += model.motion(CASADI_OPS, x, y, phi, float(self.speeds[r]), omega_mean, dt)
        out = ca.vertcat(*out, state[3 * R:] + acc * dt)
        return ca.Function("pose_step", [state, acc], [out])

    # -------------------------------------------------------------- controls
    def accelerations(self, theta, time_sharpness):
        """Smoothed mean step accelerations ``a_r,k`` (the step means of
        :meth:`~activeslam.controls.PiecewiseAcceleration.accelerations`): ``(R, N)``
        expression of ``theta (m, 1)``.

        The mean over ``[t_k, t_{k+1}]`` of ``sigmoid(s (t - e))`` is
        ``(softplus(s (t_{k+1} - e)) - softplus(s (t_k - e))) / (s dt)``, which tends to the
        exact overlap fraction ``(max(t_{k+1} - e, 0) - max(t_k - e, 0)) / dt`` as ``s -> inf``.
        """
        ctl, R, S, N = self.controls_map, self.R, self.S, self.N
        t0 = ca.DM(np.arange(N) * ctl.dt)  # (N, 1) the t_k
        t1 = ca.DM(np.arange(1, N + 1) * ctl.dt)  # t_{k+1}
        rows = []
        for r in range(R):
            block = theta[(2 * S - 1) * r: (2 * S - 1) * (r + 1)]
            acc = ca.vertcat(*[block[2 * i + 1] for i in range(S - 1)], block[2 * S - 2])
            a_t = ca.repmat(acc[0], N, 1)
            if S > 1:
                # stick breaking, as PiecewiseAcceleration.split: segment i takes the fraction
                # v_i of the free time left, on top of min_duration
                left, ends, end = ctl.free_time, [], 0.0
                for i in range(S - 1):
                    free = block[2 * i] * left
                    left = left - free
                    end = end + ctl.min_duration + free
                    ends.append(end)
                ends = ca.vertcat(*ends)  # (S-1, 1)
                e = ca.repmat(ends.T, N, 1)
                z1 = time_sharpness * (ca.repmat(t1, 1, S - 1) - e)
                z0 = time_sharpness * (ca.repmat(t0, 1, S - 1) - e)
                frac = (model.softplus(CASADI_OPS, z1) - model.softplus(CASADI_OPS, z0)) \
                    / (time_sharpness * ctl.dt)
                a_t = a_t + frac @ (acc[1:] - acc[: S - 1])
            rows.append(a_t.T)
        return ca.vertcat(*rows)

    def _build_rollouts(self):
        R, N = self.R, self.N
        sc = self.scenario
        theta = ca.MX.sym("theta", self.dim)
        sharp = ca.MX.sym("sharpness")
        tsharp = ca.MX.sym("time_sharpness")
        acc = self.accelerations(theta, tsharp)  # (R, N)
        omega0 = np.asarray(self.controls_map.initial_omega, float)
        x0 = np.concatenate([sc.starts.ravel(), omega0, self.pack(sc.prior_cov()), [0.0, 0.0]])
        # One call node of the step Function per step, chained (an O(N)-node MX graph; the SX
        # work stays inside the step), rather than ``step.fold(N)``: reverse mode through a fold
        # re-runs the steps' forward pass once more.
        final = ca.DM(x0)
        sensing = self.system.sensing_steps(N)
        for k in range(N):
            final = self.step(final, acc[:, k], sharp, float(sensing[k]))
        sl_pose, _, sl_cov, i_ig, i_csq = self._slices()
        pose = final[sl_pose]
        P = ca.tril2symm(ca.MX(self._cov_sparsity, final[sl_cov]))
        xy = ca.vertcat(*[pose[3 * r: 3 * r + 2] for r in range(R)])
        goal = self.goal_weight * ca.sumsqr(xy - ca.DM(sc.targets.ravel()))
        trace = ca.trace(P)
        uncertainty = self.symbolic_uncertainty(P, final[i_ig], sc)
        control = 0.5 * self.control_weight * final[i_csq]
        total = goal + uncertainty + control
        #: (theta, sharpness, time_sharpness) -> total, goal, uncertainty, control, trace,
        #: information gain, final covariance (n, n), final poses (3R,)
        self.terms_function = ca.Function(
            "terms", [theta, sharp, tsharp],
            [total, goal, uncertainty, control, trace, final[i_ig], ca.densify(P), pose],
            ["theta", "sharpness", "time_sharpness"],
            ["total", "goal", "uncertainty", "control", "trace", "information_gain", "cov",
             "poses"])
        self.cost_function = ca.Function("cost", [theta, sharp, tsharp], [total],
                                         ["theta", "sharpness", "time_sharpness"], ["cost"])
        # clearances: squared distances of every robot to every obstacle at the checked steps
        steps = list(range(self.constraint_stride, N + 1, self.constraint_stride))
        if not steps or steps[-1] != N:
            steps.append(N)
        self.constraint_steps = np.array(steps)
        obstacles = sc.obstacle_list
        self.n_constraints = len(steps) * R * len(obstacles)
        states = self.pose_step.mapaccum(N)(ca.DM(np.concatenate([sc.starts.ravel(), omega0])),
                                            acc)  # (4R, N): column k-1 is step k
        cols = [k - 1 for k in steps]
        exprs, lower = [], []
        for r in range(R):
            for obs in obstacles:
                dx = states[3 * r, cols] - float(obs.center[0])
                dy = states[3 * r + 1, cols] - float(obs.center[1])
                exprs.append((dx * dx + dy * dy).T)
                lower.append((obs.radius + sc.safety_margin) ** 2)
        self.constraint_lower = lower
        self.clearance_function = ca.Function(
            "clearance_sq", [theta, tsharp], [ca.horzcat(*exprs) if exprs else ca.MX(len(steps), 0)],
            ["theta", "time_sharpness"], ["distance_sq"])

    def default_time_sharpness(self, sharpness: float) -> float:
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

    def __post_init__(self):
        self.sharpness = check_scalar("sharpness", self.sharpness, positive=True)
        self.time_sharpness = check_scalar("time_sharpness", self.time_sharpness, positive=True)
        core = self.core
        theta = ca.MX.sym("theta", core.dim)
        f = core.cost_function(theta, self.sharpness, self.time_sharpness)
        self.cost_function = ca.Function("cost", [theta], [f], ["theta"], ["cost"])
        self.cost_gradient_function = ca.Function(
            "cost_gradient", [theta], [f, ca.gradient(f, theta)], ["theta"], ["cost", "gradient"])
        g = ca.vec(core.clearance_function(theta, self.time_sharpness))
        self.constraint_function = ca.Function("constraints", [theta], [g], ["theta"], ["g"])
        n_per = len(core.constraint_steps)
        self.lbg = np.repeat(np.asarray(core.constraint_lower, float), n_per)
        self.ubg = np.full(self.lbg.shape, np.inf)

    @property
    def dim(self) -> int:
        return self.core.dim

    # ------------------------------------------------------- the shared interface
    def cost(self, theta):
        """Smoothed cost of ``theta (m, 1)`` (MX, SX or numeric): a scalar expression.

        With an MX (or numeric) ``theta`` the rollout stays one call of the cost Function
        (``N`` step calls inside); with an SX
        ``theta`` CasADi inlines all ``N`` steps into one scalar graph (fine for short
        horizons, large for 1000+ steps: prefer MX or :attr:`cost_gradient_function`).
        """
        return self.core.cost_function(theta, self.sharpness, self.time_sharpness)

    def constraints(self, theta) -> list:
        """Obstacle clearances: a list of ``(expr (n_steps, 1), lower, upper)``, one per robot
        and obstacle (robot-major): ``expr`` the squared distances to the obstacle centre at the
        checked steps (:attr:`SymbolicCore.constraint_steps`), ``lower = (radius +
        safety_margin)^2`` and ``upper = inf`` (floats, broadcast over the rows). Empty
        without obstacles."""
        D = self.core.clearance_function(theta, self.time_sharpness)
        return [(D[:, i], lo, np.inf) for i, lo in enumerate(self.core.constraint_lower)]

    def torch_cost(self, thetas):
        """The smoothed cost of K plans on torch, for autograd: ``(cost (K,), violation (K,))``
        with ``violation`` the summed squared shortfall of the obstacle clearances
        (:func:`activeslam.smoothed.rollout`; ``thetas`` a float64 tensor ``(K, m)``)."""
        from activeslam.smoothed import rollout

        total, violation, _ = rollout(self.core, thetas, self.sharpness, self.time_sharpness)
        return total, violation

    # ----------------------------------------------------------- numeric helpers
    def terms(self, theta) -> dict:
        """Numeric smoothed terms of one plan ``theta (m,)``: ``total``, ``goal``,
        ``uncertainty``, ``control``, ``trace``, ``information_gain`` (floats), ``cov (n, n)``
        and ``poses (R, 3)`` at ``T``."""
        out = self.core.terms_function(np.asarray(theta, float).reshape(-1, 1),
                                       self.sharpness, self.time_sharpness)
        names = self.core.terms_function.name_out()
        res = dict(zip(names, out, strict=True))
        terms = {k: float(res[k]) for k in ("total", "goal", "uncertainty", "control", "trace",
                                           "information_gain")}
        terms["cov"] = np.asarray(res["cov"], float)
        terms["poses"] = np.asarray(res["poses"], float).reshape(self.core.R, 3)
        return terms


def build_symbolic(scenario, cost, sharpness: float | None = None,
                   time_sharpness: float | None = None, constraint_stride: int = 1,
                   core: SymbolicCore | None = None, estimator=None) -> SymbolicPlan:
    """The :class:`SymbolicPlan` of a scenario and cost (``sharpness=None``: the default)."""
    core = core or SymbolicCore(scenario, cost, constraint_stride, estimator=estimator)
    sharpness = DEFAULT_SHARPNESS if sharpness is None else sharpness
    sharpness = check_scalar("sharpness", sharpness, positive=True)
    if time_sharpness is None:
        time_sharpness = core.default_time_sharpness(sharpness)
    return SymbolicPlan(core, sharpness, time_sharpness)
