"""The standardized search space: the coordinates every optimizer searches in.

A point ``z`` of the space is an ``m``-vector whose start distribution is exactly ``N(0, I)``:
the distribution every built-in sampler (``random``, ``cem``, ``pi2``, ``cmaes``, ...) starts from.
The map from ``z`` to a plan folds in everything a search would otherwise have to know:

    u = c_0 + L z                  (L = E Lambda^(1/2), C_0 = E Lambda E^T: the shaped start
                                    covariance along its principal axes; c_0 its centre)
    u <- clip(u, lower, upper)     (the plan box, applied in these coordinates)
    theta = chart.to_plan(u)       (the end-point chart; the identity for a problem without one)

``C_0`` is the planning problem's start covariance, shaped by the plan's kinematics so that no
direction moves a robot's end point by much more than ``scenario.endpoint_init_std``
(:meth:`activeslam.model.scenario.Scenario.initial_covariance`), and the chart
(:class:`activeslam.model.chart.EndPointChart`) makes the end points linear in ``u``. So an
optimizer that knows nothing about either and samples ``N(0, sigma^2 I)`` with ``sigma = 1``
starts exactly where the built-in samplers start, and ``random`` is the best of ``N`` draws of
``N(0, I)``.

Every ``z`` maps to a plan inside the box: the space itself is unbounded. :meth:`project` gives
the point that stands for what was evaluated (the box applied), and :meth:`box` the box as the
linear inequalities ``G z <= h`` for methods that want hard constraints.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["SearchSpace", "covariance_root", "principal_root"]


def covariance_root(cov: NDArray[np.float64]) -> NDArray[np.float64]:
    """``L`` with ``L L^T = cov`` (Cholesky; a symmetric root by ``eigh`` when ``cov`` is
    singular, e.g. a shaped start with a zero direction).
    """
    try:
        return np.asarray(np.linalg.cholesky(cov), dtype=np.float64)
    except np.linalg.LinAlgError:
        eigval, eigvec = np.linalg.eigh(0.5 * (cov + cov.T))
        return eigvec * np.sqrt(np.clip(eigval, 0.0, None))


def principal_root(cov: NDArray[np.float64]) -> NDArray[np.float64]:
    """``L = E Lambda^(1/2)`` with ``cov = E Lambda E^T``: the root whose coordinates are the
    principal axes of ``cov`` (``diag(sqrt(cov))`` itself for a diagonal ``cov``).

    In these coordinates a covariance that is diagonal in ``cov``'s principal axes is diagonal,
    so a diagonal search in ``z`` keeps the start's shape (``optimizer.covariance: diagonal``).
    """
    if not np.any(cov - np.diag(np.diag(cov))):
        return np.diag(np.sqrt(np.clip(np.diag(cov), 0.0, None)))
    eigval, eigvec = np.linalg.eigh(0.5 * (cov + cov.T))
    return eigvec * np.sqrt(np.clip(eigval, 0.0, None))


@dataclass(frozen=True)
class SearchSpace:
    """Standardized coordinates ``z`` of a problem's plans (see the module docstring).

    Args:
        centre: ``c_0 (m,)``, the start distribution's centre in chart coordinates.
        root: ``L (m, m)`` with ``L L^T = C_0``.
        lower, upper: the plan box ``(m,)``, applied to ``u = c_0 + L z``.
        chart: an object with ``to_plan(u)`` and ``from_plan(theta)`` (``(K, m)`` each), or
            ``None`` for plain plan coordinates.
        sequences: the plan's time series, index arrays into ``u`` in time order (a planning
            problem's: each robot's accelerations and duration fractions,
            :meth:`activeslam.model.controls.PiecewiseAcceleration.sequences`); ``None``: the
            whole vector is one series.
    """

    centre: NDArray[np.float64]
    root: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    chart: Any = None
    sequences: tuple[NDArray[np.intp], ...] | None = field(default=None, compare=False)
    _pinv: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("centre", "root", "lower", "upper"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))
        m = self.centre.shape[0]
        if self.root.shape != (m, m) or self.lower.shape != (m,) or self.upper.shape != (m,):
            raise ValueError(
                f"space: expected centre (m,), root (m, m), lower and upper (m,); got "
                f"{self.centre.shape}, {self.root.shape}, {self.lower.shape}, {self.upper.shape}"
            )
        object.__setattr__(self, "_pinv", np.linalg.pinv(self.root))

    @classmethod
    def of(
        cls,
        mean: NDArray[np.float64],
        cov: NDArray[np.float64],
        lower: NDArray[np.float64],
        upper: NDArray[np.float64],
        chart: Any = None,
        sequences: tuple[NDArray[np.intp], ...] | None = None,
    ) -> SearchSpace:
        """The space of a start distribution ``N(mean, cov)`` over plans (``mean`` in plan
        coordinates; with a chart, ``cov`` is the covariance in chart coordinates).
        """
        lower, upper = np.asarray(lower, float), np.asarray(upper, float)
        start = np.clip(np.asarray(mean, float), lower, upper)
        centre = start if chart is None else chart.from_plan(start[None])[0]
        root = principal_root(np.asarray(cov, float))
        return cls(centre, root, lower, upper, chart, sequences)

    @property
    def dim(self) -> int:
        """``m``, the number of coordinates."""
        return int(self.centre.shape[0])

    def _chart_points(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        u = self.centre + np.atleast_2d(np.asarray(z, float)) @ self.root.T
        return np.clip(u, self.lower, self.upper)

    def to_plan(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """Plans ``(K, m)`` of points ``z (K, m)`` (always inside the box)."""
        u = self._chart_points(z)
        return u if self.chart is None else np.atleast_2d(self.chart.to_plan(u))

    def project(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """The points ``(K, m)`` whose images are the plans of ``z`` with the box applied
        (``z`` itself when ``c_0 + L z`` is inside the box).
        """
        return (self._chart_points(z) - self.centre) @ self._pinv.T

    def from_plan(self, thetas: NDArray[np.float64]) -> NDArray[np.float64]:
        """Points ``(K, m)`` of plans ``thetas (K, m)`` (the inverse of :meth:`to_plan` where
        the chart's repair converged).
        """
        thetas = np.clip(np.atleast_2d(np.asarray(thetas, float)), self.lower, self.upper)
        u = thetas if self.chart is None else self.chart.from_plan(thetas)
        return (u - self.centre) @ self._pinv.T

    def around(self, offset: NDArray[np.float64], scale: float) -> SearchSpace:
        """The space whose ``z'`` is this one's ``offset + scale z'``: a restart's, centred at
        ``offset`` with its start distribution ``N(offset, scale^2 I)`` here.
        """
        offset = np.asarray(offset, float)
        if not np.any(offset) and scale == 1.0:
            return self
        return SearchSpace(
            self.centre + self.root @ offset,
            scale * self.root,
            self.lower,
            self.upper,
            self.chart,
            self.sequences,
        )

    def series(self) -> tuple[NDArray[np.intp], ...]:
        """:attr:`sequences`, or the whole vector as one series when there are none."""
        return self.sequences if self.sequences is not None else (np.arange(self.dim),)

    def axes(self) -> NDArray[np.float64]:
        """``E (m, m)``: the unit directions in ``u`` of the coordinates of ``z`` (the root's
        columns normalised; a zero column stays zero). A noise ``e`` given per coordinate of
        ``u`` is the point ``e @ E`` here: ``u - c_0 = C_0^(1/2) e`` with ``C_0^(1/2) = E
        Lambda^(1/2) E^T`` the symmetric root, so a white ``e`` is ``N(0, I)`` here and a
        correlated one keeps its correlation along the series of ``u``.
        """
        norms = np.linalg.norm(self.root, axis=0)
        return np.divide(self.root, norms, out=np.zeros_like(self.root), where=norms > 0)

    def shift(self, z: NDArray[np.float64], steps: int = 1) -> NDArray[np.float64]:
        """Points ``(K, m)`` of ``z`` advanced by ``steps`` entries along every series of ``u``
        (chart coordinates, before the box), the last entry repeated into the freed tail: a
        receding-horizon warm start, whose plan begins where the previous one was ``steps``
        segments on.
        """
        u = self.centre + np.atleast_2d(np.asarray(z, float)) @ self.root.T
        out = u.copy()
        for idx in self.series():
            k = min(steps, idx.size - 1) if idx.size else 0
            if k > 0:
                out[:, idx[:-k]] = u[:, idx[k:]]
                out[:, idx[-k:]] = u[:, idx[-1:]]
        return (out - self.centre) @ self._pinv.T

    def box(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The box as ``(G, h)`` with ``G z <= h`` (``2m`` rows: upper bounds, then lower)."""
        G = np.vstack([self.root, -self.root])
        h = np.concatenate([self.upper - self.centre, self.centre - self.lower])
        return G, h
