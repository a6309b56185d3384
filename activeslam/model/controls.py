"""Plan parameters to controls: piecewise-constant rotational acceleration, eq. (29) of the paper.

For each robot the angular acceleration is constant over S segments of durations
``dT_1, ..., dT_S`` summing to the horizon ``T``. A plan is::

    theta_r = (v_1, a_1, ..., v_{S-1}, a_{S-1}, a_S)          (2S - 1 numbers per robot)

with ``a_i`` the accelerations (rad/s^2) and ``v_i`` in ``[0, 1]`` the durations written by
*stick breaking*: every segment gets ``min_duration`` and the free time ``F = T - S min_duration``
is handed out in turn, segment ``i`` taking the fraction ``v_i`` of what is left::

    dT_i = min_duration + v_i (F - sum_{j<i} (dT_j - min_duration)),   i < S
    dT_S = min_duration + (what is left)

Why not S raw durations normalised to sum to ``T`` (the earlier form): their common scale had no
effect on the plan, a flat direction of the cost along which sampling optimizers' spreads grew
and durations drifted to their bounds. Here the map from ``(v_1, ..., v_{S-1})`` to the segment
ends is one-to-one (triangular, with a non-zero diagonal while free time is left), every point of
the box ``[0, 1]`` is a valid plan (so every optimizer, sampling or gradient, searches the same
box), each duration is at least ``min_duration``, and equal durations ``T/S`` are
``v_i = 1 / (S - i + 1)``: the initial mean.

and a multi-robot plan concatenates the robots' parameter vectors. The rotational speed integrates
the acceleration from its initial value, eq. (29)::

    omega(t_k) = omega(t_{k-1}) + a(t_{k-1}) dt

and the linear speed ``V_r`` is constant.

Time discretisation (our choice; the paper integrates with ``dt`` and says no more). Step ``k``
covers ``[t_k, t_{k+1}]``. Its acceleration ``a_k`` is the *mean* of the piecewise-constant
``a(t)`` over the step (a step that straddles a segment end mixes the two segments by their
overlap), so ``omega(t_k) = omega(t_0) + sum_{i<k} a_i dt`` (eq. 29) equals the continuous
``omega(t_k)`` exactly: a segment end is not rounded to the step grid (rounding it would leave
a persistent rotational-speed error of up to ``|a_{i+1} - a_i| dt``, i.e. a heading error growing
with the rest of the horizon -- 0.6 m of final position on a 75 s plan at ``dt = 0.1``). The
robot turns at the step's mean rotational speed ``omega(t_k) + a_k dt / 2``, the exact integral
of the linear ``omega(t)`` over the step (up to O(dt^2) in the one step that holds a segment end).
So the heading is exact at every ``t_k``, and the remaining discretisation error is the Euler
step of the position (heading held over a step): O(dt), small enough that one plan -- its
durations depend on ``T`` and ``min_duration`` only, not on ``dt`` -- gives the same path at any
``dt`` (``tests/test_physics.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from activeslam.core.params import Integer, ParameterError, Real, validate_fields
from activeslam.core.validation import as_finite_array

#: elements of the per-chunk temporaries in :meth:`PiecewiseAcceleration.accelerations`
#: (32k doubles = 256 kB: an L2 cache's worth)
_CHUNK_ELEMENTS = 1 << 15


@dataclass(frozen=True)
class PiecewiseAcceleration:
    """Map plans ``theta (K, R*2S)`` to controls ``u (K, N, R, 2)`` = ``(V_r, omega_r(t_k))``.

    Args:
        n_robots: R.
        segments: S (>= 1).
        horizon_steps: N (>= 1).
        dt: step, s.
        speeds: ``(R,)`` constant linear speed per robot, m/s.
        initial_omega: ``(R,)`` rotational speed at t_0, rad/s.
        min_duration: shortest segment, s (``>= 0``, ``S * min_duration < T``).
    """

    n_robots: int
    segments: int
    horizon_steps: int
    dt: float
    speeds: np.ndarray
    initial_omega: np.ndarray
    min_duration: float = 0.0

    _parameter_constraints: ClassVar[dict] = {
        "n_robots": [Integer(1)],
        "segments": [Integer(1)],
        "horizon_steps": [Integer(1)],
        "dt": [Real(0, closed="neither")],
        "min_duration": [Real(0)],
    }

    def __post_init__(self) -> None:
        validate_fields(self)
        object.__setattr__(
            self, "speeds", as_finite_array("speeds", self.speeds, shape=(self.n_robots,))
        )
        object.__setattr__(
            self,
            "initial_omega",
            as_finite_array("initial_omega", self.initial_omega, shape=(self.n_robots,)),
        )
        if not self.segments * self.min_duration < self.horizon:  # a relation
            raise ParameterError.because(
                "min_duration",
                f"expected segments * min_duration < T = "
                f"{self.horizon:g} s, got {self.segments} * {self.min_duration:g}",
            )

    @property
    def dim(self) -> int:
        """Plan dimension ``m = (2 S - 1) R``."""
        return (2 * self.segments - 1) * self.n_robots

    @property
    def horizon(self) -> float:
        """``T = horizon_steps * dt``, s."""
        return self.horizon_steps * self.dt

    @property
    def free_time(self) -> float:
        """``F = T - S min_duration``, s: the time the fractions ``v_i`` distribute."""
        return self.horizon - self.segments * self.min_duration

    def duration_mask(self) -> np.ndarray:
        """``(m,)`` bool: which plan entries are duration fractions ``v_i`` (the others
        accelerations).
        """
        per_robot = np.zeros(2 * self.segments - 1, dtype=bool)
        per_robot[0 : 2 * self.segments - 2 : 2] = True
        return np.tile(per_robot, self.n_robots)

    def sequences(self) -> tuple[np.ndarray, ...]:
        """The plan's time series: for each robot its ``S`` accelerations, then its ``S - 1``
        duration fractions, each an index array into the plan in time order (what a sampler
        with temporally correlated noise correlates along).
        """
        per = 2 * self.segments - 1
        acc = np.append(np.arange(1, per - 1, 2), per - 1)
        fractions = np.arange(0, per - 1, 2)
        return tuple(
            r * per + idx for r in range(self.n_robots) for idx in (acc, fractions) if idx.size
        )

    def equal_fractions(self) -> np.ndarray:
        """``(S-1,)`` the ``v_i = 1 / (S - i + 1)`` that give equal durations ``T/S``."""
        return 1.0 / (self.segments - np.arange(self.segments - 1))

    def split(self, thetas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``thetas (K, m)`` -> durations and accelerations, each ``(K, R, S)``."""
        thetas = np.asarray(thetas, dtype=float)
        if thetas.ndim != 2 or thetas.shape[1] != self.dim:
            raise ValueError(f"thetas: expected shape (K, {self.dim}), got {thetas.shape}")
        S = self.segments
        per_robot = thetas.reshape(thetas.shape[0], self.n_robots, 2 * S - 1)
        fractions = per_robot[..., 0 : 2 * S - 2 : 2]
        acc = per_robot[..., 1::2]
        acc = np.concatenate([acc, per_robot[..., -1:]], axis=-1)  # (a_1, ..., a_S)
        if np.any(~((fractions >= 0) & (fractions <= 1))):
            raise ValueError(
                "thetas: duration fractions must lie in [0, 1] (keep plans inside the bounds)"
            )
        free = np.empty(fractions.shape[:-1] + (S,))
        left = np.full(fractions.shape[:-1], self.free_time)
        for i in range(S - 1):
            free[..., i] = fractions[..., i] * left
            left = left - free[..., i]
        free[..., S - 1] = left
        return self.min_duration + free, acc

    def accelerations(self, thetas: np.ndarray) -> np.ndarray:
        """Mean angular acceleration over each step, ``a_k = (A(t_{k+1}) - A(t_k)) / dt``
        with ``A(t) = int_0^t a``: ``(K, N, R)``.
        """
        durations, acc = self.split(thetas)
        starts = np.cumsum(durations, axis=-1) - durations  # (K, R, S)
        t = np.arange(self.horizon_steps + 1) * self.dt  # t_k
        out = np.empty((thetas.shape[0], self.horizon_steps, self.n_robots))
        # a few plans at a time, so that the (plans, N+1, R, S) temporaries stay in the cache
        # (the same operations on each element: the result does not depend on the chunking)
        chunk = max(1, _CHUNK_ELEMENTS // ((self.horizon_steps + 1) * durations[0].size))
        for a in range(0, thetas.shape[0], chunk):
            b = slice(a, a + chunk)
            # time spent in segment i by t: clip(t - start_i, 0, duration_i); A(t) weights it
            # by a_i
            inside = np.clip(t[None, :, None, None] - starts[b, None], 0.0, durations[b, None])
            integral = np.einsum("knrs,krs->knr", inside, acc[b])  # (chunk, N+1, R)
            out[b] = np.diff(integral, axis=1) / self.dt
        return out

    def omegas(self, thetas: np.ndarray) -> np.ndarray:
        """Mean rotational speed over each step, ``omega(t_k) + a_k dt / 2``: ``(K, N, R)``,
        with ``omega(t_k)`` of eq. (29) (``omega(t_0)`` = initial).
        """
        acc = self.accelerations(thetas)
        increments = np.cumsum(acc[:, :-1] * self.dt, axis=1)
        omega = np.empty_like(acc)
        omega[:, 0] = self.initial_omega
        omega[:, 1:] = self.initial_omega + increments
        return omega + 0.5 * self.dt * acc

    def controls(self, thetas: np.ndarray) -> np.ndarray:
        """``u (K, N, R, 2)`` with ``u[..., 0] = V_r`` and ``u[..., 1] = omega_r(t_k)``."""
        omega = self.omegas(thetas)
        u = np.empty(omega.shape + (2,))
        u[..., 0] = self.speeds
        u[..., 1] = omega
        return u
