"""One Gaussian filter, composed of a moment approximation and a covariance update form.

Every filter here keeps the belief Gaussian, ``N(m, P)``, and fuses a sighting ``j`` with the
same Kalman update; the filters differ on two independent axes (the composition of dynamax's
Gaussian filters, where an EKF and a UKF are one conditioning step fed different moments):

1. **Moment approximation** -- how the nonlinear ``f`` and ``h_j`` are turned into the Gaussian
   moments the update needs: the predicted measurement ``z^``, the innovation covariance ``S``
   and the state-measurement cross-covariance ``C = Cov(x, z)``.

   * linearisation (:class:`activeslam.estimators.ekf.KalmanFilter`): ``z^ = h_j(m)``,
     ``C = P H^T``, ``S = H P H^T + R_j`` with ``H = dh_j/dx`` at ``m``; predict by
     ``F = df/dx``, eq. (11);
   * sigma points (:class:`activeslam.estimators.ukf.UnscentedFilter`): the unscented transform of
     ``N(m, P)`` through ``h_j`` (and ``f``); ``C = P H~^T`` with ``H~`` the statistically
     linearised Jacobian.

   Both give ``C`` as ``P H^T`` for an (effective) ``H`` that touches the five states a sighting
   reads, so on a system with ``has_structure`` each approximation hands the update just
   ``z^``, ``S`` and ``U^T = C^T = H P_c:`` (``(k, 2, n)``, five rows of ``P``):
   :meth:`GaussianFilter._local_moments`. Without the structure it hands the dense ``z^, S, C``:
   :meth:`GaussianFilter._moments`.

2. **Covariance update form** (:data:`STANDARD`, :data:`JOSEPH`), given the gain
   ``K = C S^-1``::

       standard:  P' = P - K C^T                      (= P - K S K^T = (I - K H) P)
       Joseph:    P' = [I, -K] [[P, C], [C^T, S]] [I, -K]^T
                     = P - K C^T - C K^T + K S K^T    (eq. 12 of the paper)

   The joint covariance ``[[P, C], [C^T, S]]`` of ``(x, z)`` is PSD (for linearisation it is
   ``[I; H] P [I; H]^T + diag(0, R_j)``, and the Joseph form reduces to the textbook
   ``(I - K H) P (I - K H)^T + K R_j K^T``; for sigma points with non-negative weights it is
   a weighted sum of outer products plus ``R_j``), so the Joseph form, a congruence of it,
   stays symmetric PSD for *any* gain. For the optimal gain ``C - K S = 0`` and both forms
   agree in exact arithmetic; the standard form relies on that cancellation, which round-off
   (or a suboptimal gain) breaks.

The filters are the products of the two axes: ``EKF`` = linearisation + standard,
``JosephEKF`` = linearisation + Joseph, ``UKF`` = sigma points + standard, ``JosephUKF`` =
sigma points + Joseph. Each stays its own class: the compiled kernel
(:mod:`activeslam.rollout.simulate`) and the symbolic model are chosen by the exact class, so a user
subclass never silently runs a built-in kernel.

What this module owns is the part the filters share: the loop over the sightings in
``system.pairs`` order (dense: on the samples that see a sighting; structured: in cache-sized
chunks of samples, a sighting seen by most of a chunk applied to all of it with a zero gain
where unseen), the mean update ``m' = m + K (z - z^)`` and the two covariance forms, both in
their dense ``n x n`` form and in their rank-2/rank-4 form on ``U``:

* standard: ``P - U S^-1 U^T = P - V V^T`` with ``V = U L^-T``, ``S = L L^T`` (closed-form 2x2
  Cholesky); exactly symmetric. Should ``S`` not be positive definite, e.g. once the
  standard form has lost PSD, the gain form ``P - (K U^T + U K^T) / 2`` is used instead.
* Joseph: ``P + K Z^T + Z K^T`` with ``Z = K S / 2 - U``; the algebraically equal
  ``P + [K, -U] [K S - U, K]^T`` is not symmetric in floating point and drifts exponentially
  away from the dense filter over a long horizon, this one is exactly symmetric.
"""

from __future__ import annotations

from abc import abstractmethod

import numpy as np

from activeslam.core.arrays import Array, asarray_like, index_like, namespace, to_numpy
from activeslam.core.linalg import sym
from activeslam.estimators.base import (
    Belief,
    Estimator,
    Measurements,
    SystemLike,
    check_inputs,
)


class StandardUpdate:
    """``P' = P - K C^T`` (dense) / ``P - V V^T`` (rank 2); correct only for the optimal gain."""

    name = "standard"
    joseph = False

    @staticmethod
    def dense(P: Array, K: Array, C: Array, S: Array) -> Array:
        """``sym(P - K C^T)`` for ``P (k,n,n)``, ``K, C (k,n,q)``, ``S (k,q,q)``."""
        return sym(P - K @ C.mT)

    @staticmethod
    def rank2(
        m: Array,
        P: Array,
        Ut: Array,
        S: Array,
        residual: Array,
        unseen: Array | None,
        work: np.ndarray | None,
    ) -> None:
        """``m += K r``, ``P -= U S^-1 U^T`` in place (``unseen``: samples with a zero gain)."""
        xp = namespace(P)
        k = m.shape[0]
        # Cholesky S = L L^T of the symmetrised S, W = L^-1: V^T = W U^T, K r = V (W r)
        s00 = S[:, 0, 0]
        with np.errstate(invalid="ignore", divide="ignore"):  # checked just below
            l00 = xp.sqrt(s00)
            l10 = 0.5 * (S[:, 0, 1] + S[:, 1, 0]) / l00
            d11 = S[:, 1, 1] - l10 * l10
        if bool(xp.all(s00 > 0)) and bool(xp.all(d11 > 0)):
            w00, w11 = 1.0 / l00, 1.0 / xp.sqrt(d11)
            W = xp.stack([w00, xp.zeros_like(w00), -l10 * w00 * w11, w11], axis=-1).reshape(k, 2, 2)
            if unseen is not None:
                W[unseen] = 0.0
            Vt = W @ Ut  # (k, 2, n)
            P -= _matmul(Vt.mT, Vt, work, 0, k)  # V V^T
            _add_gain_times_residual(m, Vt, (W @ residual[..., None])[..., 0])
            return
        _gain_form(m, P, Ut, S, residual, unseen, work, joseph=False)


class JosephUpdate:
    """``P' = [I, -K] [[P, C], [C^T, S]] [I, -K]^T`` (eq. 12): PSD for any gain ``K``."""

    name = "joseph"
    joseph = True

    @staticmethod
    def dense(P: Array, K: Array, C: Array, S: Array) -> Array:
        """``sym((P - K C^T) - (C - K S) K^T)``: the congruence, row block by row block."""
        return sym((P - K @ C.mT) - (C - K @ S) @ K.mT)

    @staticmethod
    def rank2(
        m: Array,
        P: Array,
        Ut: Array,
        S: Array,
        residual: Array,
        unseen: Array | None,
        work: np.ndarray | None,
    ) -> None:
        """``m += K r``, ``P += K Z^T + Z K^T`` (``Z = K S / 2 - U``) in place."""
        _gain_form(m, P, Ut, S, residual, unseen, work, joseph=True)


#: the two covariance update forms (strategy objects; a filter names one as ``covariance_update``)
STANDARD, JOSEPH = StandardUpdate(), JosephUpdate()


def _gain_form(m, P, Ut, S, residual, unseen, work, joseph: bool) -> None:
    """The correction through ``K^T = S^-1 U^T`` (2x2 inverse in closed form), in place:
    ``P + K Z^T + Z K^T`` with ``Z = K S / 2 - U`` (Joseph) or ``Z = -U / 2`` (standard).
    """
    xp = namespace(P)
    k = m.shape[0]
    a, b, c, d = S[:, 0, 0], S[:, 0, 1], S[:, 1, 0], S[:, 1, 1]
    inv_det = 1.0 / (a * d - b * c)
    Sinv = xp.stack([d * inv_det, -b * inv_det, -c * inv_det, a * inv_det], axis=-1).reshape(
        k, 2, 2
    )
    if unseen is not None:
        Sinv[unseen] = 0.0
    Kt = Sinv @ Ut  # K^T = S^-1 U^T, (k, 2, n)
    if joseph:
        Zt = 0.5 * (S.mT @ Kt) - Ut  # Z^T = (K S / 2 - U)^T
    else:
        Zt = -0.5 * Ut
    M = _matmul(Kt.mT, Zt, work, 0, k)  # K Z^T
    if work is None:
        P += M + M.mT
    else:
        P += np.add(M, M.mT, out=work[1, :k])
    _add_gain_times_residual(m, Kt, residual)


class GaussianFilter(Estimator):
    """A Gaussian filter: a moment approximation (the subclass) and a covariance update form.

    A subclass provides the moment approximation -- :meth:`predict`, :meth:`_moments`,
    :meth:`_local_moments` and :meth:`_use_structure` -- and names the covariance update form
    in ``covariance_update`` (:data:`STANDARD` or :data:`JOSEPH`); the update loop, the
    in-place ``step`` and the innovation are shared (see the module docstring).
    """

    #: the covariance update form: :data:`STANDARD` or :data:`JOSEPH`
    covariance_update: StandardUpdate | JosephUpdate = STANDARD
    #: structured path: a sighting seen by at least this share of the batch is applied to every
    #: sample in place, with a zero gain where it is not seen; rarer sightings are applied to a
    #: gathered copy of the samples that see them (0.5: the two paths' break-even, decisions.md)
    mask_fraction: float = 0.5
    #: structured path: bytes of covariance per chunk of samples processed together
    chunk_bytes: int = 4 << 20

    @property
    def joseph(self) -> bool:
        """``True`` for the Joseph-form covariance update."""
        return self.covariance_update.joseph

    # ------------------------------------------------- the moment approximation
    @abstractmethod
    def _use_structure(self, system) -> bool:
        """Whether to use the structured (rank-2, five-column) path on ``system``."""

    @abstractmethod
    def _moments(self, m, P, system, j):
        """Dense moments of sighting ``j``: ``z^ (k, q)``, ``S (k, q, q)``, ``C (k, n, q)``."""

    @abstractmethod
    def _local_moments(self, m, P, system, j, Rj):
        """Structured moments of sighting ``j``: ``z^ (k, 2)``, ``U^T = C^T (k, 2, n)`` (from the
        five rows ``P[:, measurement_columns(j), :]``) and ``S (k, 2, 2)``, ``R_j`` included.
        """

    # ------------------------------------------------------------------- update
    def innovation(
        self, belief: Belief, system: SystemLike, measurements: Measurements, j: int
    ) -> tuple[Array, Array]:
        """Innovation ``z_j - z^`` and ``S`` for every sample, from this filter's moments."""
        check_inputs(belief, system, measurements=measurements)
        m, P = belief.mean, belief.cov
        if self._use_structure(system):
            Rj = asarray_like(system.measurement_noise(j), P)
            zhat, _, S = self._local_moments(m, P, system, j, Rj)
        else:
            zhat, S, _ = self._moments(m, P, system, j)
        return measurements.z[:, j] - zhat, sym(S)

    def update(self, belief: Belief, system: SystemLike, measurements: Measurements) -> Belief:
        """Eq. (12): the visible sightings applied one by one in ``system.pairs`` order.

        Each applies ``K = C S^-1``, ``m' = m + K (z - z^)`` and this filter's covariance update
        form to the samples that see it; the input belief is not modified.
        """
        check_inputs(belief, system, measurements=measurements)
        mean, cov = _copy(belief.mean), _copy(belief.cov)
        if self._use_structure(system):
            self._update_structured(mean, cov, system, measurements)
            return Belief(mean, cov)
        xp = namespace(cov)
        visible = to_numpy(measurements.visible)  # which sightings: control flow, on the host
        for j in np.flatnonzero(visible.any(axis=0)):
            vis = visible[:, j]
            idx = slice(None) if bool(vis.all()) else index_like(np.flatnonzero(vis), mean)
            m, P = mean[idx], cov[idx]
            zhat, S, C = self._moments(m, P, system, j)
            K = xp.linalg.solve(S, C.mT).mT  # C S^-1, (k, n, q)
            residual = measurements.z[idx, j] - zhat
            mean[idx] = m + (K @ residual[..., None])[..., 0]
            cov[idx] = self.covariance_update.dense(P, K, C, S)
        return Belief(mean, cov)

    def step(
        self, belief: Belief, system: SystemLike, u: Array, measurements: Measurements
    ) -> Belief:
        """``update(predict(belief, u), measurements)``; the structured path updates the freshly
        predicted arrays in place instead of copying them again.
        """
        if not self._use_structure(system):
            return super().step(belief, system, u, measurements)
        predicted = self.predict(belief, system, u)
        check_inputs(predicted, system, measurements=measurements)
        self._update_structured(predicted.mean, predicted.cov, system, measurements)
        return predicted

    def _update_structured(self, mean, cov, system, measurements):
        """Fuse the visible sightings into ``mean (K, n)``, ``cov (K, n, n)`` in place.

        The batch is processed in chunks of samples (about ``chunk_bytes`` of covariance each) so
        that a chunk's covariances and the scratch stay in cache through the step's sightings.
        Every sample is processed on its own (a chunk or a gathered subset gives it the same
        numbers as the whole batch would).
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
        they are left exactly unchanged. The moments come from the approximation
        (:meth:`_local_moments`), the correction from ``covariance_update.rank2``; either
        correction is exactly symmetric, so ``P`` stays exactly symmetric.
        """
        zhat, Ut, S = self._local_moments(m, P, system, j, Rj)
        residual = z - zhat  # (k, 2)
        if unseen is not None:
            residual[unseen] = 0.0  # z need not be finite where unseen
        self.covariance_update.rank2(m, P, Ut, S, residual, unseen, work)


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
