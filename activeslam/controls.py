"""Plan parameters to controls: piecewise-constant rotational acceleration, eq. (29) of the paper.

For each robot the angular acceleration is constant over S segments; a plan is::

    theta_r = (dT_1, a_1, ..., dT_S, a_S)          (2S numbers per robot)

and a multi-robot plan concatenates the robots' parameter vectors. The rotational speed integrates
the acceleration from its initial value, eq. (29)::

    omega(t_k) = omega(t_{k-1}) + a(t_{k-1}) dt

and the linear speed ``V_r`` is constant. The durations are kept positive and summing to the
horizon ``T = horizon_steps * dt`` by normalisation: the raw duration parameters (kept
``>= min_duration > 0`` by the bounds) are rescaled to ``dT_i = T * dT_i / sum_j dT_j``. So every
theta inside the bounds is a valid plan, which is what lets every optimizer (sampling or
gradient) search the same box.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from activeslam.validation import as_finite_array, check_scalar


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
    """

    n_robots: int
    segments: int
    horizon_steps: int
    dt: float
    speeds: np.ndarray
    initial_omega: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "n_robots", check_scalar("n_robots", self.n_robots,
                                                           integer=True, minimum=1))
        object.__setattr__(self, "segments", check_scalar("segments", self.segments,
                                                          integer=True, minimum=1))
        object.__setattr__(self, "horizon_steps", check_scalar(
            "horizon_steps", self.horizon_steps, integer=True, minimum=1))
        object.__setattr__(self, "dt", check_scalar("dt", self.dt, positive=True))
        object.__setattr__(self, "speeds", as_finite_array("speeds", self.speeds,
                                                           shape=(self.n_robots,)))
        object.__setattr__(self, "initial_omega", as_finite_array(
            "initial_omega", self.initial_omega, shape=(self.n_robots,)))

    @property
    def dim(self) -> int:
        """Plan dimension ``m = 2 S R``."""
        return 2 * self.segments * self.n_robots

    @property
    def horizon(self) -> float:
        return self.horizon_steps * self.dt

    def duration_mask(self) -> np.ndarray:
        """``(m,)`` bool: which plan entries are segment durations (the others accelerations)."""
        mask = np.zeros(self.dim, dtype=bool)
        mask[0::2] = True
        return mask

    def split(self, thetas: np.ndarray):
        """``thetas (K, m)`` -> normalised durations and accelerations, each ``(K, R, S)``."""
        thetas = np.asarray(thetas, dtype=float)
        if thetas.ndim != 2 or thetas.shape[1] != self.dim:
            raise ValueError(f"thetas: expected shape (K, {self.dim}), got {thetas.shape}")
        per_robot = thetas.reshape(thetas.shape[0], self.n_robots, self.segments, 2)
        raw = per_robot[..., 0]
        if np.any(~(raw > 0)):
            raise ValueError("thetas: segment durations must be > 0 (keep plans inside the bounds)")
        durations = self.horizon * raw / raw.sum(axis=-1, keepdims=True)
        return durations, per_robot[..., 1]

    def accelerations(self, thetas: np.ndarray) -> np.ndarray:
        """Angular acceleration at each step ``a(t_k)``: ``(K, N, R)``."""
        durations, acc = self.split(thetas)
        ends = np.cumsum(durations, axis=-1)  # (K, R, S)
        t = np.arange(self.horizon_steps) * self.dt  # t_k
        # segment of step k: number of segment ends <= t_k (clipped for round-off at the end)
        seg = (t[None, :, None, None] >= ends[:, None, :, :-1]).sum(axis=-1)  # (K, N, R)
        return np.take_along_axis(acc[:, None, :, :], seg[..., None], axis=-1)[..., 0]

    def omegas(self, thetas: np.ndarray) -> np.ndarray:
        """Rotational speed ``omega(t_k)``, eq. (29): ``(K, N, R)`` (``omega(t_0)`` = initial)."""
        acc = self.accelerations(thetas)
        increments = np.cumsum(acc[:, :-1] * self.dt, axis=1)
        omega = np.empty_like(acc)
        omega[:, 0] = self.initial_omega
        omega[:, 1:] = self.initial_omega + increments
        return omega

    def controls(self, thetas: np.ndarray) -> np.ndarray:
        """``u (K, N, R, 2)`` with ``u[..., 0] = V_r`` and ``u[..., 1] = omega_r(t_k)``."""
        omega = self.omegas(thetas)
        u = np.empty(omega.shape + (2,))
        u[..., 0] = self.speeds
        u[..., 1] = omega
        return u
