"""Unscented Kalman filters with scaled sigma points (Julier 2002; Wan & van der Merwe 2000).

The sigma-point moment approximation of :class:`~activeslam.estimators.gaussian.GaussianFilter`:
this module computes the predicted belief and, per sighting, the moments ``z^``, ``S`` and the
cross-covariance ``C`` from sigma points; the Kalman update and the covariance form are shared
with the EKFs. ``UKF`` names the standard form ``P - K S K^T``, ``JosephUKF`` the Joseph form
of eq. 12 written on the joint sigma-point covariance, ``[I, -K] [[P, C], [C^T, S]] [I, -K]^T``
(PSD for any gain, equal to the standard form for the optimal one).

For a belief ``N(m, P)`` of dimension ``n`` the ``2n + 1`` scaled sigma points are::

    X_0 = m,   X_i = m + c L_i,   X_{n+i} = m - c L_i,   c = sqrt(n + lambda),  L L^T = P
    lambda = alpha^2 (n + kappa) - n
    Wm_0 = lambda / (n + lambda),   Wc_0 = Wm_0 + 1 - alpha^2 + beta,
    Wm_i = Wc_i = 1 / (2 (n + lambda))   for i = 1 .. 2n

Propagation pushes every sigma point through the noise-free motion ``f`` and adds the process
noise ``Q`` evaluated at the prior mean (additive noise, as the EKF of eq. (11) does)::

    m' = sum_i Wm_i f(X_i, u),     P' = sum_i Wc_i (f(X_i) - m')(f(X_i) - m')^T + Q(m)

Update for one sighting ``j`` (the classic, full form): sigma points are **redrawn** from the
current belief (the predicted one, or the one left by the sightings before ``j`` in
``system.pairs`` order), never reused from propagation, so that they carry the added ``Q`` and
every earlier sighting::

    Z_i = h_j(X_i),  z^ = sum Wm_i Z_i,  S = sum Wc_i (Z_i - z^)(.)^T + R_j,
    C = sum Wc_i (X_i - m)(Z_i - z^)^T,   K = C S^-1,
    m' = m + K (z - z^),   P' = P - K S K^T (standard) or the Joseph form above

That costs a Cholesky factor of the full ``n x n`` covariance (``O(n^3)``) and ``2n + 1``
points per sighting and per step: about ten times the EKF at ``n = 43``.

**Local sigma points** (``local=True``, the default, on a system with ``has_structure``). A step
moves only the robots' ``3R`` states and a sighting ``h_j`` reads only five states (the
observer's pose and the target's position,
:meth:`~activeslam.model.system.System.measurement_columns`). The unscented transform is then
applied to the *marginal* of the states a step or a sighting touches, and the rest of the state
follows by the Gaussian conditional (statistical linear regression, Lefebvre, Bruyninckx & De
Schutter 2002; the same partition as the O(n^2) unscented SLAM filters). Write ``x = (x_c, x_o)``,
``c`` the touched states (``d`` of them), ``o`` the
others, ``N(m, P)`` the belief. For a Gaussian ``x_o = m_o + P_oc P_cc^-1 (x_c - m_c) + e`` with
``e`` independent of ``x_c``. Hence for any ``g(x_c)``::

    Cov(x_o, g(x_c)) = P_oc P_cc^-1 Cov(x_c, g(x_c))                       (*)

exactly; only ``Cov(x_c, g)``, ``E g`` and ``Cov g`` need the unscented approximation, which
takes the ``2d + 1`` sigma points of ``N(m_c, P_cc)`` with the weights of dimension ``d``.
With ``P_cc = L L^T`` (``L`` the sigma points' factor) and ``X_{i}, X_{d+i} = m_c +- c L_i``::

    Cov(x_c, g) ~ sum_i Wc_i (X_i - m_c)(G_i - g^)^T = Wc_1 c L D,   D_i = G_i - G_{d+i}
    =>  P_cc^-1 Cov(x_c, g) = Wc_1 c L^-T D                               (no inverse formed)

* Update (``c`` = the five columns of sighting ``j``, ``g = h_j``): ``H~^T = Wc_1 c L^-T D``
  (``5 x 2``) is the statistically linearised Jacobian, and by (*) the cross-covariance of the
  whole state with ``z`` is ``P_:c H~^T``. The update is then the Kalman update with
  ``U = P_:c H~^T`` (``n x 2``), the sigma-point ``S`` and ``z^``::

      K = U S^-1,   m' = m + K (z - z^),   P' = P - U S^-1 U^T = P - V V^T,  V = U L_S^-T

  with ``S = L_S L_S^T`` factored in closed form (Joseph: ``P + K Z^T + Z K^T``,
  ``Z = K S / 2 - U``) -- the very rank-2/rank-4 corrections of the EKF's structured path
  (:mod:`activeslam.estimators.gaussian`), fed ``H~`` instead of ``H``. Cost: the EKF's rank-2
  ``O(n^2)`` plus a 5x5 factor and 11 evaluations of ``h_j``. The sigma points are still
  redrawn for every sighting, from the current belief's 5-dimensional marginal.
* Predict (``c`` = the ``3R`` robot states, ``g = f`` restricted to them; landmarks are static):
  the propagated robot block is ``sum Wc_i dev_i dev_i^T + Q_rr(m)`` (``dev`` the deviations
  of the propagated points from their mean, circular on the headings), the robot-landmark block
  is ``A P_ro`` with ``A = Cov(f, x_r) P_rr^-1 = Wc_1 c D^T L^-1`` (by (*), ``D_i`` the
  propagated deviations' differences), and the landmark block and means are unchanged.
  Cost ``O(R^2 n)``.

When ``c`` is the whole state both reduce to the classic form above (``P_:c P_cc^-1 = I``).
For a linear ``h_j`` or ``f`` both forms are exact; for a nonlinear one they differ in which
sigma points approximate the same moments (``d``- instead of ``n``-dimensional sets, whose
spread ``c = sqrt(d + lambda)`` differs), so the local UKF is its own -- standard -- filter,
not a faster evaluation of the full one. A system without ``has_structure`` (or
``local=False``) runs the classic form.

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

from activeslam.core.arrays import Array, asarray_like, index_like, namespace
from activeslam.core.linalg import psd_sqrt, sym, wrap_angle
from activeslam.core.params import Boolean, Real, validated
from activeslam.estimators.base import Belief, SystemLike, check_inputs
from activeslam.estimators.gaussian import JOSEPH, STANDARD, GaussianFilter, _copy


def robust_cholesky(P: np.ndarray) -> np.ndarray:
    """The sigma points' square root: :func:`activeslam.core.linalg.psd_sqrt` by Cholesky (with its
    jitter and eigenvalue-clipping fallbacks for singular or slightly indefinite ``P``).
    """
    return psd_sqrt(P, method="cholesky")


def _weighted_sum(W, Y):
    """``sum_s W_s Y[:, s]`` for ``W (s,)``, ``Y (k, s, d)`` -> ``(k, d)``: numpy's ``einsum`` on
    the reference (its summation order, unchanged), the array API's ``tensordot`` elsewhere.
    """
    if isinstance(Y, np.ndarray):
        return np.einsum("s,ksd->kd", W, Y)
    return namespace(Y).tensordot(W, Y, axes=([0], [1]))


def _repeat_rows(x, s: int):
    """``x (k, ...)`` with every row repeated ``s`` times: ``(k * s, ...)`` (a new array)."""
    return namespace(x).repeat(x, s, axis=0)


class UnscentedFilter(GaussianFilter):
    """The sigma-point moment approximation of
    :class:`~activeslam.estimators.gaussian.GaussianFilter`, for any system with the dense
    contract; subclasses name the covariance update form.

    Args:
        alpha: spread of the sigma points (> 0); default 1.
        beta: prior-distribution parameter (finite); 2 is optimal for Gaussians.
        kappa: secondary scaling (finite); ``d + kappa`` must be > 0 for the dimension ``d``
            of every sigma-point set the filter draws (the state dimension ``n``, or with
            ``local`` the ``3R`` robot states and the 5 states of a sighting; checked at use,
            ``ValueError`` naming ``kappa``).
        local: sigma points of the touched states only (see the module docstring); used on a
            system with ``has_structure``, the classic full sets otherwise.

    The system needs ``n``, ``n_measurements``, ``angle_indices``, ``check_controls``,
    ``motion(x (k, n), u (k, ...))``, ``process_noise(x) (k, n, n)``, ``measure(x, j) (k, q)``
    and ``measurement_noise(j) (q, q)``; no Jacobians are used. The local sets also use the
    structure a system declares with ``has_structure``: ``n_robots`` (the first ``3R`` states
    move, the rest are static), ``process_noise_blocks`` and ``measurement_columns``.

    Written once on the array API (:mod:`activeslam.core.arrays`), like the EKFs: the same code
    runs on numpy (the reference) and on torch tensors (``backend=torch``). Index sets (headings,
    a sighting's columns) are built on the host and moved next to the data; the weights are
    computed on the host and moved too.
    """

    #: written once on the array API (numpy, or torch on any device: ``backend=torch``)
    array_api = True

    _parameter_constraints = {
        "alpha": [Real(0, closed="neither")],
        "beta": [Real()],
        "kappa": [Real()],
        "local": [Boolean()],
    }

    @validated
    def __init__(
        self, alpha: float = 1.0, beta: float = 2.0, kappa: float = 0.0, local: bool = True
    ) -> None:
        self.alpha = alpha
        self.beta = beta
        self.kappa = kappa
        self.local = local

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(alpha={self.alpha}, beta={self.beta}, kappa={self.kappa}, "
            f"local={self.local})"
        )

    def _use_structure(self, system) -> bool:
        """The local sets need the block structure (which states a step and a sighting touch)."""
        return self.local and getattr(system, "has_structure", False)

    # ------------------------------------------------------------- sigma points
    def weights(self, n: int) -> tuple[np.ndarray, np.ndarray, float]:
        """Mean weights ``Wm (2n+1,)``, covariance weights ``Wc (2n+1,)``, ``c = sqrt(n+lambda)``.

        Raises ``ValueError`` naming ``estimator.kappa`` when ``n + kappa <= 0``.
        """
        if not n + self.kappa > 0:
            raise ValueError(
                f"estimator.kappa: expected n + kappa > 0 for state dimension "
                f"n={n}, got kappa={self.kappa:g}"
            )
        scaled = self.alpha**2 * (n + self.kappa)  # n + lambda
        lam = scaled - n
        Wm = np.full(2 * n + 1, 0.5 / scaled)
        Wc = Wm.copy()
        Wm[0] = lam / scaled
        Wc[0] = lam / scaled + 1.0 - self.alpha**2 + self.beta
        return Wm, Wc, float(np.sqrt(scaled))

    def _weights_like(self, n: int, like):
        """:meth:`weights` next to ``like`` (its namespace and device) and ``Wc_1 c``, the
        factor of the sigma points' cross-covariances, as a Python float.
        """
        Wm, Wc, c = self.weights(n)
        return asarray_like(Wm, like), asarray_like(Wc, like), float(Wc[1]) * c

    def sigma_points(self, mean: Array, cov: Array) -> tuple[Array, Array]:
        """Sigma points ``X (k, 2n+1, n)`` of ``N(mean, cov)`` and the square root ``L`` used.

        ``X_0 = mean``, ``X_i = mean + c L_i``, ``X_{n+i} = mean - c L_i`` (``L_i`` the i-th
        column of ``L``, ``L L^T = cov``).
        """
        xp = namespace(mean, cov)
        n = mean.shape[1]
        _, _, c = self.weights(n)
        L = robust_cholesky(cov)
        cLT = c * L.mT  # row i is c L_i
        centre = mean[:, None, :]
        return xp.concat([centre, centre + cLT, centre - cLT], axis=1), L

    @staticmethod
    def _mean_and_deviations(Y, Wm, angles: np.ndarray):
        """Weighted mean of ``Y (k, s, d)`` (circular on the host indices ``angles``) and the
        wrapped deviations.
        """
        xp = namespace(Y)
        mean = _weighted_sum(Wm, Y)
        if angles.size:
            angles = index_like(angles, Y)
            ref = Y[:, 0, angles]  # the transformed central point
            d = wrap_angle(Y[:, :, angles] - ref[:, None, :])
            mean[:, angles] = ref + xp.atan2(
                _weighted_sum(Wm, xp.sin(d)), _weighted_sum(Wm, xp.cos(d))
            )
        dev = Y - mean[:, None, :]
        if angles.size:
            dev[:, :, angles] = wrap_angle(dev[:, :, angles])
        return mean, dev

    @staticmethod
    def _weighted_outer(A, Wc, B):
        """``sum_i Wc_i A_i B_i^T`` for ``A (k, s, a)``, ``B (k, s, b)`` -> ``(k, a, b)``."""
        return (A * Wc[None, :, None]).mT @ B

    # ------------------------------------------------------------------ predict
    def predict(self, belief: Belief, system: SystemLike, u: Array) -> Belief:
        """The unscented transform of ``N(m, P)`` through ``f``, plus ``Q`` (eq. 11's moments).

        On a structured system only the robot marginal is transformed (local sigma points).
        """
        u = check_inputs(belief, system, u=u)
        if self._use_structure(system):
            return self._predict_local(belief, system, u)
        m, P = belief.mean, belief.cov
        k, n = m.shape
        Wm, Wc, _ = self._weights_like(n, P)
        X, _ = self.sigma_points(m, P)
        s = X.shape[1]
        Y = system.motion(X.reshape(k * s, n), _repeat_rows(u, s)).reshape(k, s, n)
        angles = np.asarray(system.angle_indices, dtype=int)
        mean, dev = self._mean_and_deviations(Y, Wm, angles)
        cov = sym(self._weighted_outer(dev, Wc, dev) + system.process_noise(m))
        return Belief(mean, cov)

    def _predict_local(self, belief: Belief, system, u) -> Belief:
        """Sigma points of the ``d = 3R`` robot marginal; ``A P_rl`` for the robot-landmark
        block; the landmark block unchanged (see the module docstring).
        """
        m, P = belief.mean, belief.cov
        xp = namespace(m, P)
        k, n = m.shape
        d = 3 * system.n_robots
        Wm, Wc, w1c = self._weights_like(d, P)
        Xr, L = self.sigma_points(m[:, :d], P[:, :d, :d])
        s = Xr.shape[1]
        # full states: the robots' sigma points, the landmarks at their mean
        X = xp.concat([Xr, xp.broadcast_to(m[:, None, d:], (k, s, n - d))], axis=-1)
        Y = system.motion(X.reshape(k * s, n), _repeat_rows(u, s)).reshape(k, s, n)[..., :d]
        angles = np.asarray(system.angle_indices, dtype=int)
        mean_r, dev = self._mean_and_deviations(Y, Wm, angles)
        cov = _copy(P)
        Q = system.process_noise_blocks(m)  # (k, R, 3, 3), at the prior mean
        Prr = self._weighted_outer(dev, Wc, dev)
        for r in range(system.n_robots):
            Prr[:, 3 * r : 3 * r + 3, 3 * r : 3 * r + 3] += Q[:, r]
        cov[:, :d, :d] = sym(Prr)
        # A = Cov(f(X), X) P_rr^-1 = Wc_1 c D^T L^-1, D^T columns dev_i - dev_{d+i}
        Dt = (dev[:, 1 : d + 1] - dev[:, d + 1 :]).mT  # (k, d, d)
        cross = w1c * (Dt @ xp.linalg.solve(L, P[:, :d, d:]))
        cov[:, :d, d:] = cross
        cov[:, d:, :d] = cross.mT
        mean = _copy(m)
        mean[:, :d] = mean_r
        return Belief(mean, cov)

    # ------------------------------------------------------- moments for update
    def _transform_measurement(self, X, Wm, Wc, system, j, Rj):
        """``h_j`` of the sigma points ``X (k, s, n)``: ``z^ (k, q)``, the deviations
        ``dZ (k, s, q)`` and ``S = sum Wc_i dZ_i dZ_i^T + R_j``.
        """
        k, s, n = X.shape
        Z = system.measure(X.reshape(k * s, n), j).reshape(k, s, -1)
        zhat = _weighted_sum(Wm, Z)
        dZ = Z - zhat[:, None, :]
        return zhat, dZ, sym(self._weighted_outer(dZ, Wc, dZ) + Rj)

    def _local_moments(self, m, P, system, j, Rj):
        """Local sigma-point moments of sighting ``j``: ``z^ (k, 2)``, ``U^T = H~ P_c: (k, 2, n)``
        and ``S (k, 2, 2)``, with ``H~ (k, 2, 5)`` the effective Jacobian on ``cols =
        measurement_columns(j)``: ``P_:c H~^T = P_:c P_cc^-1 C_cc`` is the cross-covariance of
        the state with ``z`` (module docstring).
        """
        xp = namespace(m, P)
        host_cols = system.measurement_columns(j)
        d = host_cols.size
        cols = index_like(host_cols, P)
        Wm, Wc, w1c = self._weights_like(d, P)
        Xc, L = self.sigma_points(m[:, cols], P[:, cols][:, :, cols])
        X = xp.repeat(m[:, None, :], Xc.shape[1], axis=1)
        X[:, :, cols] = Xc
        zhat, dZ, S = self._transform_measurement(X, Wm, Wc, system, j, Rj)
        D = dZ[:, 1 : d + 1] - dZ[:, d + 1 :]  # (k, d, 2)
        Ht = w1c * xp.linalg.solve(L.mT, D)  # H~^T = Wc_1 c L^-T D
        return zhat, Ht.mT @ P[:, cols, :], S

    def _moments(self, m, P, system, j):
        """Predicted measurement ``z^ (k, q)``, ``S (k, q, q)``, cross-covariance ``C (k,n,q)``
        from the full sigma-point set.
        """
        n = m.shape[1]
        Wm, Wc, w1c = self._weights_like(n, P)
        X, L = self.sigma_points(m, P)
        zhat, dZ, S = self._transform_measurement(
            X, Wm, Wc, system, j, asarray_like(system.measurement_noise(j), P)
        )
        # C = sum_i Wc_i (X_i - m)(Z_i - z^)^T; X_0 - m = 0 and X_{i}, X_{n+i} - m = +-c L_i with
        # equal weights Wc_i = Wc_1 for i >= 1, so C = Wc_1 c L (dZ_{1..n} - dZ_{n+1..2n}).
        C = w1c * (L @ (dZ[:, 1 : n + 1] - dZ[:, n + 1 :]))
        return zhat, S, C


class UKF(UnscentedFilter):
    """Unscented Kalman filter: sigma points + the standard covariance update ``P - K S K^T``."""

    name = "ukf"
    covariance_update = STANDARD


class JosephUKF(UnscentedFilter):
    """Unscented Kalman filter with the Joseph-form covariance update (eq. 12 of the paper):
    ``P' = [I, -K] [[P, C], [C^T, S]] [I, -K]^T`` with the sigma-point ``C`` and ``S``.

    With the optimal gain it equals :class:`UKF` in exact arithmetic; the form stays symmetric
    PSD for any gain. No compiled kernel: it runs on the numpy reference (or on torch tensors,
    ``backend=torch``).
    """

    name = "joseph_ukf"
    covariance_update = JOSEPH
