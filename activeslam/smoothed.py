"""The smoothed belief rollout of :mod:`activeslam.symbolic`, batched over plans on torch tensors.

The CasADi form gives IPOPT and SCP one plan's cost and its gradient. A batched gradient planner
(``optimizer=torch_adam``) wants the same smoothed cost for K plans at once, differentiated by
torch autograd. This module is that rollout, step for step the recursion of
:class:`~activeslam.symbolic.SymbolicCore` (its docstring has the maths), with the model's
equations from :mod:`activeslam.model` -- the ones the numpy filters and the CasADi graph call:

* the smoothed step accelerations (stick-breaking segment ends, softplus step means);
* per step: the pose step at the step's mean turn rate, ``P = Phi P Phi^T + Q`` at the pre-step
  pose; at a sensing step, for each sighting ``j`` in ``system.pairs`` order, its weight
  ``s_j = weight(sharpness * margin_j)`` at the post-step pose (zero below ``skip_below``,
  as the CasADi graph skips it) and ``P = P - s_j U S^-1 U^T``;
* the cost's own ``symbolic_uncertainty`` of the final covariance and the information gain
  (it must accept a ``(K, n, n)`` torch tensor; the built-in costs do), the goal and control
  terms with the cost's weights;
* obstacle clearances at :attr:`~activeslam.symbolic.SymbolicCore.constraint_steps`, as the
  summed squared violation of ``(x - c)^2 + (y - c)^2 >= (radius + safety_margin)^2``.

``tests/test_torch_adam.py`` checks it against the CasADi terms of the same plans.
"""

from __future__ import annotations

import numpy as np

from activeslam import model
from slambase.arrays import index_like, to_numpy


def _torch_namespace(like):
    from array_api_compat import array_namespace

    return array_namespace(like)


def accelerations(xp, core, thetas, time_sharpness):
    """Smoothed mean step accelerations ``(K, R, N)`` of plans ``thetas (K, m)``
    (:meth:`activeslam.symbolic.SymbolicCore.accelerations`, batched)."""
    ctl, R, S, N = core.controls_map, core.R, core.S, core.N
    kw = {"dtype": thetas.dtype, "device": thetas.device}
    t0 = xp.asarray(np.arange(N) * ctl.dt, **kw)
    t1 = xp.asarray(np.arange(1, N + 1) * ctl.dt, **kw)
    rows = []
    for r in range(R):
        block = thetas[:, (2 * S - 1) * r: (2 * S - 1) * (r + 1)]
        acc = xp.stack([block[:, 2 * i + 1] for i in range(S - 1)] + [block[:, 2 * S - 2]],
                       axis=1)  # (K, S)
        a_t = acc[:, :1] + xp.zeros((thetas.shape[0], N), **kw)
        if S > 1:
            left, ends, end = ctl.free_time, [], 0.0
            for i in range(S - 1):
                free = block[:, 2 * i] * left
                left = left - free
                end = end + ctl.min_duration + free
                ends.append(end)
            e = xp.stack(ends, axis=1)[:, None, :]  # (K, 1, S-1)
            z1 = time_sharpness * (t1[None, :, None] - e)
            z0 = time_sharpness * (t0[None, :, None] - e)
            frac = (model.softplus(xp, z1) - model.softplus(xp, z0)) / (time_sharpness * ctl.dt)
            a_t = a_t + (frac @ (acc[:, 1:] - acc[:, :-1])[:, :, None])[..., 0]
        rows.append(a_t)
    return xp.stack(rows, axis=1)


def rollout(core, thetas, sharpness: float, time_sharpness: float):
    """``(total (K,), violation (K,), terms)`` of the smoothed problem for plans ``thetas``.

    ``thetas`` is a float64 torch tensor ``(K, m)`` (differentiable); ``terms`` holds
    ``goal``, ``uncertainty``, ``control``, ``trace``, ``information_gain`` ``(K,)``, ``cov``
    ``(K, n, n)`` and ``poses`` ``(K, R, 3)`` at ``T``.
    """
    xp = _torch_namespace(thetas)
    system, sc = core.system, core.scenario
    R, n, N, dt = core.R, core.n, core.N, system.dt
    K = thetas.shape[0]
    kw = {"dtype": thetas.dtype, "device": thetas.device}
    acc = accelerations(xp, core, thetas, time_sharpness)  # (K, R, N)

    def const(a):  # a (read-only) numpy constant as a tensor next to thetas
        return xp.asarray(np.array(a, dtype=float), **kw)

    start = const(sc.starts)  # (R, 3)
    px = start[:, 0] + xp.zeros((K, R), **kw)
    py = start[:, 1] + xp.zeros((K, R), **kw)
    phi = start[:, 2] + xp.zeros((K, R), **kw)
    omega = const(core.controls_map.initial_omega) + xp.zeros((K, R), **kw)
    speed = const(core.speeds)
    var = const(system.wheel_increment_var)  # (R, 2)
    P = const(sc.prior_cov()) + xp.zeros((K, n, n), **kw)
    ig = xp.zeros(K, **kw)
    csq = xp.zeros(K, **kw)
    lms_x, lms_y = const(system.landmarks[:, 0]), const(system.landmarks[:, 1])
    zeros_kl = xp.zeros((K, system.n_landmarks), **kw)
    pairs = system.pairs
    obs, tgt = index_like(np.array(pairs[:, 0]), P), index_like(np.array(pairs[:, 1]), P)
    noise = [const(system.measurement_noise(j)) for j in range(len(pairs))]
    cols = [index_like(system.measurement_columns(j), P) for j in range(len(pairs))]
    sensing = system.sensing_steps(N)
    weight_fn = model.SENSING_WEIGHTS[core.sensing]
    checked = {int(k) for k in core.constraint_steps}
    obstacles = sc.obstacle_list
    violation = xp.zeros(K, **kw)
    robot = np.arange(R)
    ix, iy, iphi = (index_like(3 * robot + i, P) for i in range(3))
    # flat positions of the 3x3 robot blocks, ordered (i, l, r) as q_vals below
    q_index = index_like(np.array([(3 * r + i) * n + 3 * r + l for i in range(3)
                                   for l in range(3) for r in range(R)]), P)
    zeros_kr = xp.zeros((K, R), **kw)
    for k in range(N):
        omega_mean = omega + 0.5 * dt * acc[:, :, k]
        # predict at the pre-step pose, eq. (11)
        a, b = model.motion_jacobian(xp, phi, speed, dt)  # (K, R)
        q = model.process_noise(model.noise_gain(xp, phi, system.wheel_base),
                                var[:, 0], var[:, 1])
        # Phi = I + E, E nonzero at (x_r, phi_r), (y_r, phi_r): Phi P Phi^T by row and column
        # updates (as the structured EKF), then Q onto the robot blocks; all out of place
        rows_phi = P[:, iphi, :]
        P = P.index_add(1, ix, a[:, :, None] * rows_phi).index_add(1, iy, b[:, :, None] * rows_phi)
        cols_phi = P[:, :, iphi]
        P = P.index_add(2, ix, a[:, None, :] * cols_phi).index_add(2, iy, b[:, None, :] * cols_phi)
        q_vals = xp.stack([q[i][l] + zeros_kr for i in range(3) for l in range(3)], axis=1)
        P = P.reshape(K, n * n).index_add(1, q_index, q_vals.reshape(K, 9 * R)).reshape(K, n, n)
        px, py, phi = model.motion(xp, px, py, phi, speed, omega_mean, dt)
        trace_pred = xp.linalg.trace(P)
        if sensing[k]:
            # every sighting's geometry and weight at once; then the sequential updates
            tx = xp.concat([px, lms_x + zeros_kl], axis=1)[:, tgt]  # (K, J)
            ty = xp.concat([py, lms_y + zeros_kl], axis=1)[:, tgt]
            dx, dy = tx - px[:, obs], ty - py[:, obs]
            w = weight_fn(xp, sharpness * model.sensing_margin(dx, dy, system.sensing_range))
            if core.skip_below > 0:  # skipped, as in the CasADi graph
                w = xp.where(w >= core.skip_below, w, 0.0)
            rows = model.relative_position_jacobian(xp, phi[:, obs], dx, dy)
            H_all = xp.stack([xp.stack(row, axis=-1) for row in rows], axis=-2)  # (K, J, 2, 5)
            for j in np.flatnonzero(to_numpy(xp.any(w > 0, axis=0))):
                Hs = H_all[:, j]
                U = P[:, :, cols[j]] @ Hs.mT  # P H^T, (K, n, 2)
                Sm = Hs @ U[:, cols[j], :] + noise[j]
                s00, s01, s10, s11 = Sm[:, 0, 0], Sm[:, 0, 1], Sm[:, 1, 0], Sm[:, 1, 1]
                inv_det = 1.0 / (s00 * s11 - s01 * s10)
                Sinv = xp.stack([s11, -s01, -s10, s00], axis=-1).reshape(K, 2, 2) \
                    * inv_det[:, None, None]
                P = P - (w[:, j, None, None] * (U @ Sinv)) @ U.mT
                P = 0.5 * (P + P.mT)
        ig = ig + xp.linalg.trace(P) - trace_pred
        csq = csq + xp.sum(omega_mean * omega_mean, axis=1) * dt
        omega = omega + acc[:, :, k] * dt
        if k + 1 in checked:
            for obs_ in obstacles:
                d2 = (px - float(obs_.center[0])) ** 2 + (py - float(obs_.center[1])) ** 2
                short = xp.clip((obs_.radius + sc.safety_margin) ** 2 - d2, 0.0, None)  # m^2
                violation = violation + xp.sum(short * short, axis=1)
    targets = const(sc.targets)
    goal = core.goal_weight * xp.sum((px - targets[:, 0]) ** 2 + (py - targets[:, 1]) ** 2, axis=1)
    try:
        uncertainty = core.symbolic_uncertainty(P, ig, sc)
    except (TypeError, NotImplementedError, AttributeError) as exc:
        raise ValueError(
            f"cost: {type(core.cost).__name__}.symbolic_uncertainty does not accept a batched "
            "torch covariance (K, n, n); the torch rollout (optimizer=torch_adam) needs it to, "
            "as the built-in costs' do") from exc
    control = 0.5 * core.control_weight * csq
    total = goal + uncertainty + control
    terms = {"goal": goal, "uncertainty": uncertainty, "control": control,
             "trace": xp.linalg.trace(P), "information_gain": ig, "cov": P,
             "poses": xp.stack([px, py, phi], axis=-1)}
    return total, violation, terms
