"""Rollouts, costs and the planning problem on the paper's scenarios (reduced horizons)."""

import numpy as np
import pytest
from compose_helpers import compose_cfg
from omegaconf import OmegaConf

from activeslam.experiments.app import build
from activeslam.experiments.registry import make
from activeslam.planning.evaluation import evaluate_plan


def problem_for(scenario="single_robot", extra=()):
    cfg = compose_cfg([f"scenario={scenario}", *extra])
    return build(cfg)[1]


def test_noise_free_rollout_keeps_estimate_on_truth_and_reports_terms():
    problem = problem_for()
    thetas = np.repeat(problem.init_mean[None], 3, axis=0)
    batch = problem.simulate(thetas, None)
    np.testing.assert_allclose(batch.final_true, batch.final_belief.mean, atol=1e-12)
    terms = problem.evaluate(thetas)
    np.testing.assert_allclose(
        terms.total, terms.terms["goal"] + terms.terms["uncertainty"] + terms.terms["control"]
    )
    assert np.all(batch.information_gain <= 1e-15)
    assert problem.rollouts == 3


def test_noisy_rollouts_are_reproducible_and_differ_between_seeds():
    problem = problem_for()
    thetas = np.repeat(problem.init_mean[None], 2, axis=0)
    a = problem.simulate(thetas, np.random.default_rng(5))
    b = problem.simulate(thetas, np.random.default_rng(5))
    c = problem.simulate(thetas, np.random.default_rng(6))
    np.testing.assert_array_equal(a.final_true, b.final_true)
    assert not np.allclose(a.final_true, c.final_true)
    assert not np.allclose(a.final_true[0], a.final_true[1])  # each sample its own noise


def test_trace_weight_scales_uncertainty_term_only():
    problem = problem_for()
    theta = problem.init_mean[None]
    batch = problem.simulate(theta, None)
    t0 = make("cost", "terminal_trace", w_trace=0.0)(batch, problem.scenario)
    t1 = make("cost", "terminal_trace", w_trace=10.0)(batch, problem.scenario)
    assert t0.terms["uncertainty"][0] == 0.0
    assert t1.terms["uncertainty"][0] == pytest.approx(10 * np.trace(batch.final_belief.cov[0]))
    assert t1.terms["goal"][0] == t0.terms["goal"][0]


def test_information_gain_is_summed_uncertainty_reduction():
    problem = problem_for()
    theta = problem.init_mean[None]
    batch = problem.simulate(theta, None)
    terms = make("cost", "information_gain", w_info=2.0)(batch, problem.scenario)
    assert terms.terms["uncertainty"][0] == pytest.approx(2.0 * batch.information_gain[0])
    assert batch.landmark_sightings[0] > 0 and batch.information_gain[0] < 0


def test_control_cost_is_half_weighted_omega_squared():
    problem = problem_for(extra=["cost.control_weight=4.0"])
    theta = problem.init_mean.copy()
    theta[1] = 0.01  # a non-zero acceleration in the first segment
    batch = problem.simulate(theta[None], None)
    omega = problem.controls_map.omegas(theta[None])[0]
    expected = 0.5 * 4.0 * np.sum(omega**2) * problem.scenario.dt
    assert problem.cost(batch, problem.scenario).terms["control"][0] == pytest.approx(expected)


#: two_robot_obstacle with both robots heading straight at their targets and not turning (its
#: YAML starts them on their least-turning arcs, which pass outside the circle): the initial
#: mean then runs both robots through the safety circle
STRAIGHT_AT_OBSTACLE = [
    "scenario.robots.0.start=[3.0,0.0,2.1025]",
    "scenario.robots.0.initial_omega=0",
    "scenario.robots.1.start=[-1.0,0.0,1.7628]",
    "scenario.robots.1.initial_omega=0",
]


def test_obstacle_entering_plan_is_discarded_with_infinite_cost():
    problem = problem_for("two_robot_obstacle", ["scenario.dt=0.25", *STRAIGHT_AT_OBSTACLE])
    # the initial mean (straight ahead) runs both robots through the safety circle
    terms = problem.evaluate(problem.init_mean[None])
    assert not terms.feasible[0] and terms.total[0] == np.inf
    assert np.isfinite(terms.terms["goal"][0])  # terms still reported


def test_non_finite_plans_cost_infinity():
    problem = problem_for()
    thetas = np.repeat(problem.init_mean[None], 2, axis=0)
    thetas[1, 0] = np.nan
    total = problem.evaluate(thetas).total
    assert np.isfinite(total[0]) and total[1] == np.inf


def test_every_scenario_builds_and_rolls_out():
    from activeslam.experiments.registry import config_options

    for name in config_options("scenario"):
        cfg = compose_cfg([f"scenario={name}", "scenario.duration_s=5"])  # 20 steps
        scenario, problem, _, _ = build(cfg)
        assert scenario.name == name
        assert OmegaConf.select(cfg, "scenario.name") == name
        terms = problem.evaluate(problem.init_mean[None])
        assert terms.total.shape == (1,)


@pytest.mark.parametrize(
    "overrides, key, other",
    [
        (["scenario.prior.landmark_std=0"], "scenario.prior.landmark_std", None),
        (["scenario.prior.robot_pose_std=[0.01,0.0,0.005]"], "scenario.prior.robot_pose_std", None),
        (["scenario.measurement_noise_std=0"], "scenario.measurement_noise_std", None),
        (["scenario.dt=0.3"], "scenario.dt", "scenario.duration_s"),  # 50 / 0.3 steps
        (["scenario.dt=0.5"], "scenario.dt", "scenario.sensor_rate"),  # slower than the sensor
        (["scenario.horizon_steps=20"], "scenario.horizon_steps", "scenario.duration_s"),
        # T/S < 0.5 s: the horizon or the segment count is wrong (which, the values cannot tell):
        # both are named, first, and the bounds only as what they violate
        (["scenario.duration_s=1"], "scenario.duration_s / scenario.segments", None),
        (["scenario.segments=150"], "scenario.duration_s / scenario.segments", None),
        (
            ["scenario.segments=201", "scenario.min_duration=0.01"],
            "scenario.duration_s / scenario.segments",
            "horizon_steps = 200",
        ),  # > 200 steps
        (["scenario.duration_s=0"], "scenario.duration_s", None),
        (["scenario.min_duration=-1"], "scenario.min_duration", None),
    ],
)
def test_bad_scenario_values_name_the_key_that_is_wrong(overrides, key, other):
    """Bad priors are rejected before any rollout; a wrong dt, horizon or segment count names
    its own key (and the key it conflicts with), not ``scenario.min_duration``.
    """
    with pytest.raises(ValueError) as info:
        build(compose_cfg(overrides))
    message = str(info.value)
    assert message.startswith(key), message
    if other:
        assert other in message, message
    if key != "scenario.min_duration":
        assert not message.startswith("scenario.min_duration")


def test_horizon_in_seconds_and_a_consistent_step_count_are_accepted():
    scenario = build(compose_cfg(["scenario.horizon_steps=200"]))[0]  # FAST: dt = 0.25, T = 50
    assert scenario.horizon_steps == 200 and scenario.horizon == pytest.approx(50.0)
    paper = build(compose_cfg(["scenario.dt=0.05"]))[0]
    assert paper.horizon_steps == 1000


def test_reduced_profile_overrides_the_scenario_and_experiment():
    from hydra import compose, initialize_config_dir

    from activeslam.experiments.registry import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=["profile=reduced", "experiment=fig9_10_landmarks_trace"])
        paper = compose("config", overrides=["experiment=fig9_10_landmarks_trace"])
    assert cfg.scenario.name == "two_robot_landmarks" and cfg.scenario.dt == 0.25
    assert cfg.evaluation.runs < paper.evaluation.runs and paper.scenario.dt == 0.05
    assert build(cfg)[0].horizon_steps == 300  # the paper's 75 s


def test_measurements_only_at_sensing_steps():
    """At dt = 0.05 the 4 Hz sensor ticks every 5th step: no sighting, update or information
    gain in between, and the mutual-sight fraction is per sensing step.
    """
    problem = problem_for("two_robot_meet", ["scenario.dt=0.05"])
    batch = problem.simulate(problem.init_mean[None], None, record=True)
    sensing = problem.scenario.system.sensing_steps(problem.scenario.horizon_steps)
    rec = batch.recording
    assert batch.sensing_steps == sensing.sum() == 200  # 50 s at 4 Hz
    assert not rec.visible[0, 1:][~sensing].any() and rec.visible[0, 1:][sensing].any()
    # between ticks the trace only grows (prediction); at a tick with sightings the update takes
    # information: the trace grows less than over the prediction-only step before it (it need
    # not drop below the previous step's: the prediction adds noise first)
    grows = np.diff(rec.trace[0])
    assert np.all(grows[~sensing] >= 0)
    seen = rec.visible[0, 1:].any(axis=-1)  # (N,) steps 1..N with any sighting
    ticks = np.flatnonzero(sensing & seen)
    assert ticks.size > 0 and np.all(ticks > 0)
    assert np.all(grows[ticks] < grows[ticks - 1])
    assert batch.information_gain[0] < 0
    # the counters, from the recorded sightings: robot-robot pairs are those whose target < R
    robot_pair = np.asarray(problem.scenario.system.pairs)[:, 1] < problem.scenario.n_robots
    visible = rec.visible[0, 1:]
    assert batch.robot_sightings[0] == visible[:, robot_pair].sum()
    assert batch.landmark_sightings[0] == visible[:, ~robot_pair].sum()
    assert batch.mutual_steps[0] == visible[:, robot_pair].any(axis=-1).sum()
    assert 0 < batch.mutual_steps[0] <= batch.sensing_steps
    # the mutual-sight fraction is per sensing step (200), not per time step (1000)
    metrics, noisy = evaluate_plan(problem, problem.init_mean, runs=2, seed=0)
    assert noisy.sensing_steps == sensing.sum()
    assert metrics["mutual_visibility_fraction"] == pytest.approx(
        noisy.mutual_steps.mean() / sensing.sum()
    )
