"""A user's estimator plug-in, written from scratch: the fading-memory EKF.

The extended Kalman filter with a fading factor ``alpha >= 1`` on the propagated covariance
(Sorenson & Sacks, "Recursive fading memory filtering", Information Sciences 1971)::

    m' = f(m, u),   P' = alpha^2 F P F^T + Q                      (predict)
    S = H P H^T + R,   G = P H^T S^-1,   m+ = m + G (z - h(m))    (update, one sighting at a time)
    P+ = (I - G H) P (I - G H)^T + G R G^T                        (Joseph form, eq. 12)

``alpha > 1`` discounts old information, which keeps a filter honest when its model is
optimistic; ``alpha = 1`` is the plain EKF. It uses only the dense contract every System offers
(``motion``, ``motion_jacobian``, ``process_noise``, ``measure``, ``measurement_jacobian``,
``measurement_noise``), batched over ``K`` beliefs, and ``check_inputs`` for the errors that
name a bad argument.
"""

import numpy as np

from activeslam.estimators.base import Belief, Estimator, check_inputs


class FadingEKF(Estimator):
    """EKF with the fading factor ``alpha`` (>= 1) on the predicted covariance."""

    name = "fading_ekf"

    def __init__(self, alpha=1.0):
        if not alpha >= 1.0:
            raise ValueError(f"alpha: expected a number >= 1, got {alpha!r}")
        self.alpha = float(alpha)

    def predict(self, belief, system, u):
        """``m' = f(m, u)``, ``P' = alpha^2 F P F^T + Q``."""
        u = check_inputs(belief, system, u=u)  # a ValueError naming the bad argument
        m, P = belief.mean, belief.cov
        F = system.motion_jacobian(m, u)
        cov = self.alpha**2 * F @ P @ np.swapaxes(F, 1, 2) + system.process_noise(m)
        return Belief(system.motion(m, u), 0.5 * (cov + np.swapaxes(cov, 1, 2)))

    def update(self, belief, system, measurements):
        """Fuse the visible sightings one at a time, in ``system.pairs`` order (Joseph form)."""
        check_inputs(belief, system, measurements=measurements)
        m, P = belief.mean.copy(), belief.cov.copy()
        eye = np.eye(m.shape[1])
        for j in range(measurements.z.shape[1]):
            seen = measurements.visible[:, j]
            if not seen.any():
                continue
            mk, Pk = m[seen], P[seen]
            H = system.measurement_jacobian(mk, j)  # (k, 2, n)
            R = system.measurement_noise(j)  # (2, 2)
            S = H @ Pk @ np.swapaxes(H, 1, 2) + R
            G = Pk @ np.swapaxes(H, 1, 2) @ np.linalg.inv(S)  # (k, n, 2)
            residual = measurements.z[seen, j] - system.measure(mk, j)
            m[seen] = mk + (G @ residual[..., None])[..., 0]
            A = eye - G @ H
            cov = A @ Pk @ np.swapaxes(A, 1, 2) + G @ R @ np.swapaxes(G, 1, 2)
            P[seen] = 0.5 * (cov + np.swapaxes(cov, 1, 2))
        return Belief(m, P)
