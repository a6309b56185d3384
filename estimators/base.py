"""The ``Estimator`` interface, the batched ``Belief`` and ``Measurements`` it works on.

Every estimator is batched over K sampled trajectories: a belief is ``mean (K, n)`` and
``cov (K, n, n)``. ``predict`` and ``update`` are pure: they return a new :class:`Belief` and
never mutate their inputs.

Within one time step the visible sightings are processed sequentially in the order of
``system.pairs`` (observer robot 1's landmarks, then the robots it sees, then robot 2's, ...),
each sighting one update with its own 2x2 noise; a sample for which sighting ``j`` is not visible
is left unchanged by that update.

A new estimator is one module with a subclass of :class:`Estimator` plus one YAML in
``conf/estimator/`` whose ``_target_`` names it; the conformance suite picks it up from there.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from activeslam.validation import as_finite_array, check_covariance


@dataclass(frozen=True)
class Belief:
    """A batch of Gaussian beliefs: ``mean (K, n)``, ``cov (K, n, n)``.

    Construction checks shapes only (cheap, done every step); :meth:`checked` also checks that
    the values are finite and each covariance symmetric PSD (done once at the entry points).
    """

    mean: np.ndarray
    cov: np.ndarray

    def __post_init__(self):
        m, P = np.asarray(self.mean), np.asarray(self.cov)
        if m.ndim != 2:
            raise ValueError(f"belief.mean: expected shape (K, n), got {m.shape}")
        if P.shape != (m.shape[0], m.shape[1], m.shape[1]):
            raise ValueError(
                f"belief.cov: expected shape {(m.shape[0], m.shape[1], m.shape[1])}, got {P.shape}"
            )

    @classmethod
    def checked(cls, mean, cov, name: str = "belief") -> Belief:
        mean = as_finite_array(f"{name}.mean", mean, ndim=2)
        cov = check_covariance(f"{name}.cov", cov, mean.shape[1], batched=True)
        if cov.shape[0] != mean.shape[0]:
            raise ValueError(f"{name}.cov: expected {mean.shape[0]} matrices, got {cov.shape[0]}")
        return cls(mean, cov)

    @classmethod
    def tile(cls, mean, cov, K: int) -> Belief:
        """The same prior ``mean (n,)``, ``cov (n, n)`` for K samples (validated)."""
        mean = as_finite_array("prior_mean", mean, ndim=1)
        cov = check_covariance("prior_cov", cov, mean.shape[0])
        return cls(np.tile(mean, (K, 1)), np.tile(cov, (K, 1, 1)))

    @property
    def K(self) -> int:
        return self.mean.shape[0]

    @property
    def n(self) -> int:
        return self.mean.shape[1]

    def __getitem__(self, idx) -> Belief:
        """Select samples: ``belief[idx]`` keeps the batch axis."""
        idx = np.atleast_1d(np.arange(self.K)[idx])
        return Belief(self.mean[idx], self.cov[idx])


@dataclass(frozen=True)
class Measurements:
    """One step's sightings for K samples: ``z (K, J, 2)`` and ``visible (K, J)``.

    ``j`` indexes ``system.pairs``; only the visible entries are used.
    """

    z: np.ndarray
    visible: np.ndarray

    def __post_init__(self):
        z, vis = np.asarray(self.z), np.asarray(self.visible)
        if z.ndim != 3 or z.shape[2] != 2:
            raise ValueError(f"measurements.z: expected shape (K, J, 2), got {z.shape}")
        if vis.shape != z.shape[:2] or vis.dtype != bool:
            raise ValueError(
                f"measurements.visible: expected a boolean array of shape {z.shape[:2]}, "
                f"got {vis.dtype} {vis.shape}"
            )

    def __getitem__(self, idx) -> Measurements:
        idx = np.atleast_1d(np.arange(self.z.shape[0])[idx])
        return Measurements(self.z[idx], self.visible[idx])


def check_inputs(belief: Belief, system, u=None, measurements: Measurements | None = None):
    """Shape and finiteness checks shared by every estimator's ``predict`` / ``update``."""
    if not isinstance(belief, Belief):
        raise ValueError(f"belief: expected a Belief, got {type(belief).__name__}")
    if belief.n != system.n:
        raise ValueError(f"belief.mean: expected state dimension {system.n}, got {belief.n}")
    if u is not None:
        u = system.check_controls("u", u)
        if u.shape[0] != belief.K:
            raise ValueError(f"u: expected {belief.K} control rows (one per sample), got {u.shape[0]}")
    if measurements is not None:
        if not isinstance(measurements, Measurements):
            raise ValueError(
                f"measurements: expected a Measurements, got {type(measurements).__name__}"
            )
        want = (belief.K, system.n_measurements, 2)
        if measurements.z.shape != want:
            raise ValueError(f"measurements.z: expected shape {want}, got {measurements.z.shape}")
        if not np.all(np.isfinite(measurements.z[measurements.visible])):
            raise ValueError("measurements.z: expected finite values for the visible sightings")
    return u


class Estimator(ABC):
    """A batched Bayesian filter for :class:`activeslam.system.System`.

    Subclasses implement :meth:`predict` and :meth:`update`; both return a new belief.
    """

    #: short name used in result tables
    name: str = "estimator"

    @abstractmethod
    def predict(self, belief: Belief, system, u: np.ndarray) -> Belief:
        """Propagate ``belief`` one step with controls ``u (K, R, 2)`` = ``(V, omega)``."""

    @abstractmethod
    def update(self, belief: Belief, system, measurements: Measurements) -> Belief:
        """Fuse one step's visible sightings, in ``system.pairs`` order."""

    def innovation(self, belief: Belief, system, measurements: Measurements, j: int):
        """Innovation of sighting ``j`` against ``belief``, for every sample (visible or not).

        Returns ``(residual (K, q), S (K, q, q))``: the measured ``z_j`` minus the filter's
        predicted measurement, and the innovation covariance the filter would use for this
        sighting's update; used for NIS consistency checks (the caller masks the samples for which
        ``j`` is not visible). This default is the first-order (EKF) form
        ``z_j - h_j(m)``, ``S = H_j P H_j^T + R_j``; an estimator with another moment
        approximation (e.g. sigma points) overrides it.
        """
        check_inputs(belief, system, measurements=measurements)
        m, P = belief.mean, belief.cov
        H = system.measurement_jacobian(m, j)
        S = H @ P @ np.swapaxes(H, -1, -2) + system.measurement_noise(j)
        return measurements.z[:, j] - system.measure(m, j), 0.5 * (S + np.swapaxes(S, -1, -2))

    def step(self, belief: Belief, system, u: np.ndarray, measurements: Measurements) -> Belief:
        """``update(predict(belief, u), measurements)``."""
        return self.update(self.predict(belief, system, u), system, measurements)

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"
