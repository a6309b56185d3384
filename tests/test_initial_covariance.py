"""The samplers' start distribution (Scenario.initial_covariance) and the end-point chart they
draw in (activeslam/model/chart.py), built from the shipped YAMLs.

The rule: in the diagonal distribution's units, the directions that do not move an end point
(first order) keep their spread, and no direction moves an end point by more than
``endpoint_init_std``; in the chart the end points are linear in the draw, so that holds for the
plans themselves. ``random`` and the sampling searches draw from it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from activeslam.model.scenario import Scenario
from activeslam.optimizers.base import initial_covariance

CONF = Path(__file__).resolve().parents[1] / "conf" / "scenario"
SCENARIOS = sorted(p.stem for p in CONF.glob("*.yaml"))


def load(name: str, **overrides) -> Scenario:
    from compose_helpers import compose_cfg

    cfg = compose_cfg([f"scenario={name}"], fast=False)  # with the scenario's own defaults
    d = OmegaConf.to_container(cfg.scenario, resolve=True)
    d.update(dt=0.25, horizon_steps=None, **overrides)  # the reduced profile's step
    return Scenario.from_dict(d)


def end_jacobian(sc: Scenario, mean, std, h=1e-3) -> np.ndarray:
    """``d p_end / d z`` by central differences, ``z = (theta - mean) / std``."""
    m = mean.size
    steps = h * np.diag(std)
    ends = sc.final_positions(np.vstack([mean + steps, mean - steps])).reshape(2 * m, -1)
    return ((ends[:m] - ends[m:]) / (2 * h)).T


@pytest.mark.parametrize("name", SCENARIOS)
def test_shaped_start_keeps_the_valley_and_caps_the_end_point_spread(name):
    sc = load(name)
    assert sc.endpoint_init_std is not None  # every shipped scenario uses the rule
    mean, std = sc.initial_distribution()
    cov = sc.initial_covariance()
    assert cov.shape == (mean.size, mean.size)
    assert np.allclose(cov, cov.T)
    assert np.linalg.eigvalsh(cov).min() > -1e-12 * np.abs(cov).max()
    A = end_jacobian(sc, mean, std)
    cz = cov / np.outer(std, std)
    # first order: the end-point covariance is at most D^2 in every direction ...
    ends = A @ cz @ A.T
    miss = np.linalg.norm(sc.final_positions(mean[None])[0] - sc.targets, axis=1)
    assert miss.max() < sc.endpoint_init_std  # the shipped starts reach their targets
    assert np.linalg.eigvalsh(ends).max() <= sc.endpoint_init_std**2 * (1 + 1e-6)
    # ... and it is the diagonal distribution's where that was already below D^2 (capped, not
    # replaced): the unshaped one moves the first acceleration's end point by metres
    assert np.linalg.eigvalsh(A @ A.T).max() > 4 * sc.endpoint_init_std**2
    # the directions that keep the end points keep their unit spread
    _, _, vt = np.linalg.svd(A)
    null = vt[A.shape[0] :].T  # (m, m - 2R)
    assert np.allclose(null.T @ cz @ null, np.eye(null.shape[1]), atol=1e-6)


def test_a_start_that_misses_its_target_keeps_a_spread_that_covers_it():
    sc = load(
        "single_robot",
        robots=[
            {"start": [0.0, 0.0, 1.2], "target": [2.0, 15.0], "speed": 0.31, "initial_omega": 0.0}
        ],
    )
    mean, std = sc.initial_distribution()
    miss = np.linalg.norm(sc.final_positions(mean[None])[0] - sc.targets, axis=1)[0]
    assert miss > 3 * sc.endpoint_init_std
    A = end_jacobian(sc, mean, std)
    cz = sc.initial_covariance() / np.outer(std, std)
    top = np.linalg.eigvalsh(A @ cz @ A.T).max()
    assert sc.endpoint_init_std**2 < top <= miss**2 * 1.01


def test_endpoint_init_std_null_gives_the_diagonal_and_bad_values_name_the_key():
    sc = load("two_robot_meet", endpoint_init_std=None)
    _, std = sc.initial_distribution()
    assert np.array_equal(sc.initial_covariance(), np.diag(std**2))
    with pytest.raises(ValueError, match=r"scenario\.endpoint_init_std"):
        load("two_robot_meet", endpoint_init_std=-0.5)
    with pytest.raises(ValueError, match=r"scenario\.endpoint_init_std"):
        load("two_robot_meet", endpoint_init_std="wide")


@pytest.mark.parametrize("name", ["single_robot", "two_robot_meet", "two_robot_landmarks"])
def test_chart_makes_the_end_points_linear_and_inverts(name):
    """In the chart the end point of a draw is its first-order prediction: exactly within a
    third of the start spread, and far closer than uncorrected at the full spread; from_plan
    undoes to_plan where it converged.
    """
    sc = load(name)
    chart = sc.endpoint_chart()
    mean, std = sc.initial_distribution()
    lower, upper = sc.plan_bounds()
    cov = sc.initial_covariance()
    rng = np.random.default_rng(7)
    root = np.linalg.cholesky(cov + 1e-18 * np.eye(mean.size))
    unit = rng.standard_normal((200, mean.size)) @ root.T

    def misses(scale):
        u = np.clip(mean + scale * unit, lower, upper)
        predicted = chart.end0 + ((u - mean) / std) @ chart.A.T
        plain = np.linalg.norm(sc.final_positions(u).reshape(200, -1) - predicted, axis=1)
        plans = chart.to_plan(u)
        assert np.all((plans >= lower) & (plans <= upper))
        charted = np.linalg.norm(sc.final_positions(plans).reshape(200, -1) - predicted, axis=1)
        return u, plans, plain, charted

    u, plans, plain, charted = misses(1.0)
    assert np.median(plain) > 1.0  # the curvature the chart removes (near the mean, below)
    u, plans, plain, charted = misses(1 / 3)
    assert np.median(plain) > 0.1
    assert np.median(charted) < 0.05 * np.median(plain)
    # near the mean the charted draws' end points spread by at most endpoint_init_std / 3
    moves = np.linalg.norm(sc.final_positions(plans) - sc.final_positions(mean[None]), axis=-1)
    assert np.median(moves) < 1.5 * sc.endpoint_init_std / 3  # 2-d norm: median 1.18 sigma
    back = chart.from_plan(plans)
    inside = np.all((u > lower) & (u < upper), axis=1) & (charted < 1e-3)
    assert inside.sum() > 20
    assert np.allclose(back[inside], u[inside], atol=1e-4 * std.max())
    # the start mean is its own chart point
    assert np.allclose(chart.to_plan(mean[None])[0], mean)


def test_no_chart_without_endpoint_init_std():
    assert load("single_robot", endpoint_init_std=None).endpoint_chart() is None


def test_random_draws_come_from_the_shaped_start():
    """The floor draws from the same distribution, in the same chart, as the samplers."""
    from types import SimpleNamespace

    from activeslam.optimizers.random_draws import RandomDraws
    from activeslam.optimizers.runner import minimize
    from activeslam.planning.space import principal_root

    sc = load("single_robot")
    mean, std = sc.initial_distribution()
    cov = sc.initial_covariance()
    lower, upper = sc.plan_bounds()
    chart = sc.endpoint_chart()
    seen = []

    class Probe(SimpleNamespace):
        rollouts = 0

        def evaluate(self, thetas, rng=None):
            from activeslam.core.types import CostTerms

            thetas = np.atleast_2d(thetas)
            seen.append(thetas)
            self.rollouts += len(thetas)
            z = np.zeros(len(thetas))
            return CostTerms(z, {"goal": z, "uncertainty": z, "control": z}, z == 0)

    problem = Probe(
        dim=mean.size,
        lower=lower,
        upper=upper,
        init_mean=mean,
        init_std=std,
        init_cov=cov,
        chart=chart,
    )
    assert np.array_equal(initial_covariance(problem), cov)
    opt = RandomDraws(population=2000, max_iterations=1, max_rollouts=None, max_wall_time_s=None)
    minimize(opt, problem, np.random.default_rng(0))
    draws = np.vstack(seen)[1:]  # the start plan first
    # exactly the images through the chart of draws from N(init_mean, init_cov) (same rng),
    # drawn along the covariance's principal axes (the standardized space's root)
    root = principal_root(cov)
    np.testing.assert_allclose(root @ root.T, cov, rtol=0, atol=1e-12 * np.abs(cov).max())
    u = np.clip(
        chart.from_plan(mean)[0]
        + np.random.default_rng(0).standard_normal((2000, mean.size)) @ root.T,
        lower,
        upper,
    )
    np.testing.assert_allclose(draws, chart.to_plan(u), rtol=0, atol=1e-12)
    # and that is not the diagonal distribution: the accelerations' covariance is the shaped
    acc = ~sc.controls_map().duration_mask()
    sample = np.cov(u[:, acc].T)
    target = cov[np.ix_(acc, acc)]
    assert np.abs(sample - target).max() < 0.15 * np.abs(target).max()
    assert np.abs(sample - np.diag(std[acc] ** 2)).max() > 0.3 * std[acc].max() ** 2


@pytest.mark.parametrize("name", ["single_robot", "two_robot_landmarks"])
def test_final_positions_equal_the_step_by_step_motion_model(name):
    """The chart's end points (model.motion_end: the Euler recursion as one running sum) are the
    System's noise-free motion iterated step by step, bitwise: one model, two evaluation orders
    that add in the same order.
    """
    from activeslam.model.system import System

    sc = load(name)
    mean, std = sc.initial_distribution()
    thetas = mean + np.random.default_rng(5).standard_normal((7, mean.size)) * std
    u = sc.controls_map().controls(thetas)
    R = sc.n_robots
    robots = System(
        R,
        np.zeros((0, 2)),
        sc.dt,
        sc.wheel_base,
        sc.wheel_noise_density,
        sc.measurement_noise_std,
        sc.sensing_range,
        bool(sc.robot_sensing),
        sc.sensor_rate,
    )
    x = np.tile(sc._starts.reshape(-1), (u.shape[0], 1))
    for k in range(u.shape[1]):
        x = robots.motion(x, u[:, k])
    np.testing.assert_array_equal(sc.final_positions(thetas), x.reshape(-1, R, 3)[..., :2])
