"""Extended Kalman filters: the standard update and the Joseph form (eq. 12 of the paper).

Propagation, eq. (11)::

    m' = f(m, u),      P' = Phi P Phi^T + Q,      Phi = df/dx at (m, u)

Update for one sighting ``j`` with ``H = dh_j/dx`` at the predicted mean, eq. (12)/(28)::

    S = H P H^T + R_j,   K = P H^T S^-1,   m' = m + K (z - h_j(m))
    standard:  P' = (I - K H) P
    Joseph:    P' = (I - K H) P (I - K H)^T + K R_j K^T

The Joseph form is a sum of a congruence of a PSD matrix and a PSD matrix, so it stays symmetric
PSD for *any* gain ``K``; the standard form relies on ``K`` being the optimal gain and loses PSD
when it is not (or when round-off makes it not), see ``tests/test_estimators_joseph.py``.

Two code paths compute the same numbers:

* ``structured=True`` (default): ``Phi`` differs from the identity only in the heading column of
  each robot block, so ``Phi P Phi^T`` is two rank-R row/column updates; a sighting's ``H``
  touches five columns, so ``U = P H^T`` is an ``(n, 2)`` product and the updates are rank-2
  (standard, ``P - K U^T``) or rank-4 (Joseph). The rank-4 Joseph correction is written in the
  symmetric form ``P + K Z^T + Z K^T`` with ``Z = K S / 2 - U``; the algebraically equal
  ``P + [K, -U] [K S - U, K]^T`` is not symmetric in floating point and drifts exponentially
  away from the dense filter over a long horizon.
* ``structured=False``: the textbook dense ``n x n`` products, kept as the reference. It is also
  used for any system that does not declare ``has_structure`` (e.g. a linear-Gaussian model),
  since only the dense forms ``f, F, Q, h_j, H_j, R_j`` are part of every system's contract.
"""

from __future__ import annotations

import numpy as np

from estimators.base import Belief, Estimator, Measurements, check_inputs


def _sym(P: np.ndarray) -> np.ndarray:
    return 0.5 * (P + np.swapaxes(P, -1, -2))


def kalman_gain(P: np.ndarray, H: np.ndarray, R: np.ndarray):
    """Dense optimal gain: returns ``(K (k, n, q), S (k, q, q))`` for ``P (k,n,n)``, ``H (k,q,n)``."""
    U = P @ np.swapaxes(H, -1, -2)
    S = H @ U + R
    return np.swapaxes(np.linalg.solve(S, np.swapaxes(U, -1, -2)), -1, -2), S


def standard_covariance_update(P: np.ndarray, H: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Dense standard form ``(I - K H) P`` for any gain ``K``; correct only for the optimal gain."""
    return P - K @ (H @ P)


def joseph_covariance_update(P: np.ndarray, H: np.ndarray, R: np.ndarray,
                             K: np.ndarray) -> np.ndarray:
    """Dense Joseph form ``(I - K H) P (I - K H)^T + K R K^T``: PSD for any gain ``K``."""
    A = np.eye(P.shape[-1]) - K @ H
    return A @ P @ np.swapaxes(A, -1, -2) + K @ R @ np.swapaxes(K, -1, -2)


class KalmanFilter(Estimator):
    """Shared EKF machinery; subclasses choose the covariance update.

    Args:
        structured: use the structured fast path (default) or the dense reference path.
    """

    joseph: bool = False

    def __init__(self, structured: bool = True):
        self.structured = bool(structured)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(structured={self.structured})"

    def _use_structure(self, system) -> bool:
        """The fast path needs a system that declares the robot/landmark block structure."""
        return self.structured and getattr(system, "has_structure", False)

    # ------------------------------------------------------------------ predict
    def predict(self, belief: Belief, system, u) -> Belief:
        u = check_inputs(belief, system, u=u)
        m, P = belief.mean, belief.cov
        mean = system.motion(m, u)
        if self._use_structure(system):
            cov = self._propagate_structured(P, system, m, u)
        else:
            F = system.motion_jacobian(m, u)
            cov = F @ P @ np.swapaxes(F, -1, -2) + system.process_noise(m)
        return Belief(mean, cov)

    @staticmethod
    def _propagate_structured(P, system, m, u):
        """``Phi P Phi^T + Q`` with ``Phi = I + E``, ``E`` nonzero only at (x_r, phi_r), (y_r, phi_r)."""
        R = system.n_robots
        ix, iy, iphi = 3 * np.arange(R), 3 * np.arange(R) + 1, 3 * np.arange(R) + 2
        blocks = system.robot_jacobian_blocks(m, u)  # (K, R, 3, 3)
        a, b = blocks[..., 0, 2], blocks[..., 1, 2]  # (K, R)
        cov = P.copy()
        rows_phi = cov[:, iphi, :]
        cov[:, ix, :] += a[:, :, None] * rows_phi
        cov[:, iy, :] += b[:, :, None] * rows_phi
        cols_phi = cov[:, :, iphi]
        cov[:, :, ix] += a[:, None, :] * cols_phi
        cov[:, :, iy] += b[:, None, :] * cols_phi
        Q = system.process_noise_blocks(m)
        for r in range(R):
            cov[:, 3 * r: 3 * r + 3, 3 * r: 3 * r + 3] += Q[:, r]
        return cov

    # ------------------------------------------------------------------- update
    def update(self, belief: Belief, system, measurements: Measurements) -> Belief:
        check_inputs(belief, system, measurements=measurements)
        mean, cov = belief.mean.copy(), belief.cov.copy()
        structured = self._use_structure(system)
        vis_any = measurements.visible.any(axis=0)
        for j in np.flatnonzero(vis_any):
            vis = measurements.visible[:, j]
            every = bool(vis.all())
            idx = slice(None) if every else np.flatnonzero(vis)
            m, P = mean[idx], cov[idx]
            residual = measurements.z[idx, j] - system.measure(m, j)
            Rj = system.measurement_noise(j)
            if structured:
                m_new, P_new = self._update_structured(m, P, residual, system, j, Rj)
            else:
                m_new, P_new = self._update_dense(m, P, residual, system, j, Rj)
            mean[idx], cov[idx] = m_new, P_new
        return Belief(mean, cov)

    def _update_dense(self, m, P, residual, system, j, Rj):
        H = system.measurement_jacobian(m, j)
        K, _ = kalman_gain(P, H, Rj)
        m_new = m + (K @ residual[..., None])[..., 0]
        if self.joseph:
            P_new = joseph_covariance_update(P, H, Rj, K)
        else:
            P_new = _sym(standard_covariance_update(P, H, K))
        return m_new, P_new

    def _update_structured(self, m, P, residual, system, j, Rj):
        cols = system.measurement_columns(j)
        Hs = system.measurement_jacobian_blocks(m, j)  # (k, 2, 5)
        HsT = np.swapaxes(Hs, -1, -2)
        U = P[:, :, cols] @ HsT  # P H^T, (k, n, 2)
        S = Hs @ U[:, cols, :] + Rj  # (k, 2, 2)
        K = np.swapaxes(np.linalg.solve(S, np.swapaxes(U, -1, -2)), -1, -2)  # (k, n, 2)
        m_new = m + (K @ residual[..., None])[..., 0]
        if self.joseph:
            Z = 0.5 * (K @ S) - U
            P_new = P + K @ np.swapaxes(Z, -1, -2) + Z @ np.swapaxes(K, -1, -2)
        else:
            P_new = _sym(P - K @ np.swapaxes(U, -1, -2))
        return m_new, P_new


class EKF(KalmanFilter):
    """Extended Kalman filter with the standard covariance update ``(I - K H) P``."""

    name = "ekf"
    joseph = False


class JosephEKF(KalmanFilter):
    """Extended Kalman filter with the Joseph-form covariance update, eq. (12) of the paper."""

    name = "joseph_ekf"
    joseph = True
