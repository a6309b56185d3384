"""A planning scenario: robots with starts and targets, landmarks, obstacles, noise, plan space.

A scenario is data (one YAML in ``conf/scenario/``), validated here once, from which the
:class:`~activeslam.model.system.System` (section V, eqs. 13-26), the
:class:`~activeslam.model.controls.PiecewiseAcceleration` map (the plan ``theta`` of eq. 29) and
the estimator prior are built. Every validation error names the config key (``scenario.<key>``)
and what was expected.

It also gives the samplers' start distribution over plans: the diagonal one of the YAML, shaped
along the plans that keep the robots' end points (:meth:`Scenario.initial_covariance`: the
end-point Jacobian ``A = d p_end / d z`` and the covariance ``C_z`` with ``A C_z A^T`` capped at
``D^2`` per robot), and the end-point chart the samplers draw in
(:meth:`Scenario.endpoint_chart`, :mod:`activeslam.model.chart`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, ClassVar, cast

import numpy as np

from activeslam.core.params import Boolean, Integer, ParameterError, Real, check, validate_fields
from activeslam.core.validation import as_finite_array
from activeslam.model import equations as model
from activeslam.model.chart import EndPointChart, end_point_jacobian
from activeslam.model.controls import PiecewiseAcceleration
from activeslam.model.system import System


@dataclass(frozen=True)
class Obstacle:
    """A circular obstacle: trajectories must stay outside ``radius`` (the safety circle)."""

    center: np.ndarray
    radius: float


#: the config key of a scenario: the nested paths below name it (``scenario.robots[1].start``)
SCENARIO_KEY = "scenario"


def _key(name: str) -> str:
    return f"{SCENARIO_KEY}.{name}"


@dataclass(frozen=True)
class Scenario:
    """Validated scenario definition (all lengths in m, times in s, angles in rad).

    Args:
        name: the scenario's option name.
        dt: step, s (> 0, at most ``1 / sensor_rate``).
        duration_s: the horizon ``T`` in seconds (> 0). The number of steps
            ``N = duration_s / dt`` is derived and must be an integer (within 1e-9), so changing
            ``dt`` alone rescales a scenario without any arithmetic.
        horizon_steps: optional ``N``; when given it must agree with ``duration_s / dt`` (it
            exists so that a stated step count is checked, never silently ignored). Without
            ``duration_s`` it sets the horizon by itself.
        segments: S, acceleration segments per robot (>= 1).
        robots: list of ``{start: [x, y, phi], target: [x, y], speed: V, initial_omega: w0}``.
        landmarks: ``(L, 2)`` true landmark positions (may be empty).
        sensing_range: range of the relative-position sensor (> 0).
        wheel_base: the paper's ``alpha`` (> 0).
        wheel_noise_density: continuous-time wheel-speed noise density, m/sqrt(s) (>= 0):
            scalar, pair or per robot pairs (see :mod:`activeslam.model.system`).
        measurement_noise_std: measurement noise std (> 0): scalar, pair or per robot pairs.
        sensor_rate: measurements per second, Hz (> 0); ``dt <= 1 / sensor_rate``.
        prior: ``{robot_pose_std: [sx, sy, sphi], landmark_std: s}`` of the initial belief,
            every std > 0: a zero prior (or measurement) variance makes the covariance
            singular, which the evaluation's NEES cannot invert.
        obstacles: list of ``{center: [x, y], radius: r}``.
        safety_margin: extra clearance used when *planning* (>= 0): a sampled trajectory
            closer than ``radius + safety_margin`` is discarded, so that the executed (noisy)
            trajectories keep out of the safety circle itself.
        robot_sensing: whether robots measure each other.
        min_duration: shortest segment, s (``>= 0``, below ``T/S``); the durations are written as
            fractions of the free time (see :mod:`activeslam.model.controls`), box ``[0, 1]``.
        acceleration_bounds: ``[lo, hi]`` for the segment accelerations, rad/s^2.
        acceleration_init_std: std of the initial sampling distribution of the accelerations
            (mean 0); the durations start at equal ``T/S`` (the fractions
            ``1 / (S - i + 1)``), each fraction with the std that moves its segment end by
            ``duration_init_std`` seconds at the mean.
        duration_init_std: see above, s (> 0).
        endpoint_init_std: the end-point spread of the initial distribution, m (> 0; ``None``:
            the diagonal ``acceleration_init_std`` / ``duration_init_std`` distribution as it
            is). The samplers' start distribution is then shaped by the plan's kinematics so
            that its draws move each robot's end point by about this much (see
            :meth:`initial_covariance`).
    """

    name: str
    dt: float
    segments: int
    robots: list
    landmarks: np.ndarray
    sensing_range: float
    wheel_base: float
    wheel_noise_density: Any  # as written: a scalar, a pair or (R, 2); System checks it
    measurement_noise_std: Any
    sensor_rate: float
    prior: dict
    min_duration: float
    acceleration_bounds: tuple
    acceleration_init_std: float
    duration_init_std: float
    obstacles: list = field(default_factory=list)
    safety_margin: float = 0.0
    robot_sensing: bool = True
    description: str = ""
    duration_s: float | None = None
    horizon_steps: int | None = None
    endpoint_init_std: float | None = None

    if TYPE_CHECKING:  # set by __post_init__ (frozen: object.__setattr__); not fields
        _system: System = field(init=False)
        _starts: np.ndarray = field(init=False)
        _targets: np.ndarray = field(init=False)
        _speeds: np.ndarray = field(init=False)
        _omegas: np.ndarray = field(init=False)
        _pose_std: np.ndarray = field(init=False)
        _landmark_std: float = field(init=False)
        _obstacles: tuple[Obstacle, ...] = field(init=False)

    #: the scalar fields; the nested ones (robots, obstacles, prior) and the relations between
    #: fields are checked below, each error naming its full ``scenario.`` path
    _parameter_constraints: ClassVar[dict] = {
        "dt": [Real(0, closed="neither")],
        "duration_s": [Real(0, closed="neither"), None],
        "horizon_steps": [Integer(1), None],
        "segments": [Integer(1)],
        "sensor_rate": [Real(0, closed="neither")],
        "sensing_range": [Real(0, closed="neither")],
        "wheel_base": [Real(0, closed="neither")],
        "safety_margin": [Real(0)],
        "robot_sensing": [Boolean()],
        "min_duration": [Real(0)],
        "acceleration_init_std": [Real(0, closed="neither")],
        "duration_init_std": [Real(0, closed="neither")],
        "endpoint_init_std": [Real(0, closed="neither"), None],
    }

    def __post_init__(self) -> None:

        def set_(key: str, value: Any) -> None:
            object.__setattr__(self, key, value)

        try:
            validate_fields(self)
        except ParameterError as exc:
            raise exc.prefixed(SCENARIO_KEY) from None
        self._set_horizon()

        horizon_key = _key("duration_s") if self.duration_s is not None else _key("horizon_steps")
        if self.segments > cast(int, self.horizon_steps):  # an int once _set_horizon ran
            raise ValueError(
                f"{horizon_key} / {_key('segments')}: {self.segments} segments "
                f"over a horizon of horizon_steps = {self.horizon_steps} steps; "
                f"expected at most one segment per step"
            )
        rate = self.sensor_rate
        if self.dt > (1.0 + 1e-9) / rate:
            raise ValueError(
                f"{_key('dt')}: expected at most 1/{_key('sensor_rate')} = "
                f"{1.0 / rate:g} s (at most one measurement per step), got "
                f"dt = {self.dt:g} s with sensor_rate = {rate:g} Hz"
            )
        if not isinstance(self.robots, (list, tuple)) or len(self.robots) < 1:
            raise ValueError(f"{_key('robots')}: expected a list of at least one robot")
        starts, targets, speeds, omegas = [], [], [], []
        for i, robot in enumerate(self.robots):
            k = _key(f"robots[{i}]")
            if not isinstance(robot, dict):
                raise ValueError(f"{k}: expected a mapping with start, target, speed")
            unknown = set(robot) - {"start", "target", "speed", "initial_omega"}
            if unknown or not {"start", "target", "speed"} <= set(robot):
                raise ValueError(
                    f"{k}: expected keys start, target, speed[, initial_omega], got {sorted(robot)}"
                )
            starts.append(as_finite_array(f"{k}.start", robot["start"], shape=(3,)))
            targets.append(as_finite_array(f"{k}.target", robot["target"], shape=(2,)))
            speeds.append(check(f"{k}.speed", robot["speed"], [Real(0, closed="neither")]))
            omegas.append(check(f"{k}.initial_omega", robot.get("initial_omega", 0.0), [Real()]))
        set_("_starts", np.array(starts))
        set_("_targets", np.array(targets))
        set_("_speeds", np.array(speeds))
        set_("_omegas", np.array(omegas))
        lms = as_finite_array(
            _key("landmarks"), self.landmarks if len(self.landmarks) else np.zeros((0, 2))
        )
        if lms.ndim != 2 or lms.shape[1] != 2:
            raise ValueError(
                f"{_key('landmarks')}: expected a list of [x, y] pairs, got shape {lms.shape}"
            )
        set_("landmarks", lms)

        if not isinstance(self.prior, dict) or set(self.prior) != {
            "robot_pose_std",
            "landmark_std",
        }:
            raise ValueError(f"{_key('prior')}: expected keys robot_pose_std, landmark_std")
        pose_std = as_finite_array(
            _key("prior.robot_pose_std"), self.prior["robot_pose_std"], shape=(3,)
        )
        lm_std = check(
            _key("prior.landmark_std"), self.prior["landmark_std"], [Real(0, closed="neither")]
        )
        if np.any(pose_std <= 0):
            raise ValueError(
                f"{_key('prior.robot_pose_std')}: expected values > 0 (a zero "
                f"prior variance makes the covariance singular), got "
                f"{[float(v) for v in pose_std]}"
            )
        set_("_pose_std", pose_std)
        set_("_landmark_std", lm_std)
        obstacles = []
        for i, obs in enumerate(self.obstacles or []):
            k = _key(f"obstacles[{i}]")
            if not isinstance(obs, dict) or set(obs) != {"center", "radius"}:
                raise ValueError(f"{k}: expected keys center, radius")
            obstacles.append(
                Obstacle(
                    as_finite_array(f"{k}.center", obs["center"], shape=(2,)),
                    check(f"{k}.radius", obs["radius"], [Real(0, closed="neither")]),
                )
            )
        set_("_obstacles", tuple(obstacles))
        for i, (start, target) in enumerate(zip(starts, targets, strict=True)):
            for o, obs in enumerate(obstacles):
                keep_out = obs.radius + self.safety_margin
                if np.hypot(*(start[:2] - obs.center)) <= keep_out:
                    raise ValueError(
                        f"{_key(f'robots[{i}].start')}: lies inside obstacle {o}'s "
                        f"safety circle (radius {obs.radius} + margin "
                        f"{self.safety_margin}); expected a start outside it"
                    )
                if np.hypot(*(target - obs.center)) <= keep_out:
                    raise ValueError(
                        f"{_key(f'robots[{i}].target')}: lies inside obstacle {o}'s "
                        f"safety circle (radius {obs.radius} + margin "
                        f"{self.safety_margin}); expected a target outside it"
                    )
        for key in ("acceleration_bounds",):
            lo_hi = as_finite_array(_key(key), getattr(self, key), shape=(2,))
            if not lo_hi[0] < lo_hi[1]:
                raise ValueError(f"{_key(key)}: expected [lo, hi] with lo < hi, got {list(lo_hi)}")
            set_(key, tuple(float(v) for v in lo_hi))
        mean_duration = self.horizon / self.segments
        if not self.min_duration < mean_duration:
            # The horizon and the segment count set the mean T/S (which of the two is wrong the
            # values cannot tell): both keys lead, the minimum is named as what is violated.
            raise ValueError(
                f"{horizon_key} / {_key('segments')}: the horizon T = "
                f"{self.horizon:g} s in {self.segments} segments gives a mean "
                f"segment duration T/S = {mean_duration:g} s, not above "
                f"{_key('min_duration')} = {self.min_duration:g} s; expected a "
                f"longer horizon or fewer segments (or a shorter minimum)"
            )
        lo, hi = self.acceleration_bounds
        if not lo <= 0.0 <= hi:
            raise ValueError(
                f"{_key('acceleration_bounds')}: expected bounds containing 0 "
                f"(the initial mean acceleration)"
            )
        # Build once: errors in noise settings surface here with the scenario key.
        try:
            set_(
                "_system",
                System(
                    len(starts),
                    lms,
                    self.dt,
                    self.wheel_base,
                    self.wheel_noise_density,
                    self.measurement_noise_std,
                    self.sensing_range,
                    bool(self.robot_sensing),
                    self.sensor_rate,
                ),
            )
        except ParameterError as exc:
            raise exc.prefixed(SCENARIO_KEY) from None
        except ValueError as exc:
            raise ValueError(f"{SCENARIO_KEY}.{exc}") from None
        if np.any(self._system.measurement_noise_std <= 0):
            raise ValueError(
                f"{_key('measurement_noise_std')}: expected values > 0 (a "
                f"noise-free measurement makes the covariance singular)"
            )

    def _set_horizon(self):
        """Derive ``horizon_steps`` from ``duration_s / dt`` (and check a given one)."""
        steps = self.horizon_steps  # checked by the table (validate_fields)
        if self.duration_s is None:
            if steps is None:
                raise ValueError(
                    f"{_key('duration_s')}: expected the horizon in seconds "
                    f"(or {_key('horizon_steps')})"
                )
            object.__setattr__(self, "horizon_steps", steps)
            return
        duration = self.duration_s
        ratio = duration / self.dt
        derived = int(round(ratio))
        if abs(ratio - derived) > 1e-9 * max(1.0, ratio) or derived < 1:
            raise ValueError(
                f"{_key('dt')}: expected a step that divides "
                f"{_key('duration_s')} = {duration:g} s into a whole number of "
                f"steps, got dt = {self.dt:g} s ({ratio:.6g} steps)"
            )
        if steps is not None and steps != derived:
            raise ValueError(
                f"{_key('horizon_steps')}: {steps} steps disagree with "
                f"{_key('duration_s')} / {_key('dt')} = {duration:g} / "
                f"{self.dt:g} = {derived}; give one of them"
            )
        object.__setattr__(self, "horizon_steps", derived)

    # -------------------------------------------------------------- accessors
    @classmethod
    def from_dict(cls, d: dict) -> Scenario:
        """Build from a plain mapping (e.g. ``OmegaConf.to_container(cfg.scenario)``)."""
        d = dict(d)
        d.pop("_target_", None)
        known = set(cls.__dataclass_fields__)
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"scenario: unknown keys {sorted(unknown)}; expected {sorted(known)}")
        try:  # a missing key is a TypeError from the dataclass: report it as a config error
            return cls(**d)
        except TypeError as exc:
            raise ValueError(f"scenario: {exc}") from None

    @property
    def system(self) -> System:
        """The :class:`~activeslam.model.system.System` (motion and measurement model)."""
        return self._system

    @property
    def n_robots(self) -> int:
        """Number of robots ``R``."""
        return len(self._starts)

    @property
    def starts(self) -> np.ndarray:
        """``(R, 3)`` start poses."""
        return self._starts

    @property
    def targets(self) -> np.ndarray:
        """``(R, 2)`` target positions ``p*``."""
        return self._targets

    @property
    def obstacle_list(self) -> tuple[Obstacle, ...]:
        """The obstacles as validated :class:`Obstacle` records."""
        return self._obstacles

    def without_obstacles(self) -> Scenario:
        """This scenario with no obstacle (a planner that ignores them: ``planning.obstacles``)."""
        return replace(self, obstacles=[])

    @property
    def horizon(self) -> float:
        """``T = horizon_steps * dt``, s."""
        return cast(int, self.horizon_steps) * self.dt  # set by __post_init__

    def controls_map(self) -> PiecewiseAcceleration:
        """The plan-to-controls map of eq. (29) for this scenario's robots, segments and horizon."""
        return PiecewiseAcceleration(
            self.n_robots,
            self.segments,
            cast(int, self.horizon_steps),  # set by __post_init__
            self.dt,
            self._speeds,
            self._omegas,
            self.min_duration,
        )

    def true_initial_state(self) -> np.ndarray:
        """``(n,)`` true state at t_0: the start poses and the true landmarks."""
        return self.system.stack_state(self._starts)

    def prior_cov(self) -> np.ndarray:
        """``(n, n)`` diagonal initial covariance (robot poses, then landmarks)."""
        var = np.concatenate(
            [
                np.tile(self._pose_std**2, self.n_robots),
                np.full(2 * self.system.n_landmarks, self._landmark_std**2),
            ]
        )
        return np.diag(var)

    def plan_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower (m,), upper (m,))`` box on theta: ``[0, 1]`` for the duration fractions,
        ``acceleration_bounds`` for the accelerations.
        """
        mask = self.controls_map().duration_mask()
        lower = np.where(mask, 0.0, self.acceleration_bounds[0])
        upper = np.where(mask, 1.0, self.acceleration_bounds[1])
        return lower, upper

    def initial_distribution(self) -> tuple[np.ndarray, np.ndarray]:
        """``(mean (m,), std (m,))`` of the Gaussian every optimizer starts from.

        Mean: equal durations and zero accelerations. The fraction ``v_i`` scales the free time
        still left at segment ``i``, ``F (S - i + 1) / S`` at the mean, so its std is
        ``duration_init_std`` divided by that: a one-std change moves the segment end by
        ``duration_init_std`` seconds, whatever ``T`` and ``S``.
        """
        ctl = self.controls_map()
        S, mask = self.segments, ctl.duration_mask()
        left = ctl.free_time * (S - np.arange(S - 1)) / S  # free time left at segment i
        mean = np.zeros(ctl.dim)
        std = np.full(ctl.dim, self.acceleration_init_std)
        mean[mask] = np.tile(ctl.equal_fractions(), self.n_robots)
        std[mask] = np.tile(self.duration_init_std / left, self.n_robots)
        return mean, std

    def final_positions(self, thetas: np.ndarray) -> np.ndarray:
        """``(K, R, 2)`` noise-free end points of plans ``thetas (K, m)`` (kinematics only: no
        filter, no sensing).
        """
        u = self.controls_map().controls(np.atleast_2d(np.asarray(thetas, float)))  # (K, N, R, 2)
        starts = self._starts.reshape(self.n_robots, 3)
        speed, omega = (np.moveaxis(u[..., i], 1, -1) for i in (0, 1))  # (K, R, N)
        px, py, _ = model.motion_end(
            np, starts[:, 0], starts[:, 1], starts[:, 2], speed, omega, self.dt
        )
        return np.stack([px, py], axis=-1)

    def initial_covariance(self, centre: np.ndarray | None = None) -> np.ndarray:
        """``(m, m)`` covariance of the Gaussian every sampling optimizer starts from (around
        :meth:`initial_distribution`'s mean, or around the plan ``centre (m,)``: a warm start),
        shaped by the plan's kinematics.

        Why. The goal term is the squared end-point error, and the end point is very sensitive
        to the early accelerations: the heading integrates omega and the position integrates the
        heading, so a change ``da`` of the first segment's acceleration moves the end point by
        about ``V da (T - t)^2 / 2`` -- metres for one ``acceleration_init_std``. Draws from the
        plain diagonal distribution therefore nearly all miss the target by metres, and are
        worse than the start mean (which reaches it): best-of-N returns the start plan and a
        sampler's elites collapse onto it. What a sampler should explore is the plans that
        still (nearly) reach the target, i.e. a valley with 2 constraints per robot in the
        robot's ``2S - 1`` parameters, which the diagonal distribution straddles.

        The rule (one for every scenario; ``endpoint_init_std = D``, in metres):

        1. **First order: the valley's directions.** In the units of the diagonal distribution,
           ``z = (theta - mean) / std``, let ``A = d p_end / d z`` (``2R x m``, central
           differences of the noise-free kinematics at the mean). The covariance ``C_z = I -
           A^+ A + A^+ M A^{+T}`` keeps unit variance along the directions that do not move an
           end point (the null space of ``A``), and sets the end-point covariance to ``A C_z
           A^T = M``, with ``M`` the diagonal distribution's own end-point covariance ``A A^T``
           with its eigenvalues capped at ``D_r^2``, robot by robot: no direction is widened,
           the ones that move an end point by more than ``D_r`` are narrowed to ``D_r``. ``D_r =
           max(D, miss_r)``, with ``miss_r`` the start plan's distance from robot ``r``'s target:
           a start that misses its target by metres (a user's layout; the shipped starts reach
           theirs) keeps a spread that covers the target.
        2. **Second order: the chart.** Along the null space the end point still moves at
           second order, so in the plan coordinates themselves full-spread draws still miss the
           targets by a metre or more. The samplers therefore draw in the end-point coordinates
           of :class:`activeslam.model.chart.EndPointChart` (:meth:`endpoint_chart`), in which the
           end point is exactly linear in the draw: there this covariance moves the end points
           by exactly ``M``, at most ``D`` in every direction, and leaves the rest of the plan
           at the scenario's spread.

        ``D`` is the goal term's reference distance ``D_REF = 0.5 m`` of the cost-weight rule
        (``studies/paper/weights.py``): a draw's end-point miss then costs about as much as the
        trace term at the initial plan, the largest change the trace term can pay for.
        Computing ``A`` costs ``2 m`` noise-free kinematic integrations (no filter), a property
        of the scenario like its bounds, not charged to any optimizer's budget.

        ``random`` draws from this distribution too (it is the floor the samplers are compared
        with, from the same start). ``endpoint_init_std: null`` returns ``diag(std^2)``.
        """
        mean, std = self.initial_distribution()
        mean = mean if centre is None else np.asarray(centre, float)
        if self.endpoint_init_std is None:
            return np.diag(std**2)
        m = mean.size
        A = end_point_jacobian(self, mean, std)  # (2R, m)
        # per robot (a robot's end point depends on its own plan only), in the SVD of its rows
        # A_r = U S V^T: C_z = I - V diag(1 - f) V^T with f = min(1, D_r / s_i)^2, i.e. the
        # formula above with A^+ M A^+T = V diag(min(1, D_r^2 / s_i^2)) V^T, computed without
        # inverting a small singular value (a straight start arc has one: its along-track end
        # point moves at second order only), D_r = max(D, the start plan's miss of the target)
        miss = np.linalg.norm(self.final_positions(mean[None])[0] - self._targets, axis=1)
        cz = np.eye(m)
        for r in range(self.n_robots):
            _, sing, vt = np.linalg.svd(A[2 * r : 2 * r + 2], full_matrices=False)
            cap = max(self.endpoint_init_std, float(miss[r]))
            with np.errstate(divide="ignore"):
                keep = np.minimum(1.0, np.where(sing > 0, cap / sing, np.inf)) ** 2
            cz -= (vt.T * (1.0 - keep)) @ vt
        cz = 0.5 * (cz + cz.T)
        return std[:, None] * cz * std[None, :]

    def endpoint_chart(self, centre: np.ndarray | None = None) -> EndPointChart | None:
        """The :class:`activeslam.model.chart.EndPointChart` the samplers draw in (``None`` when
        ``endpoint_init_std`` is null: the plain plan coordinates), with its origin at
        :meth:`initial_distribution`'s mean or at the plan ``centre (m,)``.
        """
        if self.endpoint_init_std is None:
            return None
        mean, std = self.initial_distribution()
        mean = mean if centre is None else np.asarray(centre, float)
        return EndPointChart(self, mean, std, *self.plan_bounds())
