"""The multi-robot SLAM model: differential-drive robots and static landmarks (paper, section V).

State layout::

    (x1, y1, phi1, ..., xR, yR, phiR, px1, py1, ..., pxL, pyL)      n = 3R + 2L

Motion, eqs. (13)-(19) and (21)-(22): each robot ``r`` is commanded a linear speed ``V_r`` and a
rotational speed ``omega_r``; its wheels run at ``V1 = V + alpha*omega/2`` and
``V2 = V - alpha*omega/2`` and the odometer reads them with additive noise ``w = (w1, w2)``.

Process noise is defined *per second*, so that the physics does not depend on ``dt``. The wheel
speed error is continuous-time white noise of density ``sigma_c`` (``wheel_noise_density``,
m/sqrt(s)): the wheel travel error over a time ``tau`` is a Brownian motion ``sigma_c W(tau)``
with variance ``sigma_c^2 tau``. Integrating eqs. (13)-(16) with Euler-Maruyama over one step::

    x'   = x   + V cos(phi) dt + (dW1 + dW2)/2 cos(phi)
    y'   = y   + V sin(phi) dt + (dW1 + dW2)/2 sin(phi)
    phi' = phi + omega dt      + (dW1 - dW2)/alpha

i.e. ``x' = f(x, u) + g0(x) dW`` with ``g0`` the matrix of eq. (18) *without* ``dt`` (rows
``[cos/2, cos/2]``, ``[sin/2, sin/2]``, ``[1/alpha, -1/alpha]``) and the wheel-travel increment
``dW ~ N(0, diag(sigma_c^2 dt))`` (:attr:`System.wheel_increment_var`, m^2). The covariance of a
step is ``Q = g0 diag(sigma_c^2 dt) g0^T``, proportional to ``dt``: over a fixed time the sum of
``T/dt`` steps' ``Q`` is the same for every ``dt`` (to the O(dt) Euler error in the heading along
the way). The scenarios set ``sigma_c = 0.005 sqrt(0.05)`` m/sqrt(s): a per-step speed std of
0.005 m/s at the paper's ``dt = 0.05`` (why per second rather than per step, and what a per-step
model measured: ``docs/decisions.md``).

Measurements come at a sensor rate ``sensor_rate`` (Hz) that does not depend on ``dt`` either:
after motion step ``k`` (at ``t_{k+1}``) the robots measure iff a sensor tick ``i / sensor_rate``
falls in ``(t_k, t_{k+1}]`` (:meth:`System.sensing_steps`), which needs
``dt <= 1 / sensor_rate`` (at most one measurement per step). We chose a fixed rate rather than a
noise scaled with ``dt`` (one measurement per step with variance ``~ 1/dt``) because it is what
a real sensor does and keeps the measurement model of eqs. (20), (23)-(26) unchanged; the price
is a tick timing offset of at most ``dt``. The information a sensor delivers per second on a
target it sees is ``sensor_rate / sigma_v^2``; the scenarios use 4 Hz (so the reduced profile's
``dt = 0.25`` is allowed) with ``sigma_v = 0.02 sqrt(4 / 20)`` m, the information per second of a
20 Hz sensor of 0.02 m (one measurement per paper step of 0.05 s).
``sensor_rate=None`` measures after every step (a rate of ``1/dt``), which the filter tests use.

Landmarks are static (``dp/dt = 0``), so the state Jacobian ``Phi`` is the identity outside the
3x3 robot blocks.

Measurements, eqs. (20) and (23)-(26): robot ``r`` observes a target ``t`` (a landmark or
another robot) as its position relative to the robot, expressed in the robot frame::

    z = R(phi_r)^T (p_t - p_r) + v,      v ~ N(0, Sigma_v_r)

taken only when ``||p_t - p_r|| <= sensing_range`` on the *true* state. A sighting's Jacobian
touches only the observer's three columns and the target's two.

Sightings are indexed by ``j`` over ``pairs`` (``(J, 2)`` int array of ``(observer, target)``,
target ``t < R`` a robot, ``t >= R`` landmark ``t - R``), in this order, which is also the order
in which the estimators process a step's visible measurements: observer robot 1 first, its
landmarks in index order, then the other robots in index order; then observer robot 2; etc.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from activeslam.core.arrays import Array, asarray_like, index_like, namespace
from activeslam.core.linalg import wrap_angle
from activeslam.core.params import (
    Boolean,
    Integer,
    ParameterError,
    Real,
    check,
    validate_fields,
)
from activeslam.core.types import Measurements
from activeslam.core.validation import as_finite_array
from activeslam.model import equations as model

__all__ = ["System", "wrap_angle"]


def _per_robot(name: str, value, n_robots: int) -> np.ndarray:
    """Broadcast a scalar, a pair or an ``(R, 2)`` array of standard deviations to ``(R, 2)``."""
    arr = as_finite_array(name, value)
    try:
        arr = np.broadcast_to(arr, (n_robots, 2)).astype(float)
    except ValueError as exc:
        raise ValueError(
            f"{name}: expected a scalar, a pair or an ({n_robots}, 2) array, got shape {arr.shape}"
        ) from exc
    if np.any(arr < 0):
        raise ValueError(f"{name}: expected non-negative standard deviations, got {value!r}")
    return arr


@dataclass(frozen=True)
class System:
    """R >= 1 differential-drive robots and L static landmarks, discretised with step ``dt``.

    Args:
        n_robots: number of robots R (>= 1).
        landmarks: ``(L, 2)`` true landmark positions (L may be 0).
        dt: time step, s (> 0).
        wheel_base: the paper's ``alpha``, m (> 0).
        wheel_noise_density: continuous-time density ``sigma_c`` of the wheel-speed noise
            ``(w1, w2)``, m/sqrt(s) (the std of the wheel travel error after one second):
            scalar, pair or ``(R, 2)``.
        measurement_noise_std: std of the relative-position measurement ``(v1, v2)``, m, per
            observing robot: scalar, pair or ``(R, 2)``.
        sensing_range: a target is seen when its true distance is ``<= sensing_range`` (> 0).
        robot_sensing: whether robots measure each other (eqs. 25-26).
        sensor_rate: measurements per second, Hz (``dt <= 1/sensor_rate``); ``None``: one
            after every step.
    """

    n_robots: int
    landmarks: np.ndarray
    dt: float
    wheel_base: float
    wheel_noise_density: np.ndarray
    measurement_noise_std: np.ndarray
    sensing_range: float
    robot_sensing: bool = True
    sensor_rate: float | None = None
    pairs: np.ndarray = field(init=False, repr=False)
    _sighting_columns: np.ndarray = field(init=False, repr=False, compare=False)
    _device_index: dict = field(init=False, repr=False, compare=False)

    #: estimators may use the structured fast paths (``robot_jacobian_blocks``,
    #: ``process_noise_blocks``, ``measurement_columns``/``measurement_jacobian_blocks``)
    has_structure = True
    #: every method runs on numpy arrays and on torch tensors alike (``backend=torch``)
    array_api = True

    _parameter_constraints: ClassVar[dict] = {
        "n_robots": [Integer(1)],
        "dt": [Real(0, closed="neither")],
        "wheel_base": [Real(0, closed="neither")],
        "sensing_range": [Real(0, closed="neither")],
        "robot_sensing": [Boolean()],
        "sensor_rate": [Real(0, closed="neither"), None],
    }

    def __post_init__(self) -> None:
        validate_fields(self)
        n_robots = self.n_robots
        lms = as_finite_array("landmarks", self.landmarks)
        if lms.size == 0:
            lms = np.zeros((0, 2))
        if lms.ndim != 2 or lms.shape[1] != 2:
            raise ValueError(f"landmarks: expected shape (L, 2), got {lms.shape}")
        lms = lms.copy()
        lms.setflags(write=False)
        object.__setattr__(self, "landmarks", lms)
        if self.sensor_rate is not None:
            rate = self.sensor_rate
            if self.dt > 1.0 / rate * (1.0 + 1e-9):  # a relation: not one table entry
                raise ParameterError.because(
                    "dt",
                    f"expected a step of at most 1/sensor_rate = {1.0 / rate:g} s "
                    f"(at most one measurement per step), got dt = {self.dt:g} s "
                    f"with sensor_rate = {rate:g} Hz",
                )

        for name in ("wheel_noise_density", "measurement_noise_std"):
            arr = _per_robot(name, getattr(self, name), n_robots)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        pair_list: list[tuple[int, int]] = []
        for r in range(n_robots):
            pair_list += [(r, n_robots + i) for i in range(lms.shape[0])]
            if self.robot_sensing:
                pair_list += [(r, s) for s in range(n_robots) if s != r]
        pairs = np.array(pair_list, dtype=int).reshape(-1, 2)
        pairs.setflags(write=False)
        object.__setattr__(self, "pairs", pairs)
        cols = np.array(
            [self.measurement_columns(j) for j in range(len(pairs))], dtype=int
        ).reshape(-1, 5)
        cols.setflags(write=False)
        object.__setattr__(self, "_sighting_columns", cols)
        object.__setattr__(self, "_device_index", {})  # _sighting_columns on other devices

    # ------------------------------------------------------------------ layout
    @property
    def n_landmarks(self) -> int:
        """Number of landmarks ``L``."""
        return self.landmarks.shape[0]

    @property
    def n(self) -> int:
        """State dimension ``3R + 2L``."""
        return 3 * self.n_robots + 2 * self.n_landmarks

    @property
    def n_measurements(self) -> int:
        """Number ``J`` of possible sightings (observer, target) per step."""
        return self.pairs.shape[0]

    @property
    def angle_indices(self) -> np.ndarray:
        """State indices that are angles (the robot headings), for wrapped residuals."""
        return 3 * np.arange(self.n_robots) + 2

    def target_index(self, target: int) -> int:
        """State index of the x coordinate of a target (robot ``t < R`` or landmark ``t - R``)."""
        if target < self.n_robots:
            return 3 * target
        return 3 * self.n_robots + 2 * (target - self.n_robots)

    def measurement_columns(self, j: int) -> np.ndarray:
        """The five state columns sighting ``j``'s Jacobian touches (observer x, y, phi; target)."""
        r, t = self.pairs[j]
        ti = self.target_index(t)
        return np.array([3 * r, 3 * r + 1, 3 * r + 2, ti, ti + 1])

    def stack_state(self, robot_poses: Any, landmarks: Any = None) -> np.ndarray:
        """Build a state vector from ``(R, 3)`` poses and ``(L, 2)`` landmarks (default: true)."""
        poses = as_finite_array("robot_poses", robot_poses, shape=(self.n_robots, 3))
        lms = (
            self.landmarks
            if landmarks is None
            else as_finite_array("landmarks", landmarks, shape=(self.n_landmarks, 2))
        )
        return np.concatenate([poses.ravel(), lms.ravel()])

    def check_state(self, name: str, x: Any) -> np.ndarray:
        """Validate a batch of states ``(K, n)``."""
        return as_finite_array(name, x, shape=(None, self.n))

    def check_controls(self, name: str, u: Any) -> np.ndarray:
        """Validate controls ``(K, R, 2)`` holding ``(V, omega)`` per robot."""
        return as_finite_array(name, u, shape=(None, self.n_robots, 2))

    # ------------------------------------------------------------------ motion
    # Every method below is written once over the inputs' array namespace (numpy, or torch for
    # ``backend=torch``: :mod:`activeslam.core.arrays`), with the equations of
    # :mod:`activeslam.model.equations`.
    def _robot_views(self, x):
        robots = x[:, : 3 * self.n_robots].reshape(x.shape[0], self.n_robots, 3)
        return robots[..., 0], robots[..., 1], robots[..., 2]

    def _with_poses(self, xp, x, px, py, phi):
        """``x`` with its robot poses replaced by the components ``(K, R)`` (a new array)."""
        robots = xp.stack([px, py, phi], axis=-1).reshape(x.shape[0], 3 * self.n_robots)
        return xp.concat([robots, x[:, 3 * self.n_robots :]], axis=1)

    def motion(self, x: Array, u: Array) -> Array:
        """Noise-free motion ``f(x, u)``, eq. (17)/(22).

        ``x: (K, n)``, ``u: (K, R, 2)`` -> ``(K, n)``.
        """
        xp = namespace(x, u)
        px, py, phi = self._robot_views(x)
        return self._with_poses(
            xp, x, *model.motion(xp, px, py, phi, u[..., 0], u[..., 1], self.dt)
        )

    def robot_jacobian_blocks(self, x: Array, u: Array) -> Array:
        """The 3x3 robot blocks of ``Phi = df/dx``: ``(K, R, 3, 3)``."""
        xp = namespace(x, u)
        _, _, phi = self._robot_views(x)
        a, b = model.motion_jacobian(xp, phi, u[..., 0], self.dt)
        one, zero = xp.ones_like(phi), xp.zeros_like(phi)
        return _blocks(xp, ((one, zero, a), (zero, one, b), (zero, zero, one)), phi)

    def motion_jacobian(self, x: Array, u: Array) -> Array:
        """Dense ``Phi = df/dx``: ``(K, n, n)`` (identity outside the robot blocks)."""
        xp = namespace(x, u)
        F = _eye_batch(xp, x.shape[0], self.n, x)
        blocks = self.robot_jacobian_blocks(x, u)
        for r in range(self.n_robots):
            F[:, 3 * r : 3 * r + 3, 3 * r : 3 * r + 3] = blocks[:, r]
        return F

    @property
    def wheel_increment_var(self) -> np.ndarray:
        """``(R, 2)`` variance of the per-step wheel-travel increment ``dW``, m^2:
        ``sigma_c^2 dt`` (Euler-Maruyama, see the module docstring).
        """
        return self.wheel_noise_density**2 * self.dt

    @property
    def wheel_increment_cov(self) -> np.ndarray:
        """``(2R, 2R)`` diagonal covariance of all robots' wheel-travel increments, m^2."""
        return np.diag(self.wheel_increment_var.ravel())

    def noise_gain_blocks(self, x: Array) -> Array:
        """``g0(x_r)`` of eq. (18) without ``dt`` (it maps the wheel *travel* increments, m),
        per robot: ``(K, R, 3, 2)``.
        """
        xp = namespace(x)
        _, _, phi = self._robot_views(x)
        return _blocks(xp, model.noise_gain(xp, phi, self.wheel_base), phi)

    def noise_gain(self, x: Array) -> Array:
        """Dense ``G0(x)`` of eq. (22) (without ``dt``): ``(K, n, 2R)``."""
        xp = namespace(x)
        G = xp.zeros((x.shape[0], self.n, 2 * self.n_robots), dtype=x.dtype, **_device_kw(xp, x))
        blocks = self.noise_gain_blocks(x)
        for r in range(self.n_robots):
            G[:, 3 * r : 3 * r + 3, 2 * r : 2 * r + 2] = blocks[:, r]
        return G

    def process_noise_blocks(self, x: Array) -> Array:
        """Robot blocks of ``Q = g0 diag(sigma_c^2 dt) g0^T``: ``(K, R, 3, 3)`` (zero elsewhere)."""
        xp = namespace(x)
        _, _, phi = self._robot_views(x)
        var = asarray_like(self.wheel_increment_var, phi)  # (R, 2)
        gain = model.noise_gain(xp, phi, self.wheel_base)
        return _blocks(xp, model.process_noise(gain, var[:, 0], var[:, 1]), phi)

    def process_noise(self, x: Array) -> Array:
        """Dense ``Q = G0 diag(sigma_c^2 dt) G0^T``: ``(K, n, n)``."""
        xp = namespace(x)
        Q = xp.zeros((x.shape[0], self.n, self.n), dtype=x.dtype, **_device_kw(xp, x))
        blocks = self.process_noise_blocks(x)
        for r in range(self.n_robots):
            Q[:, 3 * r : 3 * r + 3, 3 * r : 3 * r + 3] = blocks[:, r]
        return Q

    def sample_motion(self, x: np.ndarray, u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """True-state step with wheel noise: ``f(x, u) + G0(x) dW``,
        ``dW ~ N(0, diag(wheel_increment_var))``, drawn from ``rng`` as ``(K, R, 2)`` normals.
        """
        return self.perturbed_motion(x, u, rng.standard_normal((x.shape[0], self.n_robots, 2)))

    def perturbed_motion(self, x: Array, u: Array, w: Array) -> Array:
        """``f(x, u) + G0(x) dW`` with ``dW = w sqrt(wheel_increment_var)`` from given standard
        normals ``w (K, R, 2)`` (so every backend can consume one noise stream).
        """
        xp = namespace(x, u, w)
        px, py, phi = self._robot_views(x)
        dw = w * asarray_like(np.sqrt(self.wheel_increment_var), x)
        gain = model.noise_gain(xp, phi, self.wheel_base)  # at the pre-step heading
        moved = model.motion(xp, px, py, phi, u[..., 0], u[..., 1], self.dt)
        delta = model.noise_displacement(gain, dw[..., 0], dw[..., 1])
        return self._with_poses(xp, x, *(m + d for m, d in zip(moved, delta, strict=True)))

    def sensing_steps(self, n_steps: int) -> np.ndarray:
        """``(N,)`` bool: entry ``k`` says whether the robots measure after motion step ``k``
        (at ``t_{k+1}``), i.e. whether a sensor tick ``i / sensor_rate`` lies in
        ``(t_k, t_{k+1}]``. All True when ``sensor_rate`` is None.
        """
        n_steps = check("n_steps", n_steps, [Integer(0)])
        if self.sensor_rate is None:
            return np.ones(n_steps, dtype=bool)
        # ticks up to t_k, with a tolerance so that a tick landing on t_k (e.g. 5 * 0.05 * 4 = 1)
        # is not lost to round-off
        ticks = np.floor(np.arange(n_steps + 1) * self.dt * self.sensor_rate + 1e-9)
        return np.diff(ticks) > 0

    # ------------------------------------------------------------ measurements
    def measure(self, x: Array, j: int) -> Array:
        """Noise-free sighting ``h_j(x) = R(phi_r)^T (p_t - p_r)``: ``(K, 2)``.

        Eqs. (20), (23)-(26).
        """
        return self._relative(x[:, index_like(self.measurement_columns(j), x)])

    @staticmethod
    def _offset(sub):
        """Observer heading and target offset ``(phi_r, dx, dy)`` from the five touched
        components ``(..., 5)`` (observer x, y, phi; target x, y).
        """
        return sub[..., 2], sub[..., 3] - sub[..., 0], sub[..., 4] - sub[..., 1]

    def _relative(self, sub):
        """``R(phi)^T (p_t - p_r)`` from the five touched components ``(..., 5)``."""
        xp = namespace(sub)
        return xp.stack(model.relative_position(xp, *self._offset(sub)), axis=-1)

    def measurement_jacobian_blocks(self, x: Array, j: int) -> Array:
        """Nonzero columns of ``H_j`` (those of :meth:`measurement_columns`): ``(K, 2, 5)``."""
        xp = namespace(x)
        sub = x[:, index_like(self.measurement_columns(j), x)]
        rows = model.relative_position_jacobian(xp, *self._offset(sub))
        return xp.stack([xp.stack(row, axis=-1) for row in rows], axis=-2)

    def measurement_jacobian(self, x: Array, j: int) -> Array:
        """Dense ``H_j = dh_j/dx``: ``(K, 2, n)``."""
        xp = namespace(x)
        H = xp.zeros((x.shape[0], 2, self.n), dtype=x.dtype, **_device_kw(xp, x))
        cols = index_like(self.measurement_columns(j), x)
        H[:, :, cols] = self.measurement_jacobian_blocks(x, j)
        return H

    def measurement_noise(self, j: int) -> np.ndarray:
        """``R_j = Sigma_v`` of the observing robot: ``(2, 2)``."""
        return np.diag(self.measurement_noise_std[self.pairs[j, 0]] ** 2)

    @property
    def sighting_columns(self) -> np.ndarray:
        """``(J, 5)`` the state columns of every sighting (:meth:`measurement_columns`)."""
        return self._sighting_columns

    def _all_subs(self, x):
        """The five touched components of every sighting: ``(K, J, 5)``."""
        if isinstance(x, np.ndarray):
            return x[:, self._sighting_columns]
        # another namespace (torch) indexes with its own integer array, made once per device
        key = (type(x).__module__, str(x.device))
        if key not in self._device_index:
            self._device_index[key] = index_like(self._sighting_columns, x)
        return x[:, self._device_index[key]]

    def measure_all(self, x: Array) -> Array:
        """Noise-free ``h_j(x)`` for every sighting: ``(K, J, 2)``."""
        return self._relative(self._all_subs(x))

    def visible(self, x: Array) -> Array:
        """Which sightings are within ``sensing_range`` on the (true) state ``x``: ``(K, J)``
        (:func:`activeslam.model.equations.sensing_margin` ``>= 0``).
        """
        _, dx, dy = self._offset(self._all_subs(x))
        return model.sensing_margin(dx, dy, self.sensing_range) >= 0

    def sample_measurements(self, x: np.ndarray, rng: np.random.Generator | None) -> Measurements:
        """Noisy measurements of the true state ``x``; ``rng=None`` gives the noise-free ones.

        Returns :class:`activeslam.core.types.Measurements` with ``z (K, J, 2)`` and
        ``visible (K, J)``.
        """
        z = self.measure_all(x)
        if rng is not None:
            std = self.measurement_noise_std[self.pairs[:, 0]]  # (J, 2)
            z = z + rng.standard_normal(z.shape) * std
        return Measurements(z=z, visible=self.visible(x))


def _device_kw(xp, like) -> dict:
    """``{"device": like.device}`` for a non-numpy namespace (numpy takes no device here)."""
    return {} if xp is np else {"device": like.device}


def _eye_batch(xp, K: int, n: int, like):
    """``(K, n, n)`` identity matrices (a new, writable array) of ``like``'s dtype and device."""
    kw = _device_kw(xp, like)
    return xp.zeros((K, n, n), dtype=like.dtype, **kw) + xp.eye(n, dtype=like.dtype, **kw)


def _blocks(xp, rows, like):
    """Nested tuples of components (arrays shaped like ``like``, or numbers) -> one array
    ``like.shape + (rows, cols)``.
    """

    def full(e):
        return e if hasattr(e, "shape") and e.shape == like.shape else e + xp.zeros_like(like)

    return xp.stack([xp.stack([full(e) for e in row], axis=-1) for row in rows], axis=-2)
