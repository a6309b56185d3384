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
A Gaussian filter with a new moment approximation or covariance form can instead subclass
:class:`activeslam.estimators.gaussian.GaussianFilter`, which supplies the update loop and both
forms.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, Protocol, runtime_checkable

from activeslam.core.arrays import Array, asarray_like, namespace
from activeslam.core.linalg import sym
from activeslam.core.types import Belief, Measurements

__all__ = ["Belief", "Estimator", "EstimatorProtocol", "Measurements", "check_inputs"]

#: the model an estimator filters, :class:`activeslam.model.system.System` (a layer above this
#: one, so it is typed structurally here: ``n``, ``pairs``, ``motion``, ``measure``, ...)
SystemLike = Any


@runtime_checkable
class EstimatorProtocol(Protocol):
    """The estimator interface: a batched Bayesian filter of K sampled trajectories.

    What the rollout (:func:`activeslam.rollout.simulate.simulate`), the planning problem and
    the conformance suite call. Every belief is batched: ``mean (K, n)``, ``cov (K, n, n)``;
    ``predict`` and ``update`` are pure (they return a new :class:`Belief` and never mutate
    their inputs). :class:`Estimator` (the base class the registry builds) satisfies it.

    Attributes:
        name: short name used in result tables.
        array_api: ``True`` when ``predict`` / ``update`` run on torch tensors too
            (``backend=torch``); ``False``: numpy only.
    """

    name: str
    array_api: bool

    def predict(self, belief: Belief, system: SystemLike, u: Array) -> Belief:
        """Propagate the belief one step.

        Args:
            belief: ``mean (K, n)``, ``cov (K, n, n)``.
            system: the model (``n`` states, ``R`` robots).
            u: the controls ``(K, R, 2)``, ``(V, omega)`` per robot.

        Returns:
            The predicted belief, ``mean (K, n)``, ``cov (K, n, n)``.
        """
        ...

    def update(self, belief: Belief, system: SystemLike, measurements: Measurements) -> Belief:
        """Fuse one step's visible sightings, one update each, in ``system.pairs`` order.

        Args:
            belief: ``mean (K, n)``, ``cov (K, n, n)``.
            system: the model, with ``J = len(system.pairs)`` sightings.
            measurements: ``z (K, J, 2)`` and ``visible (K, J)``; a sample for which sighting
                ``j`` is not visible is left unchanged by that update.

        Returns:
            The posterior belief, ``mean (K, n)``, ``cov (K, n, n)``.
        """
        ...

    def step(
        self, belief: Belief, system: SystemLike, u: Array, measurements: Measurements
    ) -> Belief:
        """``update(predict(belief, system, u), system, measurements)``: shapes as there."""
        ...

    def innovation(
        self, belief: Belief, system: SystemLike, measurements: Measurements, j: int
    ) -> tuple[Array, Array]:
        """The innovation of sighting ``j`` against ``belief``, for every sample.

        Args:
            belief: ``mean (K, n)``, ``cov (K, n, n)``.
            system: the model.
            measurements: ``z (K, J, 2)``, ``visible (K, J)``.
            j: index into ``system.pairs``.

        Returns:
            ``(residual (K, 2), S (K, 2, 2))``: the measured ``z_j`` minus the predicted
            measurement, and the innovation covariance this filter's update would use.
        """
        ...


def check_inputs(
    belief: Belief,
    system: SystemLike,
    u: Array | None = None,
    measurements: Measurements | None = None,
) -> Array | None:
    """Shape and finiteness checks shared by every estimator's ``predict`` / ``update``."""
    if not isinstance(belief, Belief):
        raise ValueError(f"belief: expected a Belief, got {type(belief).__name__}")
    if belief.n != system.n:
        raise ValueError(f"belief.mean: expected state dimension {system.n}, got {belief.n}")
    if u is not None:
        u = system.check_controls("u", u)
        if u.shape[0] != belief.K:
            raise ValueError(
                f"u: expected {belief.K} control rows (one per sample), got {u.shape[0]}"
            )
    if measurements is not None:
        if not isinstance(measurements, Measurements):
            raise ValueError(
                f"measurements: expected a Measurements, got {type(measurements).__name__}"
            )
        want = (belief.K, system.n_measurements, 2)
        if tuple(measurements.z.shape) != want:
            raise ValueError(
                f"measurements.z: expected shape {want}, got {tuple(measurements.z.shape)}"
            )
        xp = namespace(measurements.z)
        if not bool(xp.all(xp.isfinite(measurements.z[measurements.visible]))):
            raise ValueError("measurements.z: expected finite values for the visible sightings")
    return u


class Estimator(ABC):
    """A batched Bayesian filter for :class:`activeslam.model.system.System`.

    Subclasses implement :meth:`predict` and :meth:`update`; both return a new belief.
    """

    #: short name used in result tables
    name: str = "estimator"
    #: ``True`` when ``predict`` / ``update`` are written on the array API (they run on torch
    #: tensors too, so ``backend=torch`` may use them); ``False``: numpy only
    array_api: bool = False

    @abstractmethod
    def predict(self, belief: Belief, system: SystemLike, u: Array) -> Belief:
        """Propagate ``belief`` one step with controls ``u (K, R, 2)`` = ``(V, omega)``."""

    @abstractmethod
    def update(self, belief: Belief, system: SystemLike, measurements: Measurements) -> Belief:
        """Fuse one step's visible sightings, in ``system.pairs`` order."""

    def innovation(
        self, belief: Belief, system: SystemLike, measurements: Measurements, j: int
    ) -> tuple[Array, Array]:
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
        S = H @ P @ H.mT + asarray_like(system.measurement_noise(j), P)
        return measurements.z[:, j] - system.measure(m, j), sym(S)

    def step(
        self, belief: Belief, system: SystemLike, u: Array, measurements: Measurements
    ) -> Belief:
        """``update(predict(belief, u), measurements)``."""
        return self.update(self.predict(belief, system, u), system, measurements)

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"
