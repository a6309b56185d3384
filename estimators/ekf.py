"""Extended Kalman filters: the linearisation moment approximation, with the standard or the
Joseph-form covariance update (eq. 12 of the paper).

An EKF is the :class:`~activeslam.estimators.gaussian.GaussianFilter` whose moments come from the
model's Jacobians; ``EKF`` and ``JosephEKF`` differ only in the covariance update form they name.

Propagation, eq. (11)::

    m' = f(m, u),      P' = Phi P Phi^T + Q,      Phi = df/dx at (m, u)

Update for one sighting ``j`` with ``H = dh_j/dx`` at the predicted mean, eq. (12)/(28)::

    C = P H^T,   S = H C + R_j,   K = C S^-1,   m' = m + K (z - h_j(m))
    standard:  P' = (I - K H) P                            = P - K C^T
    Joseph:    P' = (I - K H) P (I - K H)^T + K R_j K^T    = P - K C^T - (C - K S) K^T

The Joseph form is a sum of a congruence of a PSD matrix and a PSD matrix, so it stays symmetric
PSD for *any* gain ``K``; the standard form relies on ``K`` being the optimal gain and loses PSD
when it is not (or when round-off makes it not), see ``tests/test_estimators_joseph.py``.

Two code paths compute the same numbers:

* ``structured=True`` (default): ``Phi`` differs from the identity only in the heading column of
  each robot block, so ``Phi P Phi^T`` is two rank-R row/column updates; a sighting's ``H``
  touches five columns, so ``U = P H^T`` is an ``(n, 2)`` product and the updates are rank-2
  (standard) or rank-4 (Joseph), written in :mod:`activeslam.estimators.gaussian` (shared with the
  UKF's local sigma points). Every covariance this path returns is exactly symmetric. For speed it
  works in place on one copy per step, inverts the 2x2 ``S`` in closed form, applies a sighting
  seen by most of the batch to every sample with a zero gain where it is not seen (instead of
  gathering and scattering copies), and works through the batch in cache-sized chunks of
  samples (``benchmarks/bench_estimators.py`` measures it against a per-sample dense loop).
* ``structured=False``: the dense ``n x n`` products, kept as the reference. It is also
  used for any system that does not declare ``has_structure`` (e.g. a linear-Gaussian model),
  since only the dense forms ``f, F, Q, h_j, H_j, R_j`` are part of every system's contract.

:func:`kalman_gain`, :func:`standard_covariance_update` and :func:`joseph_covariance_update`
are the textbook dense forms in terms of ``H`` (for tests and for gains other than the optimal).
"""

from __future__ import annotations

import numpy as np

from activeslam.core.arrays import Array, asarray_like, index_like, namespace
from activeslam.core.linalg import sym
from activeslam.core.params import Boolean, validated
from activeslam.estimators.base import Belief, SystemLike, check_inputs
from activeslam.estimators.gaussian import JOSEPH, STANDARD, GaussianFilter, _copy


def kalman_gain(P: np.ndarray, H: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dense optimal gain ``(K (k, n, q), S (k, q, q))`` of ``P (k, n, n)``, ``H (k, q, n)``."""
    xp = namespace(P)
    U = P @ H.mT
    S = H @ U + asarray_like(R, P)
    return xp.linalg.solve(S, U.mT).mT, S


def standard_covariance_update(P: np.ndarray, H: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Dense standard form ``(I - K H) P`` for any gain ``K``; correct only for the optimal gain."""
    return P - K @ (H @ P)


def joseph_covariance_update(
    P: np.ndarray, H: np.ndarray, R: np.ndarray, K: np.ndarray
) -> np.ndarray:
    """Dense Joseph form ``(I - K H) P (I - K H)^T + K R K^T``: PSD for any gain ``K``."""
    xp = namespace(P)
    eye = xp.eye(P.shape[-1], dtype=P.dtype, **({} if xp is np else {"device": P.device}))
    A = eye - K @ H
    return A @ P @ A.mT + K @ asarray_like(R, P) @ K.mT


class KalmanFilter(GaussianFilter):
    """The linearisation moment approximation of
    :class:`~activeslam.estimators.gaussian.GaussianFilter`; subclasses name the covariance update
    form.

    Args:
        structured: use the structured fast path (default) or the dense reference path.
    """

    #: written once on the array API (numpy, or torch on any device: ``backend=torch``)
    array_api = True

    #: only a real boolean: bool('false') would be True
    _parameter_constraints = {"structured": [Boolean()]}

    @validated
    def __init__(self, structured: bool = True) -> None:
        self.structured = structured

    def __repr__(self) -> str:
        return f"{type(self).__name__}(structured={self.structured})"

    def _use_structure(self, system) -> bool:
        """The fast path needs a system that declares the robot/landmark block structure."""
        return self.structured and getattr(system, "has_structure", False)

    # ------------------------------------------------------------------ predict
    def predict(self, belief: Belief, system: SystemLike, u: Array) -> Belief:
        """Eq. (11): ``m' = f(m, u)``, ``P' = Phi P Phi^T + Q`` (structured or dense path)."""
        u = check_inputs(belief, system, u=u)
        m, P = belief.mean, belief.cov
        mean = system.motion(m, u)
        if self._use_structure(system):
            cov = self._propagate_structured(P, system, m, u)
        else:
            F = system.motion_jacobian(m, u)
            cov = F @ P @ F.mT + system.process_noise(m)
        return Belief(mean, cov)

    @staticmethod
    def _propagate_structured(P, system, m, u):
        """``Phi P Phi^T + Q`` with ``Phi = I + E``, ``E`` nonzero at (x_r, phi_r), (y_r, phi_r).

        Only the rows and columns ``x_r, y_r`` change. The result is made exactly symmetric (its
        robot-robot block is symmetrised; the rest is symmetric by construction), so that the
        symmetric rank-2/rank-4 updates below keep every covariance exactly symmetric.
        """
        R = system.n_robots
        nr = 3 * R
        ix, iy, iphi = slice(0, nr, 3), slice(1, nr, 3), slice(2, nr, 3)  # strided views
        blocks = system.robot_jacobian_blocks(m, u)  # (K, R, 3, 3)
        a, b = blocks[..., 0, 2], blocks[..., 1, 2]  # (K, R)
        cov = _copy(P)
        rows_phi = cov[:, iphi, :]
        cov[:, ix, :] += a[:, :, None] * rows_phi
        cov[:, iy, :] += b[:, :, None] * rows_phi
        cols_phi = cov[:, :, iphi]
        cov[:, :, ix] += a[:, None, :] * cols_phi
        cov[:, :, iy] += b[:, None, :] * cols_phi
        Q = system.process_noise_blocks(m)
        robot = cov[:, :nr, :nr]  # a view
        for r in range(R):
            robot[:, 3 * r : 3 * r + 3, 3 * r : 3 * r + 3] += Q[:, r]
        robot[...] = sym(robot)
        return cov

    # ------------------------------------------------------- moments for update
    def _moments(self, m, P, system, j):
        """``z^ = h_j(m)``, ``S = H C + R_j``, ``C = P H^T`` with ``H = dh_j/dx`` at ``m``."""
        H = system.measurement_jacobian(m, j)
        C = P @ H.mT
        return system.measure(m, j), H @ C + asarray_like(system.measurement_noise(j), P), C

    def _local_moments(self, m, P, system, j, Rj):
        """``H`` touches five columns, so ``U^T = H P`` (``P`` symmetric) takes five rows of
        ``P``: ``(k, 2, n)``; ``S = U^T_c H_c^T + R_j``.
        """
        cols = index_like(system.measurement_columns(j), P)
        Hs = system.measurement_jacobian_blocks(m, j)  # (k, 2, 5)
        Ut = Hs @ P[:, cols, :]  # (P H^T)^T = H P, (k, 2, n)
        return system.measure(m, j), Ut, Ut[:, :, cols] @ Hs.mT + Rj


class EKF(KalmanFilter):
    """Extended Kalman filter with the standard covariance update ``(I - K H) P``."""

    name = "ekf"
    covariance_update = STANDARD


class JosephEKF(KalmanFilter):
    """Extended Kalman filter with the Joseph-form covariance update, eq. (12) of the paper."""

    name = "joseph_ekf"
    covariance_update = JOSEPH
