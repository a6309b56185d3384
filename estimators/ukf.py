"""Unscented Kalman filter with scaled sigma points (Julier 2002; Wan & van der Merwe 2000).

For a belief ``N(m, P)`` of dimension ``n`` the ``2n + 1`` scaled sigma points are::

    X_0 = m,   X_i = m + c L_i,   X_{n+i} = m - c L_i,   c = sqrt(n + lambda),  L L^T = P
    lambda = alpha^2 (n + kappa) - n
    Wm_0 = lambda / (n + lambda),   Wc_0 = Wm_0 + 1 - alpha^2 + beta,
    Wm_i = Wc_i = 1 / (2 (n + lambda))   for i = 1 .. 2n

Propagation pushes every sigma point through the noise-free motion ``f`` and adds the process
noise ``Q`` evaluated at the prior mean (additive noise, as the EKF of eq. (11) does)::

    m' = sum_i Wm_i f(X_i, u),     P' = sum_i Wc_i (f(X_i) - m')(f(X_i) - m')^T + Q(m)

Update for one sighting ``j``: sigma points are **redrawn** from the current belief (the
predicted one, or the one left by the sightings before ``j`` in ``system.pairs`` order), never
reused from propagation, so that they carry the added ``Q`` and every earlier sighting::

    Z_i = h_j(X_i),  z^ = sum Wm_i Z_i,  S = sum Wc_i (Z_i - z^)(.)^T + R_j,
    C = sum Wc_i (X_i - m)(Z_i - z^)^T,   K = C S^-1,
    m' = m + K (z - z^),   P' = P - K S K^T

Angles (``system.angle_indices``, the robot headings): the mean of the propagated headings is a
circular mean, taken about the propagated central sigma point so that a heading is never
wrapped by the filter itself (it stays continuous, like the EKF's); deviations from it are
wrapped to ``[-pi, pi)``. A system whose motion wraps headings thus gives the same belief, modulo
``2 pi`` on the headings, as one that does not.

Default parameters ``alpha = 1, beta = 2, kappa = 0``: then ``lambda = 0``, ``Wm_0 = 0``,
``Wc_0 = beta = 2`` and every other weight is ``1 / (2n)`` -- all covariance weights are
non-negative, so each propagated covariance is a sum of PSD terms (plus ``Q``) and stays PSD
whatever ``n`` is. The often quoted ``alpha = 1e-3`` (with ``kappa = 0``) gives
``Wm_0 = 1 - 1/alpha^2`` and ``Wc_0 = Wm_0 + 3 - alpha^2``, both about ``-1e6``: the propagated
covariance is then a difference of huge terms and can come out indefinite under a nonlinear
``f`` or round-off. ``kappa = 3 - n`` (with ``alpha = 1``) gives ``Wm_0 = (3 - n) / 3 < 0`` for
``n > 3`` and ``Wc_0 = Wm_0 + 2 < 0`` for ``n > 9`` (our ``n = 3R + 2L`` is usually 15-40).
``beta = 2`` is optimal for Gaussian priors (it matches the fourth-order term). On a
linear-Gaussian model the UKF is exact for any valid parameters (``n + kappa > 0``).
"""

from __future__ import annotations

import numpy as np

from estimators.base import Belief, Estimator, Measurements, check_inputs
from slambase.linalg import psd_sqrt, sym, wrap_angle
from slambase.validation import check_scalar


def robust_cholesky(P: np.ndarray) -> np.ndarray:
    """The sigma points' square root: :func:`slambase.linalg.psd_sqrt` by Cholesky (with its
    jitter and eigenvalue-clipping fallbacks for singular or slightly indefinite ``P``)."""
    return psd_sqrt(P, method="cholesky")


class UKF(Estimator):
    """Batched unscented Kalman filter for any system with the dense contract.

    Args:
        alpha: spread of the sigma points (> 0); default 1.
        beta: prior-distribution parameter (finite); 2 is optimal for Gaussians.
        kappa: secondary scaling (finite); ``n + kappa`` must be > 0 for the state dimension
            ``n`` the filter is used with (checked at use, ``ValueError`` naming ``kappa``).

    The system needs ``n``, ``n_measurements``, ``angle_indices``, ``check_controls``,
    ``motion(x (k, n), u (k, ...))``, ``process_noise(x) (k, n, n)``, ``measure(x, j) (k, q)``
    and ``measurement_noise(j) (q, q)``; no Jacobians and no structure are used.
    """

    name = "ukf"

    def __init__(self, alpha: float = 1.0, beta: float = 2.0, kappa: float = 0.0):
        self.alpha = check_scalar("estimator.alpha", alpha, positive=True)
        self.beta = check_scalar("estimator.beta", beta)
        self.kappa = check_scalar("estimator.kappa", kappa)

    def __repr__(self) -> str:
        return f"UKF(alpha={self.alpha}, beta={self.beta}, kappa={self.kappa})"

    # ------------------------------------------------------------- sigma points
    def weights(self, n: int) -> tuple[np.ndarray, np.ndarray, float]:
        """Mean weights ``Wm (2n+1,)``, covariance weights ``Wc (2n+1,)``, ``c = sqrt(n+lambda)``.

        Raises ``ValueError`` naming ``estimator.kappa`` when ``n + kappa <= 0``.
        """
        if not n + self.kappa > 0:
            raise ValueError(f"estimator.kappa: expected n + kappa > 0 for state dimension "
                             f"n={n}, got kappa={self.kappa:g}")
        scaled = self.alpha ** 2 * (n + self.kappa)  # n + lambda
        lam = scaled - n
        Wm = np.full(2 * n + 1, 0.5 / scaled)
        Wc = Wm.copy()
        Wm[0] = lam / scaled
        Wc[0] = lam / scaled + 1.0 - self.alpha ** 2 + self.beta
        return Wm, Wc, float(np.sqrt(scaled))

    def sigma_points(self, mean: np.ndarray, cov: np.ndarray):
        """Sigma points ``X (k, 2n+1, n)`` of ``N(mean, cov)`` and the square root ``L`` used.

        ``X_0 = mean``, ``X_i = mean + c L_i``, ``X_{n+i} = mean - c L_i`` (``L_i`` the i-th
        column of ``L``, ``L L^T = cov``).
        """
        k, n = mean.shape
        _, _, c = self.weights(n)
        L = robust_cholesky(cov)
        cLT = c * np.swapaxes(L, -1, -2)  # row i is c L_i
        X = np.empty((k, 2 * n + 1, n))
        X[:] = mean[:, None, :]
        X[:, 1: n + 1] += cLT
        X[:, n + 1:] -= cLT
        return X, L

    @staticmethod
    def _mean_and_deviations(Y: np.ndarray, Wm: np.ndarray, angles: np.ndarray):
        """Weighted mean of ``Y (k, s, d)`` (circular on ``angles``) and the wrapped deviations."""
        mean = np.einsum("s,ksd->kd", Wm, Y)
        if angles.size:
            ref = Y[:, 0, angles]  # the transformed central point
            d = wrap_angle(Y[:, :, angles] - ref[:, None, :])
            mean[:, angles] = ref + np.arctan2(np.einsum("s,ksa->ka", Wm, np.sin(d)),
                                               np.einsum("s,ksa->ka", Wm, np.cos(d)))
        dev = Y - mean[:, None, :]
        if angles.size:
            dev[:, :, angles] = wrap_angle(dev[:, :, angles])
        return mean, dev

    @staticmethod
    def _weighted_outer(A: np.ndarray, Wc: np.ndarray, B: np.ndarray) -> np.ndarray:
        """``sum_i Wc_i A_i B_i^T`` for ``A (k, s, a)``, ``B (k, s, b)`` -> ``(k, a, b)``."""
        return np.swapaxes(A * Wc[None, :, None], -1, -2) @ B

    # ------------------------------------------------------------------ predict
    def predict(self, belief: Belief, system, u) -> Belief:
        u = check_inputs(belief, system, u=u)
        m, P = belief.mean, belief.cov
        k, n = m.shape
        Wm, Wc, _ = self.weights(n)
        X, _ = self.sigma_points(m, P)
        s = X.shape[1]
        Y = system.motion(X.reshape(k * s, n), np.repeat(u, s, axis=0)).reshape(k, s, n)
        angles = np.asarray(system.angle_indices, dtype=int)
        mean, dev = self._mean_and_deviations(Y, Wm, angles)
        cov = sym(self._weighted_outer(dev, Wc, dev) + system.process_noise(m))
        return Belief(mean, cov)

    # ------------------------------------------------------------------- update
    def _innovation_moments(self, m, P, system, j):
        """Predicted measurement ``z^ (k, q)``, ``S (k, q, q)``, cross-covariance ``C (k,n,q)``."""
        k, n = m.shape
        Wm, Wc, c = self.weights(n)
        X, L = self.sigma_points(m, P)
        s = X.shape[1]
        Z = system.measure(X.reshape(k * s, n), j).reshape(k, s, -1)
        zhat = np.einsum("s,ksq->kq", Wm, Z)
        dZ = Z - zhat[:, None, :]
        S = sym(self._weighted_outer(dZ, Wc, dZ) + system.measurement_noise(j))
        # C = sum_i Wc_i (X_i - m)(Z_i - z^)^T; X_0 - m = 0 and X_{i}, X_{n+i} - m = +-c L_i with
        # equal weights Wc_i = Wc_1 for i >= 1, so C = Wc_1 c L (dZ_{1..n} - dZ_{n+1..2n}).
        C = (Wc[1] * c) * (L @ (dZ[:, 1: n + 1] - dZ[:, n + 1:]))
        return zhat, S, C

    def innovation(self, belief: Belief, system, measurements: Measurements, j: int):
        """Sigma-point innovation ``z_j - z^`` and its covariance ``S`` for every sample."""
        check_inputs(belief, system, measurements=measurements)
        zhat, S, _ = self._innovation_moments(belief.mean, belief.cov, system, j)
        return measurements.z[:, j] - zhat, S

    def update(self, belief: Belief, system, measurements: Measurements) -> Belief:
        check_inputs(belief, system, measurements=measurements)
        mean, cov = belief.mean.copy(), belief.cov.copy()
        for j in np.flatnonzero(measurements.visible.any(axis=0)):
            vis = measurements.visible[:, j]
            idx = slice(None) if vis.all() else np.flatnonzero(vis)
            m, P = mean[idx], cov[idx]
            zhat, S, C = self._innovation_moments(m, P, system, j)
            gain = np.swapaxes(np.linalg.solve(S, np.swapaxes(C, -1, -2)), -1, -2)  # (k, n, q)
            residual = measurements.z[idx, j] - zhat
            mean[idx] = m + (gain @ residual[..., None])[..., 0]
            cov[idx] = sym(P - gain @ S @ np.swapaxes(gain, -1, -2))
        return Belief(mean, cov)
