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
  (standard, ``P - U S^-1 U^T``, evaluated as ``P - V V^T`` with ``V = U L^-T``, ``S = L L^T``)
  or rank-4 (Joseph). The rank-4 Joseph correction is written in the symmetric form
  ``P + K Z^T + Z K^T`` with ``Z = K S / 2 - U``; the algebraically equal
  ``P + [K, -U] [K S - U, K]^T`` is not symmetric in floating point and drifts exponentially
  away from the dense filter over a long horizon. Every covariance this path returns is exactly
  symmetric. For speed it works in place on one copy per step, inverts the 2x2 ``S`` in closed
  form, applies a sighting seen by most of the batch to every sample with a zero gain where it
  is not seen (instead of gathering and scattering copies), and works through the batch in
  cache-sized chunks of samples (``benchmarks/bench_estimators.py`` measures it against a
  per-sample dense loop).
* ``structured=False``: the textbook dense ``n x n`` products, kept as the reference. It is also
  used for any system that does not declare ``has_structure`` (e.g. a linear-Gaussian model),
  since only the dense forms ``f, F, Q, h_j, H_j, R_j`` are part of every system's contract.
"""

from __future__ import annotations

import numpy as np

from estimators.base import Belief, Estimator, Measurements, check_inputs
from slambase.arrays import asarray_like, index_like, namespace, to_numpy
from slambase.linalg import sym
from slambase.validation import check_bool


def kalman_gain(P: np.ndarray, H: np.ndarray, R: np.ndarray):
    """Dense optimal gain: returns ``(K (k, n, q), S (k, q, q))`` for ``P (k,n,n)``, ``H (k,q,n)``."""
    xp = namespace(P)
    U = P @ H.mT
    S = H @ U + asarray_like(R, P)
    return xp.linalg.solve(S, U.mT).mT, S


def standard_covariance_update(P: np.ndarray, H: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Dense standard form ``(I - K H) P`` for any gain ``K``; correct only for the optimal gain."""
    return P - K @ (H @ P)


def joseph_covariance_update(P: np.ndarray, H: np.ndarray, R: np.ndarray,
                             K: np.ndarray) -> np.ndarray:
    """Dense Joseph form ``(I - K H) P (I - K H)^T + K R K^T``: PSD for any gain ``K``."""
    xp = namespace(P)
    eye = xp.eye(P.shape[-1], dtype=P.dtype, **({} if xp is np else {"device": P.device}))
    A = eye - K @ H
    return A @ P @ A.mT + K @ asarray_like(R, P) @ K.mT


class KalmanFilter(Estimator):
    """Shared EKF machinery; subclasses choose the covariance update.

    Args:
        structured: use the structured fast path (default) or the dense reference path.
    """

    joseph: bool = False
    #: written once on the array API (numpy, or torch on any device: ``backend=torch``)
    array_api = True

    def __init__(self, structured: bool = True):
        # only a real boolean: bool('false') would be True
        self.structured = check_bool("estimator.structured", structured)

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
            cov = F @ P @ F.mT + system.process_noise(m)
        return Belief(mean, cov)

    @staticmethod
    def _propagate_structured(P, system, m, u):
        """``Phi P Phi^T + Q`` with ``Phi = I + E``, ``E`` nonzero only at (x_r, phi_r), (y_r, phi_r).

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
            robot[:, 3 * r: 3 * r + 3, 3 * r: 3 * r + 3] += Q[:, r]
        robot[...] = sym(robot)
        return cov

    # ------------------------------------------------------------------- update
    #: structured path: a sighting seen by at least this share of the batch is applied to every
    #: sample in place, with a zero gain where it is not seen; rarer sightings are applied to a
    #: gathered copy of the samples that see them (measured break-even, see benchmarks/)
    mask_fraction: float = 0.5
    #: structured path: bytes of covariance per chunk of samples processed together
    chunk_bytes: int = 4 << 20

    def update(self, belief: Belief, system, measurements: Measurements) -> Belief:
        check_inputs(belief, system, measurements=measurements)
        mean, cov = _copy(belief.mean), _copy(belief.cov)
        if self._use_structure(system):
            self._update_structured(mean, cov, system, measurements)
            return Belief(mean, cov)
        visible = to_numpy(measurements.visible)  # which sightings: control flow, on the host
        for j in np.flatnonzero(visible.any(axis=0)):
            vis = visible[:, j]
            every = bool(vis.all())
            idx = slice(None) if every else index_like(np.flatnonzero(vis), mean)
            m, P = mean[idx], cov[idx]
            residual = measurements.z[idx, j] - system.measure(m, j)
            Rj = system.measurement_noise(j)
            m_new, P_new = self._update_dense(m, P, residual, system, j, Rj)
            mean[idx], cov[idx] = m_new, P_new
        return Belief(mean, cov)

    def step(self, belief: Belief, system, u, measurements: Measurements) -> Belief:
        """``update(predict(belief, u), measurements)``; the structured path updates the freshly
        predicted arrays in place instead of copying them again."""
        if not self._use_structure(system):
            return super().step(belief, system, u, measurements)
        predicted = self.predict(belief, system, u)
        check_inputs(predicted, system, measurements=measurements)
        self._update_structured(predicted.mean, predicted.cov, system, measurements)
        return predicted

    def _update_dense(self, m, P, residual, system, j, Rj):
        H = system.measurement_jacobian(m, j)
        K, _ = kalman_gain(P, H, Rj)
        m_new = m + (K @ residual[..., None])[..., 0]
        if self.joseph:
            P_new = joseph_covariance_update(P, H, Rj, K)
        else:
            P_new = sym(standard_covariance_update(P, H, K))
        return m_new, P_new

    def _update_structured(self, mean, cov, system, measurements):
        """Fuse the visible sightings into ``mean (K, n)``, ``cov (K, n, n)`` in place.

        The batch is processed in chunks of samples (about ``chunk_bytes`` of covariance each) so
        that a chunk's covariances and the scratch stay in cache through the step's sightings.
        """
        z = measurements.z
        visible = to_numpy(measurements.visible)  # which sightings: control flow, on the host
        n_samples, n = mean.shape
        seen = np.flatnonzero(visible.any(axis=0))
        if seen.size == 0:
            return
        noise = {j: asarray_like(system.measurement_noise(j), cov) for j in seen}
        on_host = namespace(cov) is np or cov.device.type == "cpu"
        # chunks of samples stay in cache on a CPU; an accelerator wants the whole batch at once
        n_chunks = -(-n_samples * 8 * n * n // self.chunk_bytes) if on_host else 1  # ceil
        chunk = -(-n_samples // n_chunks)  # balanced chunks
        # scratch for the (k, n, n) correction terms, shared by the chunks and sightings
        work = np.empty((2, chunk, n, n)) if namespace(cov) is np else None
        for start in range(0, n_samples, chunk):
            sl = slice(start, start + chunk)
            vis = visible[sl]
            counts = np.count_nonzero(vis, axis=0)
            m, P, k = mean[sl], cov[sl], vis.shape[0]
            for j in np.flatnonzero(counts):
                if counts[j] >= self.mask_fraction * k:
                    unseen = None if counts[j] == k else index_like(~vis[:, j], m)
                    self._sighting(m, P, z[sl, j], system, j, noise[j], unseen, work)
                else:
                    idx = index_like(np.flatnonzero(vis[:, j]), m)
                    ms, Ps = m[idx], P[idx]
                    self._sighting(ms, Ps, z[sl][idx, j], system, j, noise[j], None, work)
                    m[idx], P[idx] = ms, Ps

    def _sighting(self, m, P, z, system, j, Rj, unseen, work):
        """One sighting ``j`` for ``m (k, n)``, ``P (k, n, n)`` (exactly symmetric), in place.

        ``unseen (k,)`` (or ``None``) marks samples that do not see it: their gain is zero, so
        they are left exactly unchanged. ``H`` touches five columns, so ``U^T = H P`` (``P``
        symmetric) takes five rows of ``P`` and is ``(k, 2, n)``; ``S`` is ``(k, 2, 2)`` and is
        inverted (or factored) in closed form.

        * standard: ``P - U S^-1 U^T = P - V V^T`` with ``V = U L^-T``, ``S = L L^T``; numpy
          evaluates ``V V^T`` with BLAS ``syrk`` and mirrors the triangle, so it is exactly
          symmetric. (Should ``S`` not be positive definite, e.g. once the standard form has
          lost PSD, the gain form ``P - (K U^T + U K^T) / 2`` is used instead.)
        * Joseph: ``P + K Z^T + Z K^T``, ``Z = K S / 2 - U``, with ``Z K^T`` taken as
          ``(K Z^T)^T`` and the two summed before they are added to ``P``.

        Either correction is exactly symmetric, so ``P`` stays exactly symmetric.
        """
        xp = namespace(P)
        k = m.shape[0]
        cols = index_like(system.measurement_columns(j), P)
        Hs = system.measurement_jacobian_blocks(m, j)  # (k, 2, 5)
        residual = z - system.measure(m, j)  # (k, 2)
        Ut = Hs @ P[:, cols, :]  # (P H^T)^T = H P, (k, 2, n)
        S = Ut[:, :, cols] @ Hs.mT + Rj  # (k, 2, 2)
        if unseen is not None:
            residual[unseen] = 0.0  # z need not be finite where unseen
        if not self.joseph:
            # Cholesky S = L L^T of the symmetrised S, W = L^-1: V^T = W U^T, K r = V (W r)
            s00 = S[:, 0, 0]
            with np.errstate(invalid="ignore", divide="ignore"):  # checked just below
                l00 = xp.sqrt(s00)
                l10 = 0.5 * (S[:, 0, 1] + S[:, 1, 0]) / l00
                d11 = S[:, 1, 1] - l10 * l10
            if bool(xp.all(s00 > 0)) and bool(xp.all(d11 > 0)):
                w00, w11 = 1.0 / l00, 1.0 / xp.sqrt(d11)
                W = xp.stack([w00, xp.zeros_like(w00), -l10 * w00 * w11, w11],
                             axis=-1).reshape(k, 2, 2)
                if unseen is not None:
                    W[unseen] = 0.0
                Vt = W @ Ut  # (k, 2, n)
                P -= _matmul(Vt.mT, Vt, work, 0, k)  # V V^T
                _add_gain_times_residual(m, Vt, (W @ residual[..., None])[..., 0])
                return
        a, b, c, d = S[:, 0, 0], S[:, 0, 1], S[:, 1, 0], S[:, 1, 1]
        inv_det = 1.0 / (a * d - b * c)
        Sinv = xp.stack([d * inv_det, -b * inv_det, -c * inv_det, a * inv_det],
                        axis=-1).reshape(k, 2, 2)
        if unseen is not None:
            Sinv[unseen] = 0.0
        Kt = Sinv @ Ut  # K^T = S^-1 U^T, (k, 2, n)
        if self.joseph:
            Zt = 0.5 * (S.mT @ Kt) - Ut  # Z^T = (K S / 2 - U)^T
        else:
            Zt = -0.5 * Ut
        M = _matmul(Kt.mT, Zt, work, 0, k)  # K Z^T
        if work is None:
            P += M + M.mT
        else:
            P += np.add(M, M.mT, out=work[1, :k])
        _add_gain_times_residual(m, Kt, residual)


def _copy(x):
    """A copy of a numpy array or a torch tensor."""
    return x.copy() if isinstance(x, np.ndarray) else x.clone()


def _matmul(a, b, work, slot: int, k: int):
    """``a @ b``; on numpy into the preallocated scratch ``work[slot, :k]`` (no allocation)."""
    if work is None:
        return a @ b
    return np.matmul(a, b, out=work[slot, :k])


def _add_gain_times_residual(m: np.ndarray, Gt: np.ndarray, r: np.ndarray) -> None:
    """``m += G r`` in place for ``m (k, n)``, ``Gt = G^T (k, 2, n)``, ``r (k, 2)``."""
    m += Gt[:, 0] * r[:, 0, None]
    m += Gt[:, 1] * r[:, 1, None]


class EKF(KalmanFilter):
    """Extended Kalman filter with the standard covariance update ``(I - K H) P``."""

    name = "ekf"
    joseph = False


class JosephEKF(KalmanFilter):
    """Extended Kalman filter with the Joseph-form covariance update, eq. (12) of the paper."""

    name = "joseph_ekf"
    joseph = True
