"""A linear-Gaussian system with the same dense contract as :class:`activeslam.model.system.System`.

Model, for a batch of K states ``x (K, n)`` and controls ``u (K, p)``::

    x' = A x + B u + w,    w ~ N(0, Q)
    z_j = H_j x + v_j,     v_j ~ N(0, R_j),    j = 0 .. J-1,   z_j in R^2

On this model the Kalman filter is the exact Bayesian filter, so every estimator must reproduce
:func:`kalman_filter` (the conformance suite's "exact on a linear-Gaussian model" check). The
model has no angles (``angle_indices`` is empty) and no block structure (``has_structure`` is
False), so estimators use their dense paths on it.

:func:`kalman_filter` is an independent reference written differently from the estimators: one
sample at a time, and all of a step's visible sightings fused *jointly* in information form::

    P+ = (P^-1 + H_v^T R_v^-1 H_v)^-1,   m+ = P+ (P^-1 m + H_v^T R_v^-1 z_v)

with ``H_v``, ``R_v`` and ``z_v`` the visible sightings stacked (``R_v`` block diagonal). For
independent measurement noises this equals the sequential one-sighting-at-a-time update the
estimators perform, in any order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from activeslam.core.types import Measurements
from activeslam.core.validation import as_finite_array, check_covariance


@dataclass(frozen=True)
class LinearGaussianModel:
    """``x' = A x + B u + w``, ``z_j = H_j x + v_j`` with Gaussian ``w``, ``v_j``.

    Args:
        transition_matrix: ``A (n, n)``.
        control_matrix: ``B (n, p)`` (``p`` may be 0).
        process_noise_cov: ``Q (n, n)``, symmetric PSD.
        measurement_matrices: ``H (J, 2, n)``, one ``2 x n`` matrix per sighting ``j``.
        measurement_noise_covs: ``R (J, 2, 2)``, each symmetric positive definite.

    Raises ``ValueError`` naming the argument for wrong shapes, non-finite values, or noise
    covariances that are not symmetric PSD (``R_j`` must be positive definite).
    """

    transition_matrix: np.ndarray
    control_matrix: np.ndarray
    process_noise_cov: np.ndarray
    measurement_matrices: np.ndarray
    measurement_noise_covs: np.ndarray
    pairs: np.ndarray = field(init=False, repr=False)

    #: no robot/landmark block structure: estimators must use the dense forms
    has_structure = False

    def __post_init__(self) -> None:
        A = as_finite_array("transition_matrix", self.transition_matrix, ndim=2)
        if A.shape[0] != A.shape[1] or A.shape[0] < 1:
            raise ValueError(
                f"transition_matrix: expected a square (n, n) matrix with n >= 1, "
                f"got shape {A.shape}"
            )
        n = A.shape[0]
        B = np.asarray(self.control_matrix, dtype=float)
        if B.size == 0:
            B = np.zeros((n, 0))
        B = as_finite_array("control_matrix", B, shape=(n, None))
        Q = check_covariance("process_noise_cov", self.process_noise_cov, n)
        H = as_finite_array("measurement_matrices", self.measurement_matrices)
        if H.size == 0:
            H = np.zeros((0, 2, n))
        H = as_finite_array("measurement_matrices", H, shape=(None, 2, n))
        J = H.shape[0]
        R = np.asarray(self.measurement_noise_covs, dtype=float)
        if R.size == 0 and J == 0:
            R = np.zeros((0, 2, 2))
        R = as_finite_array("measurement_noise_covs", R, shape=(J, 2, 2))
        if J:
            check_covariance("measurement_noise_covs", R, 2, batched=True)
            if np.min(np.linalg.eigvalsh(R)) <= 0:
                raise ValueError("measurement_noise_covs: expected positive definite matrices")
        for name, arr in (
            ("transition_matrix", A),
            ("control_matrix", B),
            ("process_noise_cov", Q),
            ("measurement_matrices", H),
            ("measurement_noise_covs", R),
        ):
            arr = np.array(arr, dtype=float, copy=True)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        pairs = np.stack([np.zeros(J, dtype=int), np.arange(J)], axis=1).reshape(-1, 2)
        pairs.setflags(write=False)
        object.__setattr__(self, "pairs", pairs)

    # ------------------------------------------------------------------ layout
    @property
    def n(self) -> int:
        """State dimension."""
        return self.transition_matrix.shape[0]

    @property
    def n_controls(self) -> int:
        """Control dimension ``p``."""
        return self.control_matrix.shape[1]

    @property
    def n_measurements(self) -> int:
        """Number ``J`` of sightings per step (``pairs`` is ``(0, j)`` for each, for parity)."""
        return self.measurement_matrices.shape[0]

    @property
    def angle_indices(self) -> np.ndarray:
        """No state component is an angle."""
        return np.zeros(0, dtype=int)

    def check_state(self, name: str, x: ArrayLike) -> np.ndarray:
        """Validate a batch of states ``(K, n)``."""
        return as_finite_array(name, x, shape=(None, self.n))

    def check_controls(self, name: str, u: ArrayLike) -> np.ndarray:
        """Validate controls ``(K, p)``."""
        return as_finite_array(name, u, shape=(None, self.n_controls))

    # ------------------------------------------------------------------ motion
    def motion(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``A x + B u``: ``x (K, n)``, ``u (K, p)`` -> ``(K, n)``."""
        return x @ self.transition_matrix.T + u @ self.control_matrix.T

    def motion_jacobian(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``A`` for every sample: ``(K, n, n)``."""
        return np.broadcast_to(self.transition_matrix, (x.shape[0], self.n, self.n)).copy()

    def process_noise(self, x: np.ndarray) -> np.ndarray:
        """``Q`` for every sample: ``(K, n, n)``."""
        return np.broadcast_to(self.process_noise_cov, (x.shape[0], self.n, self.n)).copy()

    def sample_motion(self, x: np.ndarray, u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """True-state step ``A x + B u + w``, ``w ~ N(0, Q)``."""
        w = rng.multivariate_normal(
            np.zeros(self.n), self.process_noise_cov, size=x.shape[0], method="eigh"
        )
        return self.motion(x, u) + w

    # ------------------------------------------------------------ measurements
    def measure(self, x: np.ndarray, j: int) -> np.ndarray:
        """``H_j x``: ``(K, 2)``."""
        return x @ self.measurement_matrices[j].T

    def measurement_jacobian(self, x: np.ndarray, j: int) -> np.ndarray:
        """``H_j`` for every sample: ``(K, 2, n)``."""
        return np.broadcast_to(self.measurement_matrices[j], (x.shape[0], 2, self.n)).copy()

    def measurement_noise(self, j: int) -> np.ndarray:
        """``R_j``: ``(2, 2)``."""
        return self.measurement_noise_covs[j].copy()

    def measure_all(self, x: np.ndarray) -> np.ndarray:
        """``H_j x`` for every sighting: ``(K, J, 2)``."""
        return np.einsum("jqn,kn->kjq", self.measurement_matrices, x)

    def visible(self, x: np.ndarray) -> np.ndarray:
        """Every sighting is available: ``(K, J)`` of True (tests mask them as they need)."""
        return np.ones((x.shape[0], self.n_measurements), dtype=bool)

    def sample_measurements(self, x: np.ndarray, rng: np.random.Generator | None) -> Measurements:
        """Noisy measurements ``H_j x + v_j`` of the true state; ``rng=None``: noise-free."""
        z = self.measure_all(x)
        if rng is not None:
            L = np.linalg.cholesky(self.measurement_noise_covs)  # (J, 2, 2)
            z = z + np.einsum("jab,kjb->kja", L, rng.standard_normal(z.shape))
        return Measurements(z=z, visible=self.visible(x))


def kalman_filter(
    model: LinearGaussianModel,
    prior_mean: ArrayLike,
    prior_cov: ArrayLike,
    controls: ArrayLike,
    z: ArrayLike,
    visible: ArrayLike,
) -> tuple[np.ndarray, np.ndarray]:
    """Reference Kalman filter for one trajectory (predict, then update, every step).

    Args:
        model: the linear-Gaussian model.
        prior_mean: ``(n,)``; prior_cov: ``(n, n)`` symmetric positive definite.
        controls: ``(T, p)``; z: ``(T, J, 2)``; visible: ``(T, J)`` booleans.

    Returns:
        ``(means (T, n), covs (T, n, n))``: the filtered belief after each step's update. A
        step's visible sightings are fused jointly in information form (see module docstring).
    """
    n, J = model.n, model.n_measurements
    m = as_finite_array("prior_mean", prior_mean, shape=(n,))
    P = check_covariance("prior_cov", prior_cov, n)
    controls = as_finite_array("controls", controls, shape=(None, model.n_controls))
    T = controls.shape[0]
    z = np.asarray(z, dtype=float)
    if z.shape != (T, J, 2):
        raise ValueError(f"z: expected shape {(T, J, 2)}, got {z.shape}")
    visible = np.asarray(visible, dtype=bool)
    if visible.shape != (T, J):
        raise ValueError(f"visible: expected shape {(T, J)}, got {visible.shape}")
    A, B, Q = model.transition_matrix, model.control_matrix, model.process_noise_cov
    means, covs = np.empty((T, n)), np.empty((T, n, n))
    for t in range(T):
        m = A @ m + B @ controls[t]
        P = A @ P @ A.T + Q
        vis = np.flatnonzero(visible[t])
        if vis.size:
            H = model.measurement_matrices[vis].reshape(-1, n)
            Rinv = np.zeros((2 * vis.size, 2 * vis.size))
            for i, j in enumerate(vis):
                Rinv[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = np.linalg.inv(
                    model.measurement_noise_covs[j]
                )
            Pinv = np.linalg.inv(P)
            P_post = np.linalg.inv(Pinv + H.T @ Rinv @ H)
            m = P_post @ (Pinv @ m + H.T @ Rinv @ z[t, vis].ravel())
            P = 0.5 * (P_post + P_post.T)
        means[t], covs[t] = m, P
    return means, covs
