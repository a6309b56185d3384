"""Compiled belief rollout for the EKF and the Joseph EKF (numba, parallel over samples).

:func:`activeslam.rollout.simulate` runs K rollouts step by step over the whole batch: every
step touches all K covariances (``K n^2`` doubles, far more than a core's cache at K = 200), so
the batched numpy path streams the covariances through memory several times per step and pays
Python overhead per sighting. This kernel turns the loops around: each thread takes one sample
and runs it through a block of time steps, so that sample's ``n x n`` covariance (15 kB at
n = 43) stays in the L1/L2 cache for the whole block, and the samples are spread over the cores
with ``prange``. The arithmetic is the structured path of :mod:`estimators.ekf`, operation for
operation in the same order, so the kernel reproduces the numpy reference to round-off
(``tests/test_kernel.py`` checks 1e-12):

* predict, eq. (11): ``Phi P Phi^T + Q`` as the row and then column updates of the ``x_r, y_r``
  rows/columns with the heading rows/columns, ``Q_r = g0 diag(var_r) g0^T`` added to each robot
  block (``var_r`` = :attr:`~activeslam.system.System.wheel_increment_var`, the variance of the
  per-step wheel-travel increment; ``g0`` the eq. (18) matrix without ``dt``), and the robot-robot
  block symmetrised;
* per visible sighting, in ``system.pairs`` order, with ``H`` at the current mean (eq. 12/28):
  ``U^T = H P`` from the five touched rows, ``S = H U + R_j``; standard form
  ``P - V V^T`` with ``V^T = L^-1 U^T`` (closed-form 2x2 Cholesky of ``S``; the gain form
  ``P - (K U^T + U K^T)/2`` if ``S`` is not positive definite); Joseph form
  ``P + K Z^T + Z K^T`` with ``Z = K S / 2 - U``. Both corrections are computed entry by entry
  from commuting products, so ``P`` stays exactly symmetric, as in the reference.

The noise is not drawn here: the caller passes the standard-normal draws of a block of steps in
the reference's order (per step: wheel increments ``(K, R, 2)``, then measurement noise
``(K, J, 2)``), so the noisy results match the numpy path too. In the noise-free mode the truth
and the estimate coincide (the maximum-likelihood measurements give zero residuals), so only the
covariance is propagated and the mean is the noise-free trajectory.

Compiled once with ``cache=True`` (the machine code is stored next to this module in
``__pycache__`` and loaded on later imports); every argument has one fixed dtype so there is a
single signature.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, parallel=True, fastmath=False, nogil=True)
def rollout_block(P, m, truth, controls, wheel_std, wheel_var, noise_w, noise_v, noisy, sense,
                  cols, meas_var, meas_std, robot_target, dt, alpha, range2, centers, radii,
                  joseph, lm_sight, rb_sight, mutual, info_gain, min_clear):
    """Advance K rollouts through ``controls.shape[1]`` steps, in place.

    Args (K samples, B steps in this block, R robots, J sightings, n states, O obstacles):
        P: ``(K, n, n)`` covariances (exactly symmetric), updated in place.
        m: ``(K, n)`` estimated means, updated in place.
        truth: ``(K, n)`` true states, updated in place (ignored, and left as is, when not
            ``noisy``: the truth is then ``m``).
        controls: ``(K, B, R, 2)`` ``(V, omega)``.
        wheel_std, wheel_var: ``(R, 2)`` std and variance of the per-step wheel increments.
        noise_w, noise_v: ``(B, K, R, 2)`` and ``(B, K, J, 2)`` standard-normal draws (any
            shape when not ``noisy``).
        noisy: bool, simulate process and measurement noise.
        sense: ``(B,)`` bool, take the measurements after step ``b`` (predict only otherwise).
        cols: ``(J, 5)`` int64 touched state columns of each sighting.
        meas_var, meas_std: ``(J, 2)`` measurement noise variance / std of each sighting.
        robot_target: ``(J,)`` bool, the target of sighting ``j`` is a robot.
        dt, alpha, range2: step, wheel base, squared sensing range.
        centers, radii: ``(O, 2)``, ``(O,)`` obstacles (for the clearance).
        joseph: bool, Joseph-form covariance update.
        lm_sight, rb_sight, mutual: ``(K,)`` int64 accumulators; info_gain, min_clear ``(K,)``.
    """
    K, n = m.shape
    B, R = controls.shape[1], controls.shape[2]
    J = cols.shape[0]
    O = radii.shape[0]
    for k in prange(K):
        Pk = P[k]
        mk = m[k]
        tk = truth[k] if noisy else m[k]
        a = np.empty(R)
        b = np.empty(R)
        vis = np.empty(J, dtype=np.bool_)
        Ut = np.empty((2, n))
        Gt = np.empty((2, n))
        Zt = np.empty((2, n))
        for s in range(B):
            # ---------------- motion of the truth (noisy: + g0 delta) and predict of the mean
            if noisy:
                for r in range(R):
                    V = controls[k, s, r, 0]
                    om = controls[k, s, r, 1]
                    phi = tk[3 * r + 2]
                    c = np.cos(phi)
                    sn = np.sin(phi)
                    d0 = noise_w[s, k, r, 0] * wheel_std[r, 0]
                    d1 = noise_w[s, k, r, 1] * wheel_std[r, 1]
                    x = tk[3 * r] + V * c * dt
                    y = tk[3 * r + 1] + V * sn * dt
                    h = tk[3 * r + 2] + om * dt
                    tk[3 * r] = x + (0.5 * c * d0 + 0.5 * c * d1)
                    tk[3 * r + 1] = y + (0.5 * sn * d0 + 0.5 * sn * d1)
                    tk[3 * r + 2] = h + ((1.0 / alpha) * d0 + (-1.0 / alpha) * d1)
            for r in range(R):
                V = controls[k, s, r, 0]
                phi = mk[3 * r + 2]
                a[r] = -V * np.sin(phi) * dt
                b[r] = V * np.cos(phi) * dt
            # covariance propagation (Jacobian and Q at the prior mean), then the mean
            for r in range(R):
                ix, iy, ip = 3 * r, 3 * r + 1, 3 * r + 2
                for i in range(n):
                    Pk[ix, i] += a[r] * Pk[ip, i]
                    Pk[iy, i] += b[r] * Pk[ip, i]
            for r in range(R):
                ix, iy, ip = 3 * r, 3 * r + 1, 3 * r + 2
                for i in range(n):
                    Pk[i, ix] += a[r] * Pk[i, ip]
                    Pk[i, iy] += b[r] * Pk[i, ip]
            for r in range(R):
                phi = mk[3 * r + 2]
                g00 = 0.5 * np.cos(phi)
                g10 = 0.5 * np.sin(phi)
                g20 = 1.0 / alpha
                g21 = -1.0 / alpha
                v0 = wheel_var[r, 0]
                v1 = wheel_var[r, 1]
                o = 3 * r
                # Q = g0 diag(v) g0^T, g0 = [[g00, g00], [g10, g10], [g20, g21]]
                Pk[o, o] += g00 * v0 * g00 + g00 * v1 * g00
                q01 = g00 * v0 * g10 + g00 * v1 * g10
                q02 = g00 * v0 * g20 + g00 * v1 * g21
                q12 = g10 * v0 * g20 + g10 * v1 * g21
                Pk[o, o + 1] += q01
                Pk[o + 1, o] += q01
                Pk[o, o + 2] += q02
                Pk[o + 2, o] += q02
                Pk[o + 1, o + 1] += g10 * v0 * g10 + g10 * v1 * g10
                Pk[o + 1, o + 2] += q12
                Pk[o + 2, o + 1] += q12
                Pk[o + 2, o + 2] += g20 * v0 * g20 + g21 * v1 * g21
            nr = 3 * R
            for i in range(nr):
                for jj in range(i + 1, nr):
                    v = 0.5 * (Pk[i, jj] + Pk[jj, i])
                    Pk[i, jj] = v
                    Pk[jj, i] = v
            for r in range(R):
                V = controls[k, s, r, 0]
                om = controls[k, s, r, 1]
                phi = mk[3 * r + 2]
                mk[3 * r] += V * np.cos(phi) * dt
                mk[3 * r + 1] += V * np.sin(phi) * dt
                mk[3 * r + 2] += om * dt
            # ---------------- clearance of the true robots
            for r in range(R):
                for o in range(O):
                    dx = tk[3 * r] - centers[o, 0]
                    dy = tk[3 * r + 1] - centers[o, 1]
                    d = np.sqrt(dx * dx + dy * dy) - radii[o]
                    min_clear[k] = min(min_clear[k], d)
            if not sense[s]:
                continue
            # ---------------- sightings on the truth, counters
            any_robot = False
            for j in range(J):
                c0, c1, c3, c4 = cols[j, 0], cols[j, 1], cols[j, 3], cols[j, 4]
                dx = tk[c3] - tk[c0]
                dy = tk[c4] - tk[c1]
                vis[j] = dx * dx + dy * dy <= range2
                if vis[j]:
                    if robot_target[j]:
                        rb_sight[k] += 1
                        any_robot = True
                    else:
                        lm_sight[k] += 1
            if any_robot:
                mutual[k] += 1
            tr_pred = 0.0
            for i in range(n):
                tr_pred += Pk[i, i]
            # ---------------- sequential updates in pairs order
            for j in range(J):
                if not vis[j]:
                    continue
                c0, c1, c2, c3, c4 = cols[j, 0], cols[j, 1], cols[j, 2], cols[j, 3], cols[j, 4]
                dx = mk[c3] - mk[c0]
                dy = mk[c4] - mk[c1]
                c = np.cos(mk[c2])
                sn = np.sin(mk[c2])
                z0 = c * dx + sn * dy
                z1 = -sn * dx + c * dy
                r0 = 0.0
                r1 = 0.0
                if noisy:
                    tdx = tk[c3] - tk[c0]
                    tdy = tk[c4] - tk[c1]
                    tc = np.cos(tk[c2])
                    ts = np.sin(tk[c2])
                    y0 = (tc * tdx + ts * tdy) + noise_v[s, k, j, 0] * meas_std[j, 0]
                    y1 = (-ts * tdx + tc * tdy) + noise_v[s, k, j, 1] * meas_std[j, 1]
                    r0 = y0 - z0
                    r1 = y1 - z1
                # H = [[-c, -s, z1, c, s], [s, -c, -z0, -s, c]] on columns cols[j]
                h00, h01, h02, h03, h04 = -c, -sn, z1, c, sn
                h10, h11, h12, h13, h14 = sn, -c, -z0, -sn, c
                for i in range(n):
                    p0, p1, p2, p3, p4 = Pk[c0, i], Pk[c1, i], Pk[c2, i], Pk[c3, i], Pk[c4, i]
                    Ut[0, i] = h00 * p0 + h01 * p1 + h02 * p2 + h03 * p3 + h04 * p4
                    Ut[1, i] = h10 * p0 + h11 * p1 + h12 * p2 + h13 * p3 + h14 * p4
                s00 = (Ut[0, c0] * h00 + Ut[0, c1] * h01 + Ut[0, c2] * h02 + Ut[0, c3] * h03
                       + Ut[0, c4] * h04) + meas_var[j, 0]
                s01 = (Ut[0, c0] * h10 + Ut[0, c1] * h11 + Ut[0, c2] * h12 + Ut[0, c3] * h13
                       + Ut[0, c4] * h14)
                s10 = (Ut[1, c0] * h00 + Ut[1, c1] * h01 + Ut[1, c2] * h02 + Ut[1, c3] * h03
                       + Ut[1, c4] * h04)
                s11 = (Ut[1, c0] * h10 + Ut[1, c1] * h11 + Ut[1, c2] * h12 + Ut[1, c3] * h13
                       + Ut[1, c4] * h14) + meas_var[j, 1]
                done = False
                if not joseph and s00 > 0.0:
                    l00 = np.sqrt(s00)
                    l10 = 0.5 * (s01 + s10) / l00
                    d11 = s11 - l10 * l10
                    if d11 > 0.0:
                        w00 = 1.0 / l00
                        w11 = 1.0 / np.sqrt(d11)
                        w10 = -l10 * w00 * w11
                        for i in range(n):
                            u0 = Ut[0, i]
                            Gt[0, i] = w00 * u0
                            Gt[1, i] = w10 * u0 + w11 * Ut[1, i]
                        g0 = Gt[0]
                        g1 = Gt[1]
                        for i in range(n):
                            v0 = g0[i]
                            v1 = g1[i]
                            row = Pk[i]
                            for jj in range(n):
                                row[jj] -= v0 * g0[jj] + v1 * g1[jj]
                        if noisy:
                            e0 = w00 * r0
                            e1 = w10 * r0 + w11 * r1
                            for i in range(n):
                                mk[i] += Gt[0, i] * e0
                            for i in range(n):
                                mk[i] += Gt[1, i] * e1
                        done = True
                if done:
                    continue
                inv_det = 1.0 / (s00 * s11 - s01 * s10)
                i00 = s11 * inv_det
                i01 = -s01 * inv_det
                i10 = -s10 * inv_det
                i11 = s00 * inv_det
                for i in range(n):
                    u0 = Ut[0, i]
                    u1 = Ut[1, i]
                    k0 = i00 * u0 + i01 * u1
                    k1 = i10 * u0 + i11 * u1
                    Gt[0, i] = k0
                    Gt[1, i] = k1
                    if joseph:
                        Zt[0, i] = 0.5 * (s00 * k0 + s10 * k1) - u0
                        Zt[1, i] = 0.5 * (s01 * k0 + s11 * k1) - u1
                    else:
                        Zt[0, i] = -0.5 * u0
                        Zt[1, i] = -0.5 * u1
                g0 = Gt[0]
                g1 = Gt[1]
                f0 = Zt[0]
                f1 = Zt[1]
                for i in range(n):
                    k0 = g0[i]
                    k1 = g1[i]
                    y0 = f0[i]
                    y1 = f1[i]
                    row = Pk[i]
                    for jj in range(n):
                        row[jj] += ((k0 * f0[jj] + k1 * f1[jj]) + (g0[jj] * y0 + g1[jj] * y1))
                if noisy:
                    for i in range(n):
                        mk[i] += Gt[0, i] * r0
                    for i in range(n):
                        mk[i] += Gt[1, i] * r1
            tr_post = 0.0
            for i in range(n):
                tr_post += Pk[i, i]
            info_gain[k] += tr_post - tr_pred
