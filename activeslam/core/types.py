"""Shared data types: the batched Gaussian ``Belief``, one step's ``Measurements``, the
``CostTerms`` of a batch of rollouts.

They live in the lowest layer because every layer passes them around: the SLAM model produces
measurements, estimators map beliefs to beliefs, costs return terms, optimizers read totals.

Every array is batched over K sampled trajectories: a belief is ``mean (K, n)`` and
``cov (K, n, n)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from activeslam.core.validation import as_finite_array, check_covariance


@dataclass(frozen=True)
class Belief:
    """A batch of Gaussian beliefs: ``mean (K, n)``, ``cov (K, n, n)``.

    Construction checks shapes only (cheap, done every step); :meth:`checked` also checks that
    the values are finite and each covariance symmetric PSD (done once at the entry points).
    """

    mean: np.ndarray
    cov: np.ndarray

    def __post_init__(self) -> None:
        # shapes only (np.shape reads ``.shape``: numpy arrays and torch tensors alike)
        m, P = np.shape(self.mean), np.shape(self.cov)
        if len(m) != 2:
            raise ValueError(f"belief.mean: expected shape (K, n), got {m}")
        if P != (m[0], m[1], m[1]):
            raise ValueError(f"belief.cov: expected shape {(m[0], m[1], m[1])}, got {P}")

    @classmethod
    def checked(cls, mean: Any, cov: Any, name: str = "belief") -> Belief:
        """A belief from ``mean (K, n)`` and ``cov (K, n, n)``, checked: finite, symmetric PSD."""
        mean = as_finite_array(f"{name}.mean", mean, ndim=2)
        cov = check_covariance(f"{name}.cov", cov, mean.shape[1], batched=True)
        if cov.shape[0] != mean.shape[0]:
            raise ValueError(f"{name}.cov: expected {mean.shape[0]} matrices, got {cov.shape[0]}")
        return cls(mean, cov)

    @classmethod
    def tile(cls, mean: Any, cov: Any, K: int) -> Belief:
        """The same prior ``mean (n,)``, ``cov (n, n)`` for K samples (validated)."""
        mean = as_finite_array("prior_mean", mean, ndim=1)
        cov = check_covariance("prior_cov", cov, mean.shape[0])
        return cls(np.tile(mean, (K, 1)), np.tile(cov, (K, 1, 1)))

    @property
    def K(self) -> int:
        """Number of samples (beliefs) in the batch."""
        return int(self.mean.shape[0])

    @property
    def n(self) -> int:
        """State dimension."""
        return int(self.mean.shape[1])

    def __getitem__(self, idx: Any) -> Belief:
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

    def __post_init__(self) -> None:
        z, vis = np.shape(self.z), np.shape(self.visible)
        if len(z) != 3 or z[2] != 2:
            raise ValueError(f"measurements.z: expected shape (K, J, 2), got {z}")
        dtype = getattr(self.visible, "dtype", None)  # numpy bool or torch.bool
        if vis != z[:2] or str(dtype).rsplit(".", 1)[-1] != "bool":
            raise ValueError(
                f"measurements.visible: expected a boolean array of shape {z[:2]}, "
                f"got {dtype} {vis}"
            )

    def __getitem__(self, idx: Any) -> Measurements:
        idx = np.atleast_1d(np.arange(self.z.shape[0])[idx])
        return Measurements(self.z[idx], self.visible[idx])


@dataclass(frozen=True)
class CostTerms:
    """Costs of K rollouts: ``total (K,)``, the named ``terms`` (each ``(K,)``) and ``feasible``.

    A cost returns ``terms`` with at least ``goal``, ``uncertainty`` and ``control`` and their
    weighted sum as ``total``; ``feasible`` defaults to all True. The planning problem then marks
    the rollouts that entered an obstacle's safety circle infeasible and sets their ``total`` (and
    any NaN total) to ``+inf`` (:meth:`activeslam.planning.problem.PlanningProblem.score`).
    """

    total: np.ndarray
    terms: dict[str, np.ndarray]
    feasible: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:

        if self.feasible is None:
            object.__setattr__(self, "feasible", np.ones(np.shape(self.total), dtype=bool))

    @property
    def K(self) -> int:
        """Number of plans scored."""
        return self.total.shape[0]
