"""Every metric of :func:`activeslam.planning.evaluation.evaluate_plan` against a hand-made batch.

The problem is a stand-in: its ``simulate`` returns a batch of two runs of two robots and one
landmark whose values are chosen so that each metric has a different, hand-computable value (and
so that the plausible wrong formulas give other numbers: a mean of distances instead of the RMSE,
an RMSE without the square root, a NEES without the wrapped heading, a landmark leaking into the
robots' positions). Its ``score`` is the real :meth:`PlanningProblem.score` (feasibility and the
margin come from it), run on a stand-in cost with known terms. The expected values are computed
in the test from the definitions in ``docs/results.md``, never by the code under test.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from activeslam.core.types import Belief, CostTerms
from activeslam.planning.evaluation import evaluate_plan
from activeslam.planning.problem import PlanningProblem
from activeslam.rollout.batch import Recording, RolloutBatch

#: every key evaluate_plan returns; a new metric must get a check here
METRICS = {
    "cost_total",
    "cost_goal",
    "cost_uncertainty",
    "cost_control",
    "collision_rate",
    "infeasible_fraction",
    "final_goal_error",
    "final_trace",
    "final_position_rmse",
    "ate",
    "nees",
    "nees_dof",
    "landmark_sightings",
    "robot_sightings",
    "mutual_visibility_fraction",
    "min_obstacle_clearance",
    "evaluation_runs",
}

R, L = 2, 1
N_STATE = 3 * R + 2 * L  # 8
TARGETS = np.array([[10.0, 0.0], [0.0, 10.0]])

# the true final states of the two runs: robots (x, y, heading) then the landmark (x, y)
TRUE = np.array(
    [
        [10.0, 3.0, 0.1, 0.0, 10.0, -3.0, 50.0, 50.0],  # goal distances 3, 0
        [13.0, 4.0, 3.0, 6.0, 18.0, 0.5, -50.0, 20.0],  # goal distances 5, 10
    ]
)
# the estimated means: position errors (1, 0), (0, 1) in run 0; (0, -1), (7, 0) in run 1
# (distances 1, 1, 1, 7: mean 2.5, mean square 13, RMSE sqrt(13)); heading errors 0.2, -0.1 in
# run 0 and, in run 1, 3.0 - (-3.2) = 6.2 (wraps to 6.2 - 2 pi) and 0; landmark errors 1, 2 / 0, 0
EST = np.array(
    [
        [9.0, 3.0, -0.1, 0.0, 9.0, -2.9, 49.0, 48.0],
        [13.0, 5.0, -3.2, -1.0, 18.0, 0.5, -50.0, 20.0],
    ]
)
# diagonal covariances, different per run and per component
VAR = np.array(
    [
        [0.5, 2.0, 0.04, 1.0, 4.0, 0.01, 1.0, 2.0],
        [1.0, 1.0, 0.25, 7.0, 1.0, 1.0, 3.0, 3.0],
    ]
)


# a recording of 3 steps (t_0..t_2) of the two runs: true paths, and estimates off by (dx, dy)
# per run, step and robot, chosen with position errors of length 0, 5 (3-4-5) and 1 (and one 13,
# 5-12-13) so that the ATE's RMSE differs from a mean of distances; the heading errors (1.0) and
# the path itself must not enter it
PATH = np.arange(2 * 3 * R * 3, dtype=float).reshape(2, 3, R, 3) / 7.0
OFFSET = np.array(
    [
        [[[0.0, 0.0], [3.0, 4.0]], [[1.0, 0.0], [0.0, -1.0]], [[-3.0, 4.0], [0.0, 1.0]]],
        [[[5.0, 12.0], [0.0, 0.0]], [[0.0, 0.0], [-1.0, 0.0]], [[4.0, -3.0], [1.0, 0.0]]],
    ]
)  # (runs, steps, robots, 2): squared lengths 0 25 1 1 25 1 / 169 0 0 1 25 1, sum 249 over 12
ATE = math.sqrt(249.0 / 12.0)


def hand_recording(offset=OFFSET) -> Recording:
    est = PATH.copy()
    est[..., :2] += offset
    est[..., 2] += 1.0
    K, steps = PATH.shape[:2]
    return Recording(
        PATH.copy(),
        est,
        np.ones_like(PATH),
        np.ones((K, steps)),
        np.zeros((K, steps, 1), bool),
        np.zeros((K, L, 2)),
    )


def hand_batch(
    min_clearance=(2.0, 0.75), sensing_steps=10, mutual=(3, 6), recording=None
) -> RolloutBatch:
    cov = np.stack([np.diag(v) for v in VAR])
    K = TRUE.shape[0]
    return RolloutBatch(
        final_true=TRUE.copy(),
        final_belief=Belief(EST.copy(), cov),
        landmark_sightings=np.array([4.0, 9.0]),
        robot_sightings=np.array([1.0, 6.0]),
        mutual_steps=np.asarray(mutual, float),
        information_gain=np.array([-1.0, -2.0]),
        control_sq=np.zeros(K),
        min_clearance=np.asarray(min_clearance, float),
        horizon_steps=20,
        sensing_steps=sensing_steps,
        recording=hand_recording() if recording is None else recording,
    )


class HandCost:
    """Known terms per run; ``total = goal + 2 uncertainty + 10 control``."""

    def __call__(self, batch, scenario):
        goal = np.array([1.0, 3.0])
        uncertainty = np.array([2.0, 6.0])
        control = np.array([0.5, 0.25])
        terms = {"goal": goal, "uncertainty": uncertainty, "control": control}
        return CostTerms(goal + 2 * uncertainty + 10 * control, terms)


class HandProblem:
    """What :func:`evaluate_plan` reads of a problem; ``score`` is the real one."""

    score = PlanningProblem.score

    def __init__(self, batch: RolloutBatch, n_robots=R, obstacles=((5.0, 5.0, 1.0),)):
        self.batch = batch
        self.cost = HandCost()
        system = SimpleNamespace(n=N_STATE, angle_indices=3 * np.arange(n_robots) + 2)
        self.scenario = SimpleNamespace(
            n_robots=n_robots,
            targets=TARGETS[:n_robots],
            obstacle_list=list(obstacles),
            safety_margin=1.0,  # planning margin: the evaluation must not apply it
            system=system,
        )
        self.calls = []

    def simulate(self, thetas, rng, record=False, truth_noise_scale=1.0):
        self.calls.append((np.array(thetas), record))
        return self.batch


def test_every_metric_equals_its_definition_on_a_hand_made_batch():
    problem = HandProblem(hand_batch())
    theta = np.array([0.1, -0.2, 0.3])
    metrics, batch = evaluate_plan(problem, theta, runs=2, seed=(1, 2))
    assert batch is problem.batch
    # the plan is executed `runs` times, with the recording on
    ((thetas, record),) = problem.calls
    assert record is True
    np.testing.assert_array_equal(thetas, np.tile(theta, (2, 1)))

    # costs: totals 1 + 4 + 5 = 10 and 3 + 12 + 2.5 = 17.5; both runs feasible (clearance 0.75 is
    # inside the planning margin 1.0 but outside the safety circle)
    expected = {
        "cost_total": (10.0 + 17.5) / 2,
        "cost_goal": 2.0,
        "cost_uncertainty": 4.0,
        "cost_control": 0.375,
        "collision_rate": 0.0,
        "infeasible_fraction": 0.0,
        # mean over runs and robots of the distance to the target: (3 + 0 + 5 + 10) / 4
        "final_goal_error": 4.5,
        # mean of the traces: sum of VAR rows, 10.55 and 17.25
        "final_trace": (10.55 + 17.25) / 2,
        # sqrt of the mean squared position error over runs and robots: sqrt((1 + 1 + 1 + 49) / 4)
        "final_position_rmse": math.sqrt(13.0),
        # the RMSE over runs, steps and robots of the recorded position errors (OFFSET)
        "ate": ATE,
        "nees_dof": 8,
        "landmark_sightings": 6.5,
        "robot_sightings": 3.5,
        # mean mutual steps 4.5 over 10 sensing steps
        "mutual_visibility_fraction": 0.45,
        "min_obstacle_clearance": 0.75,
        "evaluation_runs": 2,
    }
    # NEES e^T P^-1 e with diagonal P: sum of e_i^2 / var_i, headings wrapped to (-pi, pi]
    e0 = np.array([1.0, 0.0, 0.2, 0.0, 1.0, -0.1, 1.0, 2.0])
    e1 = np.array([0.0, -1.0, 6.2 - 2 * math.pi, 7.0, 0.0, 0.0, 0.0, 0.0])
    nees0 = sum(e**2 / v for e, v in zip(e0, VAR[0], strict=True))
    nees1 = sum(e**2 / v for e, v in zip(e1, VAR[1], strict=True))
    # by hand: 2 + 1 + 0.25 + 1 + 1 + 2 = 7.25; 1 + (6.2 - 2 pi)^2 / 0.25 + 7
    assert nees0 == pytest.approx(7.25)
    assert nees1 == pytest.approx(8.0 + (6.2 - 2 * math.pi) ** 2 * 4)
    expected["nees"] = (nees0 + nees1) / 2

    assert set(metrics) == METRICS
    assert set(expected) == METRICS
    for key, value in expected.items():
        assert metrics[key] == pytest.approx(value, rel=1e-12, abs=1e-12), key
    assert isinstance(metrics["nees_dof"], int)
    assert isinstance(metrics["evaluation_runs"], int)


def test_a_run_inside_the_safety_circle_is_infeasible_and_sets_the_clearance():
    # run 1 enters the circle (clearance -0.25 < 0); run 0 is only inside the planning margin
    problem = HandProblem(hand_batch(min_clearance=(0.5, -0.25)))
    metrics, _ = evaluate_plan(problem, np.zeros(3), runs=2, seed=0)
    assert metrics["infeasible_fraction"] == pytest.approx(0.5)
    assert metrics["collision_rate"] == pytest.approx(0.5)
    assert metrics["min_obstacle_clearance"] == pytest.approx(-0.25)
    # the costs are run 0's alone (the collision-free run): finite, never the inf of run 1
    assert metrics["cost_total"] == pytest.approx(1.0 + 2 * 2.0 + 10 * 0.5)
    assert metrics["cost_goal"] == pytest.approx(1.0)
    assert metrics["cost_uncertainty"] == pytest.approx(2.0)
    assert metrics["cost_control"] == pytest.approx(0.5)


def test_a_margin_clearance_is_feasible_in_the_evaluation():
    # both runs inside the planning margin (1.0), outside the circle: none infeasible
    problem = HandProblem(hand_batch(min_clearance=(0.5, 0.01)))
    metrics, _ = evaluate_plan(problem, np.zeros(3), runs=2, seed=0)
    assert metrics["infeasible_fraction"] == 0.0
    assert metrics["cost_total"] == pytest.approx(13.75)


def test_undefined_metrics_are_nan():
    # no obstacles: no clearance; no sensing step: no visibility fraction
    problem = HandProblem(hand_batch(sensing_steps=0), obstacles=())
    metrics, _ = evaluate_plan(problem, np.zeros(3), runs=2, seed=0)
    assert math.isnan(metrics["min_obstacle_clearance"])
    assert math.isnan(metrics["mutual_visibility_fraction"])


def test_one_robot_has_no_mutual_visibility_and_its_own_rmse():
    # one robot: the state's robot block is its first 3 entries; treat the rest as landmarks
    batch = hand_batch()
    problem = HandProblem(batch, n_robots=1)
    metrics, _ = evaluate_plan(problem, np.zeros(3), runs=2, seed=0)
    assert math.isnan(metrics["mutual_visibility_fraction"])
    # robot 0's position errors: distances 1 and 1
    assert metrics["final_position_rmse"] == pytest.approx(1.0)
    # its goal distances: 3 and 5
    assert metrics["final_goal_error"] == pytest.approx(4.0)


@pytest.mark.parametrize(("dx", "dy"), [(0.3, -0.4), (0.0, 2.0), (-1.5, 0.0)])
def test_an_estimate_offset_by_a_constant_has_that_offset_as_its_ate(dx, dy):
    """Every estimated position off the true one by ``(dx, dy)`` at every step, run and robot
    (the headings off too, which the ATE ignores): the ATE is ``|(dx, dy)|``.
    """
    offset = np.broadcast_to([dx, dy], OFFSET.shape)
    problem = HandProblem(hand_batch(recording=hand_recording(offset)))
    metrics, _ = evaluate_plan(problem, np.zeros(3), runs=2, seed=0)
    assert metrics["ate"] == pytest.approx(math.hypot(dx, dy), rel=1e-12)


def test_a_batch_without_a_recording_has_no_ate():
    batch = dataclasses.replace(hand_batch(), recording=None)
    metrics, _ = evaluate_plan(HandProblem(batch), np.zeros(3), runs=2, seed=0)
    assert math.isnan(metrics["ate"])


def test_a_true_wheel_noise_twice_the_filters_doubles_the_drift_and_breaks_the_nees():
    """evaluation.wheel_noise_scale (the consistency claims' negative control): the same noise
    draws, the wheel increments scaled; the filter keeps its own model.
    """
    from compose_helpers import compose_cfg

    from activeslam.experiments.app import build
    from activeslam.reporting.report import nees_band

    _, problem, _, _ = build(compose_cfg(["scenario.duration_s=20"]))
    theta = problem.init_mean
    nominal = problem.simulate(theta[None], None).final_true[0, :2]
    base, one = evaluate_plan(problem, theta, 200, (1, 2))
    double, two = evaluate_plan(problem, theta, 200, (1, 2), wheel_noise_scale=2.0)

    def drift(batch) -> float:
        return float(np.mean(np.linalg.norm(batch.final_true[:, :2] - nominal, axis=1)))

    assert drift(two) == pytest.approx(2 * drift(one), rel=0.05)
    lo, hi = nees_band(base["nees_dof"], 200)
    assert lo <= base["nees"] <= hi < double["nees"]  # consistent, then overconfident
    assert double["final_trace"] == pytest.approx(base["final_trace"], rel=1e-6)
