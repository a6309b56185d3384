"""Scenarios shared by the estimator tests: systems, priors, controls and simulated data.

Everything is seeded and vectorised over the batch K (one true trajectory per sample).

* :func:`two_robot_circles`: the long-horizon case (1500 steps, dt = 0.05, V = 0.3 as in the
  paper's third experiment). Robot 1 starts at (0, 0) heading east and drives a left circle of
  radius 4 about (0, 4); robot 2 mirrors it from (6, 0) heading west about (6, 4). The robots
  are within sensing range of each other for steps ~100-735 (and meet at x = 3); 14 landmarks
  sit on rings of radius 2.5 and 5.5 around the two centres, so most steps have sightings.
* :func:`coarse_scenario` / :func:`random_plans`: a shipped scenario YAML at a coarser dt, and
  seeded plans drawn from its initial distribution (the backend-agreement tests).
* :func:`single_robot_mc` / :func:`two_robot_mc`: the Monte Carlo consistency cases (the paper's
  models, dt = 0.05, V = 0.31, 150 steps, a few landmarks near the path). See
  :func:`consistency_prior` for the prior.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from activeslam.estimators.base import Belief, Measurements
from activeslam.model.scenario import Scenario
from activeslam.model.system import System
from activeslam.testing.estimators import relative_error  # noqa: F401  (the tests' import)


@dataclass
class Case:
    """A simulated data set: the model, a prior belief, controls and the truth it produced."""

    system: System
    prior: Belief  # (K, n)
    controls: np.ndarray  # (T, K, R, 2)
    truth: np.ndarray  # (T, K, n): the true state after each step
    measurements: list  # T Measurements, each z (K, J, 2), visible (K, J)

    @property
    def steps(self) -> int:
        return self.controls.shape[0]


def consistency_prior(
    system: System, robot_poses, *, pos_std=0.05, heading_std=0.02, landmark_std=0.3
):
    """Prior ``(mean (n,), cov (n, n))``: nominal poses and landmarks, diagonal covariance.

    Robots are known to ``pos_std`` m in x, y and ``heading_std`` rad in heading; the map is
    "partially known" (paper, section VI): each landmark to ``landmark_std`` m per axis.
    """
    mean = system.stack_state(robot_poses)
    std = np.concatenate(
        [
            np.tile([pos_std, pos_std, heading_std], system.n_robots),
            np.full(2 * system.n_landmarks, landmark_std),
        ]
    )
    return mean, np.diag(std**2)


def simulate(
    system, prior_mean, prior_cov, controls, rng, *, K: int, truth_from_prior: bool = True
) -> Case:
    """Draw K true initial states from the prior, roll the true system and sample sightings.

    ``truth_from_prior=False`` starts every truth at the prior mean instead (the filter's
    initial error is then zero; the belief is still the prior).
    """
    n = system.n
    if truth_from_prior:
        x = rng.multivariate_normal(prior_mean, prior_cov, size=K, method="eigh")
    else:
        x = np.tile(prior_mean, (K, 1))
    truth, meas = [], []
    for t in range(controls.shape[0]):
        x = system.sample_motion(x, controls[t], rng)
        truth.append(x)
        meas.append(system.sample_measurements(x, rng))
    prior = Belief.tile(prior_mean, prior_cov, K)
    assert prior.n == n
    return Case(system, prior, controls, np.array(truth), meas)


def run(estimator, case: Case, every=None):
    """Filter the whole case; ``every(t, belief)`` is called after each step. Returns the last."""
    belief = case.prior
    for t in range(case.steps):
        belief = estimator.step(belief, case.system, case.controls[t], case.measurements[t])
        if every is not None:
            every(t, belief)
    return belief


# ---------------------------------------------------------------- long horizon
def two_robot_circles(K: int = 2, steps: int = 1500, seed: int = 0) -> Case:
    """Two robots on mirrored circles that meet, 14 landmarks around them (n = 34)."""
    speed, radius, dt = 0.3, 4.0, 0.05
    centres = np.array([[0.0, radius], [6.0, radius]])
    angles = 2 * np.pi * np.arange(7) / 7
    rings = [
        c + r * np.stack([np.cos(angles + off), np.sin(angles + off)], 1)
        for c in centres
        for r, off in ((2.5, 0.2), (5.5, 0.6))
    ]
    landmarks = np.concatenate(rings)[::2]  # 14 landmarks, alternating rings
    system = System(
        n_robots=2,
        landmarks=landmarks,
        dt=dt,
        wheel_base=0.5,
        wheel_noise_density=0.03 * np.sqrt(dt),
        measurement_noise_std=0.1,
        sensing_range=3.0,
    )  # 0.03 m/s per step of dt, as noise per second
    poses = np.array([[0.0, 0.0, 0.0], [6.0, 0.0, np.pi]])
    omega = speed / radius
    u = np.array([[speed, omega], [speed, -omega]])
    controls = np.broadcast_to(u, (steps, K, 2, 2)).copy()
    mean, cov = consistency_prior(system, poses, landmark_std=0.5)
    return simulate(system, mean, cov, controls, np.random.default_rng(seed), K=K)


@functools.cache
def long_horizon_case() -> Case:
    """:func:`two_robot_circles` with K = 2, simulated once per test session (do not mutate)."""
    return two_robot_circles(K=2, steps=1500, seed=0)


# ------------------------------------------------------------------ Monte Carlo
#: Monte Carlo cases see every target at every step. With a range gate on the true state the
#: runs that first see a landmark are those whose true landmark is nearer than the estimate
#: says; a filter that ignores this "negative information" is then slightly overconfident
#: (measured here: time-averaged NEES 3-5 % above n with a 2 m range and 0.3 m landmark prior),
#: which is a property of the measurement model, not of the estimator under test.
MC_SENSING_RANGE = 100.0
#: wheel-speed noise density, m/sqrt(s): a speed std of 0.05 m/s per step of dt = 0.05
MC_WHEEL_NOISE_DENSITY = 0.05 * np.sqrt(0.05)


def single_robot_mc(
    K: int = 200,
    steps: int = 100,
    seed: int = 1,
    *,
    wheel_noise_density=MC_WHEEL_NOISE_DENSITY,
    sensing_range=MC_SENSING_RANGE,
    **prior,
) -> Case:
    """One robot driving a gentle left arc past 4 landmarks (n = 11, J = 4)."""
    landmarks = np.array([[0.8, 1.2], [1.8, -1.0], [2.5, 1.6], [3.2, -0.4]])
    system = System(
        n_robots=1,
        landmarks=landmarks,
        dt=0.05,
        wheel_base=0.5,
        wheel_noise_density=wheel_noise_density,
        measurement_noise_std=0.1,
        sensing_range=sensing_range,
    )
    controls = np.broadcast_to(np.array([[0.31, 0.1]]), (steps, K, 1, 2)).copy()
    mean, cov = consistency_prior(system, [[0.0, 0.0, 0.0]], **prior)
    return simulate(system, mean, cov, controls, np.random.default_rng(seed), K=K)


def two_robot_mc(
    K: int = 200,
    steps: int = 100,
    seed: int = 2,
    *,
    wheel_noise_density=MC_WHEEL_NOISE_DENSITY,
    sensing_range=MC_SENSING_RANGE,
    **prior,
) -> Case:
    """Two robots driving towards each other past 3 landmarks, seeing each other (n = 12,
    J = 8).
    """
    landmarks = np.array([[1.0, 1.5], [2.5, -1.0], [3.0, 1.8]])
    system = System(
        n_robots=2,
        landmarks=landmarks,
        dt=0.05,
        wheel_base=0.5,
        wheel_noise_density=wheel_noise_density,
        measurement_noise_std=0.1,
        sensing_range=sensing_range,
    )
    u = np.array([[0.31, 0.05], [0.31, -0.05]])
    controls = np.broadcast_to(u, (steps, K, 2, 2)).copy()
    mean, cov = consistency_prior(system, [[0.0, 0.0, 0.0], [4.0, 0.6, np.pi]], **prior)
    return simulate(system, mean, cov, controls, np.random.default_rng(seed), K=K)


def masked(measurements: Measurements, j: int) -> Measurements:
    """The same measurements with only sighting ``j`` kept visible."""
    vis = np.zeros_like(measurements.visible)
    vis[:, j] = measurements.visible[:, j]
    return Measurements(measurements.z, vis)


def coarse_scenario(path: Path, factor: int = 5) -> Scenario:
    """The scenario YAML at ``path`` with ``dt`` multiplied by ``factor`` (the horizon follows
    from ``duration_s``): the same physics, fewer steps.
    """
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    with initialize_config_dir(config_dir=str(Path(path).parent.parent), version_base="1.3"):
        cfg = compose("config", overrides=[f"scenario={Path(path).stem}"])  # its defaults too
    d = OmegaConf.to_container(cfg.scenario, resolve=True)
    d["dt"] = d["dt"] * factor
    return Scenario.from_dict(d)


def random_plans(sc: Scenario, K: int, seed: int) -> np.ndarray:
    """``K`` plans drawn (seeded) from the scenario's initial distribution, clipped to its
    bounds.
    """
    lo, hi = sc.plan_bounds()
    mean, std = sc.initial_distribution()
    rng = np.random.default_rng(seed)
    return np.clip(mean + std * rng.standard_normal((K, mean.size)), lo, hi)
