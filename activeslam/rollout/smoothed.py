"""The smoothed belief rollout the gradient planners optimise: its maths, once, and its torch form.

Gradient-based planners (the CasADi/IPOPT baseline, SCP, the batched ``torch_adam``) need the
cost of a plan ``theta`` as a differentiable function. It is the planning problem's own
(:class:`~activeslam.model.scenario.Scenario`, :class:`~activeslam.model.system.System`,
:class:`~activeslam.model.controls.PiecewiseAcceleration` of eq. 29, the cost with its weights) as a
*deterministic belief rollout*: noise-free truth equal to the mean and maximum-likelihood
measurements, so the mean follows the nominal motion and only the covariance is filtered, with
the two discontinuities of the exact model smoothed.

The pieces of that rollout are the functions below, written once against an ops namespace
``xp`` (:mod:`activeslam.model.equations`'s: numpy, torch's array API, or
:data:`activeslam.planning.symbolic.CASADI_OPS`, which also give ``matrix_transpose`` for the
sighting update) on *components* (one array or CasADi scalar per quantity), and called by both
loops over the steps: the CasADi graph of one plan
(:class:`activeslam.planning.symbolic.SymbolicCore`, packed covariance, one ``casadi.Function``
per step) and the torch rollout of ``K`` plans at once (:func:`rollout`). So a change of the
smoothed step is made here, once, and both follow. The model's equations themselves (motion,
Jacobians, ``g0``, ``Q``, sensing margin, the smoothed indicators) are
:mod:`activeslam.model.equations`'s, the ones the numpy filters evaluate.

Per step ``k``::

    a_k   = mean of a(t) over [t_k, t_{k+1}]                   eq. (29), step_accelerations
    pose' = f(pose, V, omega_k + a_k dt/2)                      eqs. (13)-(17), (21)-(22)
    P     = Phi P Phi^T + g0 diag(sigma_c^2 dt) g0^T            eq. (11) at the pre-step pose
    if step k is a sensing step (System.sensing_steps):
      for j in system.pairs order (eqs. 20, 23-26):             sequential updates, eq. (28)
        U = P H_j^T,  S = H_j P H_j^T + R_j                     at the post-step pose
        P = P - s_j U S^-1 U^T,   s_j = weight(sharpness * margin_j)
    omega_{k+1} = omega_k + a_k dt                               (pose_step: the pose turns at
                                                                  the step's mean rate, as in
                                                                  controls.py)

``P - U S^-1 U^T`` is the Joseph form, eq. (12), at the optimal gain (``K = U S^-1``:
``(I-KH)P(I-KH)^T + K R K^T = P - U S^-1 U^T``), so the rollout's covariance is the EKF's and
the Joseph-form EKF's (the estimators it models,
:data:`activeslam.planning.symbolic.MODELLED_ESTIMATORS`).

Smoothing (``sharpness`` in 1/m; the exact model is the limit ``sharpness -> inf``):

* sensing range: sighting ``j`` is weighted by ``s_j = sigmoid(sharpness * margin_j)``, the
  margin ``(r^2 - d_j^2) / (2 r) ~ r - d_j`` of :func:`activeslam.model.equations.sensing_margin`
  (``sharpness`` is the slope per metre at the boundary). The update ``P - s U S^-1 U^T =
  (1 - s) P + s P_Joseph`` is a convex combination of two PSD matrices (PSD for every ``s`` in
  [0, 1]) and is exact at ``s`` in {0, 1}, i.e. equals the numpy filter (``visible = d^2 <=
  r^2``) wherever the sigmoid saturates. ``sigmoid(z) = (1 + tanh(z/2)) / 2`` is exactly 0 or 1
  in floating point once ``|z| > ~40``, so a large sharpness reproduces the numpy model to
  round-off (``tests/test_symbolic.py``).
* caveat: the sigmoid's tail leaks information -- a landmark 0.3 m beyond the range still gets
  ``s = 0.05`` at sharpness 10, i.e. a measurement with ~4.5x the noise std, and the trace term
  sums that over hundreds of steps, so the smoothed cost flatters a plan. Gradient planners
  therefore judge plans with the numpy model (they score iterates). The alternative
  ``sensing="smoothstep"`` (a cubic step of the same slope, exactly 0 / 1 beyond
  ``3 / sharpness`` m of the boundary) has no tail.
* a sighting whose weight is below ``skip_below`` (default 1e-12) is skipped -- its update, at
  most ``skip_below`` times a full one, is dropped: the CasADi graph does not compute it nor its
  derivative (an ``if_else`` with short-circuit), the torch rollout gives it weight 0. Only the
  few targets near a robot cost anything.
* segment membership: ``a(t) = a_1 + sum_{i<S} (a_{i+1} - a_i) sigmoid(time_sharpness (t - e_i))``
  with ``e_i`` the segment ends (stick breaking, :func:`segment_ends`); a step takes its mean
  over ``[t_k, t_{k+1}]``, a softplus difference (:func:`step_accelerations`), where the exact
  map takes the mean of the piecewise-constant ``a(t)``. ``time_sharpness`` (1/s) defaults to
  ``sharpness * min_r V_r``: the same blur of ``1/sharpness`` metres, measured along the path.
  Without it the cost would be piecewise constant in the durations (zero gradient).

Cost (:func:`cost_terms`, the numpy cost's weights)::

    goal_weight sum_r ||p*_r - p_r(T)||^2 + uncertainty + 1/2 control_weight sum_k omega_k^2 dt
    uncertainty = cost.symbolic_uncertainty(P_T, sum_k [trace(P_k|k) - trace(P_k|k-1)], scenario)

with ``omega_k`` the step's mean rate; e.g. ``w_trace trace(P_T)`` (terminal_trace), ``w_info
sum_k [...]`` (information_gain), ``w_logdet log det P_T`` (log_det). The torch rollout passes
the batched ``(K, n, n)`` covariance and ``(K,)`` gains; the built-in costs take both.

Obstacles are not in the cost (the numpy cost makes a plan that enters a safety circle
infinite): the clearances ``(x_r(t_k) - c_x)^2 + (y_r(t_k) - c_y)^2 >= (radius +
safety_margin)^2`` (:func:`clearance_sq`) for every robot and obstacle at steps ``k = stride, 2
stride, ..., N`` (and ``N``, :attr:`~activeslam.planning.symbolic.SymbolicCore.constraint_steps`)
are IPOPT's and SCP's constraints, and torch_adam's penalty as the summed squared shortfall.

``tests/test_symbolic.py`` checks the CasADi rollout against the numpy model at sharp smoothing,
``tests/test_torch_adam.py`` the torch rollout against the CasADi one.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from activeslam.core.arrays import Array, Namespace, index_like, to_numpy
from activeslam.model import equations as model
from activeslam.model.controls import PiecewiseAcceleration
from activeslam.model.scenario import Obstacle

#: the sharpness-independent symbolic model, :class:`activeslam.planning.symbolic.SymbolicCore`
#: (a layer above this one, so typed structurally: ``controls_map``, ``R``, ``S``, ``N``, ...)
CoreLike = Any


# --------------------------------------------------------------------- one step's maths
def segment_ends(fractions: Sequence[Array], controls_map: PiecewiseAcceleration) -> list[Array]:
    """The ends ``e_i`` of segments ``1..S-1`` from their stick-breaking fractions ``v_i``
    (:meth:`activeslam.model.controls.PiecewiseAcceleration.split`): segment ``i`` takes
    ``min_duration`` plus the fraction ``v_i`` of the free time left.
    """
    left, end = controls_map.free_time, 0.0
    ends: list[Array] = []
    for v in fractions:
        free = v * left
        left = left - free
        end = end + controls_map.min_duration + free
        ends.append(end)
    return ends


def step_accelerations(
    xp: Namespace,
    params: Sequence[Array],
    controls_map: PiecewiseAcceleration,
    t0: Array,
    t1: Array,
    time_sharpness: Array,
) -> Array:
    """One robot's smoothed mean step accelerations ``a_k`` (see the module).

    ``params`` are the robot's ``2S - 1`` plan parameters ``(v_1, a_1, ..., v_{S-1}, a_{S-1},
    a_S)`` as components broadcasting against the step start and end times ``t0``, ``t1``.
    The mean over ``[t_k, t_{k+1}]`` of ``sigmoid(s (t - e))`` is ``(softplus(s (t_{k+1} - e)) -
    softplus(s (t_k - e))) / (s dt)``, which tends to the exact overlap fraction
    ``(max(t_{k+1} - e, 0) - max(t_k - e, 0)) / dt`` as ``s -> inf``.
    """
    S = controls_map.segments
    acc = [params[2 * i + 1] for i in range(S - 1)] + [params[2 * S - 2]]
    ends = segment_ends([params[2 * i] for i in range(S - 1)], controls_map)
    a = acc[0] + 0.0 * t0
    for i, e in enumerate(ends):
        frac = (
            model.softplus(xp, time_sharpness * (t1 - e))
            - model.softplus(xp, time_sharpness * (t0 - e))
        ) / (time_sharpness * controls_map.dt)
        a = a + frac * (acc[i + 1] - acc[i])
    return a


def pose_step(
    xp: Namespace,
    x: Array,
    y: Array,
    phi: Array,
    omega: Array,
    acc: Array,
    speed: Array,
    dt: float,
) -> tuple[tuple[Array, Array, Array], Array, Array]:
    """``((x', y', phi'), omega', omega_mean)``: the pose step at the step's mean turn rate
    ``omega_mean = omega + acc dt / 2`` (:func:`activeslam.model.equations.motion`) and
    ``omega' = omega + acc dt``.
    """
    omega_mean = omega + 0.5 * dt * acc
    return model.motion(xp, x, y, phi, speed, omega_mean, dt), omega + acc * dt, omega_mean


def prediction(
    xp: Namespace,
    phi: Array,
    speed: Array,
    dt: float,
    wheel_base: float,
    var1: Array,
    var2: Array,
) -> tuple[tuple[Array, Array], tuple[tuple[Array, ...], ...]]:
    """What ``Phi P Phi^T + Q`` needs at the pre-step heading ``phi``: the off-identity entries
    ``(dx'/dphi, dy'/dphi)`` of the robot block of ``Phi`` and the 3x3 entries of its ``Q``
    (``var = sigma_c^2 dt``, eqs. 11, 17, 18).
    """
    return (
        model.motion_jacobian(xp, phi, speed, dt),
        model.process_noise(model.noise_gain(xp, phi, wheel_base), var1, var2),
    )


def sighting_geometry(
    xs: Sequence[Array],
    ys: Sequence[Array],
    phis: Sequence[Array],
    landmarks: np.ndarray,
    pair: Sequence[int] | np.ndarray,
) -> tuple[Array, Array, Array]:
    """The observer's heading and the target offset ``(phi_r, dx, dy) = (phi_r, p_t - p_r)`` of
    the sighting ``pair = (observer, target)`` (a target index ``>= R`` is landmark ``t - R``;
    ``xs[r], ys[r], phis[r]`` the robots' pose components, ``landmarks (L, 2)``).
    """
    obs, tgt = (int(v) for v in pair)
    R = len(xs)
    if tgt < R:
        tx, ty = xs[tgt], ys[tgt]
    else:
        tx, ty = float(landmarks[tgt - R, 0]), float(landmarks[tgt - R, 1])
    return phis[obs], tx - xs[obs], ty - ys[obs]


def sighting_weight(
    xp: Namespace, sensing: str, sharpness: Array, dx: Array, dy: Array, sensing_range: float
) -> Array:
    """``s_j = weight(sharpness * margin_j)`` of a target offset ``(dx, dy)``; ``sensing`` names
    the weight in :data:`activeslam.model.equations.SENSING_WEIGHTS`.
    """
    margin = model.sensing_margin(dx, dy, sensing_range)  # ~ r - d, m
    return model.SENSING_WEIGHTS[sensing](xp, sharpness * margin)


def sighting_update(
    xp: Namespace,
    P: Array,
    u0: Array,
    u1: Array,
    s00: Array,
    s01: Array,
    s10: Array,
    s11: Array,
    weight: Array,
) -> Array:
    """``P - s_j U S^-1 U^T`` from the columns ``u0, u1`` of ``U = P H_j^T`` and the entries of
    ``S = H_j P H_j^T + R_j`` (eq. 28): ``U S^-1 = (g0, g1)`` by the 2x2 adjugate, with the
    weight folded into the gains, ``P - g0 u0^T - g1 u1^T``.
    """
    c = weight / (s00 * s11 - s01 * s10)
    g0 = c * (s11 * u0 - s10 * u1)
    g1 = c * (s00 * u1 - s01 * u0)
    return P - (g0 @ xp.matrix_transpose(u0) + g1 @ xp.matrix_transpose(u1))


def goal_distance_sq(xs: Sequence[Array], ys: Sequence[Array], targets: np.ndarray) -> Array:
    """``sum_r ||p*_r - p_r||^2`` of the robots' final positions (components ``xs[r]``,
    ``ys[r]``) and targets ``(R, 2)``.
    """
    total: Array = 0.0
    for r, (x, y) in enumerate(zip(xs, ys, strict=True)):
        total = total + (x - float(targets[r, 0])) ** 2 + (y - float(targets[r, 1])) ** 2
    return total


def cost_terms(
    core: CoreLike, goal_sq: Array, P: Array, information_gain: Array, control_sq: Array
) -> tuple[Array, Array, Array, Array]:
    """``(total, goal, uncertainty, control)`` with the cost's weights and its own symbolic
    uncertainty term (``core``: the :class:`~activeslam.planning.symbolic.SymbolicCore`).
    """
    goal = core.goal_weight * goal_sq
    uncertainty = core.symbolic_uncertainty(P, information_gain, core.scenario)
    control = 0.5 * core.control_weight * control_sq
    return goal + uncertainty + control, goal, uncertainty, control


def constraint_steps(horizon_steps: int, stride: int) -> np.ndarray:
    """The steps whose clearances are constrained: ``stride, 2 stride, ...`` and the last."""
    steps = list(range(stride, horizon_steps + 1, stride))
    if not steps or steps[-1] != horizon_steps:
        steps.append(horizon_steps)
    return np.array(steps)


def clearance_sq(x: Array, y: Array, obstacle: Obstacle) -> Array:
    """Squared distance of ``(x, y)`` to the obstacle's centre, m^2: constrained to be at least
    :func:`clearance_bound`.
    """
    dx, dy = x - float(obstacle.center[0]), y - float(obstacle.center[1])
    return dx * dx + dy * dy


def clearance_bound(obstacle: Obstacle, safety_margin: float) -> float:
    """``(radius + safety_margin)^2``, m^2: the least :func:`clearance_sq` outside the safety
    circle.
    """
    return (obstacle.radius + safety_margin) ** 2


# ---------------------------------------------------------------- the batched torch loop
def _torch_namespace(like: Array) -> Namespace:
    from array_api_compat import array_namespace

    return array_namespace(like)


def accelerations(xp: Namespace, core: CoreLike, thetas: Array, time_sharpness: float) -> Array:
    """Smoothed mean step accelerations ``(K, R, N)`` of plans ``thetas (K, m)``
    (:func:`step_accelerations` per robot).
    """
    ctl, S, N = core.controls_map, core.S, core.N
    kw = {"dtype": thetas.dtype, "device": thetas.device}
    t0 = xp.asarray(np.arange(N) * ctl.dt, **kw)
    t1 = xp.asarray(np.arange(1, N + 1) * ctl.dt, **kw)
    width = 2 * S - 1
    return xp.stack(
        [
            step_accelerations(
                xp,
                [thetas[:, width * r + i, None] for i in range(width)],
                ctl,
                t0,
                t1,
                time_sharpness,
            )
            for r in range(core.R)
        ],
        axis=1,
    )


def rollout(
    core: CoreLike, thetas: Array, sharpness: float, time_sharpness: float
) -> tuple[Array, Array, dict[str, Array]]:
    """``(total (K,), violation (K,), terms)`` of the smoothed problem for plans ``thetas``.

    ``thetas`` is a float64 torch tensor ``(K, m)`` (differentiable); ``terms`` holds
    ``goal``, ``uncertainty``, ``control``, ``trace``, ``information_gain`` ``(K,)``, ``cov``
    ``(K, n, n)`` and ``poses`` ``(K, R, 3)`` at ``T``.

    The mean path does not depend on the covariance, so it is rolled out first and everything
    that depends on the path alone -- ``Phi`` and ``Q`` of every step, every sighting's weight
    and Jacobian -- is evaluated for all steps at once; the step loop is then the covariance
    recursion only, and visits only the sightings some plan weighs above ``skip_below`` (one
    host transfer for the whole horizon). The recursion is the CasADi graph's; sums over
    steps are taken in another order (round-off), and ``P`` is mirrored once per step with
    sightings (the graph keeps the lower triangle).
    """
    xp = _torch_namespace(thetas)
    system, sc = core.system, core.scenario
    R, n, N, dt = core.R, core.n, core.N, system.dt
    K = thetas.shape[0]
    kw = {"dtype": thetas.dtype, "device": thetas.device}
    acc = accelerations(xp, core, thetas, time_sharpness)  # (K, R, N)

    def const(a):  # a (read-only) numpy constant as a tensor next to thetas
        return xp.asarray(np.array(a, dtype=float), **kw)

    # the mean path: xs, ys, phis (K, N + 1, R), column k the poses at t_k
    start = const(sc.starts)  # (R, 3)
    zeros_kr = xp.zeros((K, R), **kw)
    x, y, phi = start[:, 0] + zeros_kr, start[:, 1] + zeros_kr, start[:, 2] + zeros_kr
    omega = const(core.controls_map.initial_omega) + zeros_kr
    speed = const(core.speeds)
    path, omega_means = [(x, y, phi)], []
    for k in range(N):
        (x, y, phi), omega, omega_mean = pose_step(xp, x, y, phi, omega, acc[:, :, k], speed, dt)
        path.append((x, y, phi))
        omega_means.append(omega_mean)
    xs, ys, phis = (xp.stack([p[i] for p in path], axis=1) for i in range(3))
    omega_means = xp.stack(omega_means, axis=1)  # (K, N, R)

    # Phi and Q of every step at its pre-step heading; Phi = I + E, E nonzero at (x_r, phi_r),
    # (y_r, phi_r): Phi P Phi^T is one row and one column update (as the structured EKF)
    var = const(system.wheel_increment_var)  # (R, 2)
    (a, b), q = prediction(xp, phis[:, :-1], speed, dt, system.wheel_base, var[:, 0], var[:, 1])
    coef = xp.concat([a, b], axis=-1)  # (K, N, 2R): rows / columns x_r then y_r
    # per-step pieces as lists (one unbind each, rather than a slice per step and use)
    coef_rows, coef_cols = coef[..., :, None].unbind(1), coef[..., None, :].unbind(1)
    robot = np.arange(R)
    ixy = index_like(np.concatenate([3 * robot, 3 * robot + 1]), thetas)
    iphi2 = index_like(np.concatenate([3 * robot + 2, 3 * robot + 2]), thetas)
    # flat positions of the 3x3 robot blocks, ordered (i, j, r) as q_vals
    q_index = index_like(
        np.array(
            [(3 * r + i) * n + 3 * r + j for i in range(3) for j in range(3) for r in range(R)]
        ),
        thetas,
    )
    q_vals = (
        xp.stack([xp.broadcast_to(q[i][j], (K, N, R)) for i in range(3) for j in range(3)], axis=2)
        .reshape(K, N, 9 * R)
        .unbind(1)
    )

    # every sighting's weight at the post-step pose of the sensing steps; the Jacobians of those
    # some plan weighs (the only ones the loop applies)
    pairs = system.pairs
    sensing = index_like(np.flatnonzero(system.sensing_steps(N)) + 1, thetas)
    post = [[v[:, sensing, r] for r in range(R)] for v in (xs, ys, phis)]  # (K, sensing steps)
    post3 = (post[0], post[1], post[2])  # three components, a fixed number of arguments
    phi_obs, dx, dy = (
        xp.stack(v, axis=-1)
        for v in zip(
            *[sighting_geometry(*post3, system.landmarks, pair) for pair in pairs], strict=True
        )
    )
    w = sighting_weight(xp, core.sensing, sharpness, dx, dy, system.sensing_range)  # (K, ., J)
    if core.skip_below > 0:
        w = xp.where(w >= core.skip_below, w, 0.0)
    active = np.argwhere(to_numpy(xp.any(w > 0, axis=0)))  # (M, 2): (sensing index, j)
    steps_of = np.flatnonzero(system.sensing_steps(N))[active[:, 0]]
    at = [index_like(active[:, i], thetas) for i in range(2)]
    rows = model.relative_position_jacobian(
        xp, phi_obs[:, at[0], at[1]], dx[:, at[0], at[1]], dy[:, at[0], at[1]]
    )
    H = xp.stack([xp.stack(row, axis=-1) for row in rows], axis=-2)  # (K, M, 2, 5)
    # dense over the state (zeros off the five columns): U = P H^T and H U are one matmul each
    columns = np.array([system.measurement_columns(j) for j in active[:, 1]], dtype=np.int64)
    H = xp.zeros((K, H.shape[1], 2, n), **kw).scatter(
        -1, xp.broadcast_to(index_like(columns.reshape(-1, 1, 5), thetas), H.shape), H
    )
    H, HT = H.unbind(1), xp.matrix_transpose(H).unbind(1)
    w_act = w[:, at[0], at[1]][..., None, None].unbind(1)  # M of (K, 1, 1)
    noise = [const(system.measurement_noise(j)) for j in range(len(pairs))]
    updates_at: dict[int, list[int]] = {}
    for m, k in enumerate(steps_of):
        updates_at.setdefault(int(k), []).append(m)

    P = const(sc.prior_cov()) + xp.zeros((K, n, n), **kw)
    ig = xp.zeros(K, **kw)
    for k in range(N):
        P = P.index_add(1, ixy, coef_rows[k] * P[:, iphi2, :])
        P = P.index_add(2, ixy, coef_cols[k] * P[:, :, iphi2])
        P = P.reshape(K, n * n).index_add(1, q_index, q_vals[k]).reshape(K, n, n)
        if k not in updates_at:  # no sighting: P unchanged, no information gained
            continue
        trace_pred = xp.linalg.trace(P)
        for m in updates_at[k]:
            j = int(active[m, 1])
            U = P @ HT[m]  # P H^T, (K, n, 2)
            Sm = (H[m] @ U + noise[j]).reshape(K, 4, 1, 1).unbind(1)
            u0, u1 = U.split(1, dim=-1)
            s00, s01, s10, s11 = Sm
            P = sighting_update(xp, P, u0, u1, s00, s01, s10, s11, w_act[m])
        P = 0.5 * (P + P.mT)  # the updates' round-off asymmetry, removed
        ig = ig + xp.linalg.trace(P) - trace_pred

    violation = xp.zeros(K, **kw)
    checked = index_like(np.asarray(core.constraint_steps), thetas)
    for obstacle in sc.obstacle_list:
        d2 = clearance_sq(xs[:, checked], ys[:, checked], obstacle)  # (K, steps, R)
        short = xp.clip(clearance_bound(obstacle, sc.safety_margin) - d2, 0.0, None)  # m^2
        violation = violation + xp.sum(short * short, axis=(1, 2))
    goal_sq = goal_distance_sq(
        [xs[:, -1, r] for r in range(R)], [ys[:, -1, r] for r in range(R)], sc.targets
    )
    control_sq = xp.sum(omega_means * omega_means, axis=(1, 2)) * dt
    try:
        total, goal, uncertainty, control = cost_terms(core, goal_sq, P, ig, control_sq)
    except (TypeError, NotImplementedError, AttributeError) as exc:
        raise ValueError(
            f"cost: {type(core.cost).__name__}.symbolic_uncertainty does not accept a batched "
            "torch covariance (K, n, n); the torch rollout (optimizer=torch_adam) needs it to, "
            "as the built-in costs' do"
        ) from exc
    terms = {
        "goal": goal,
        "uncertainty": uncertainty,
        "control": control,
        "trace": xp.linalg.trace(P),
        "information_gain": ig,
        "cov": P,
        "poses": xp.stack([xs[:, -1], ys[:, -1], phis[:, -1]], axis=-1),
    }
    return total, violation, terms
