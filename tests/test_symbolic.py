"""The CasADi form of the planning problem (activeslam/planning/symbolic.py) vs the numpy model.

With the smoothing made sharp the symbolic belief rollout must reproduce the numpy one (final
covariance, cost terms, clearances) for plans that keep every landmark and robot away from the
sensing boundary and every step away from a segment boundary; with the default smoothing its
gradient must match finite differences. Reduced horizons (dt = 0.25, 200 steps) keep it fast.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from compose_helpers import compose_cfg

from activeslam.experiments.app import build
from activeslam.planning.costs import InformationGain
from activeslam.planning.symbolic import SymbolicCore

#: the sigmoids saturate (exactly 0 or 1 in floating point) beyond |z| ~ 40
SHARP = 1e5  # 1/m: exact beyond 0.4 mm from the sensing boundary


def problem_for(scenario: str, cost: str = "terminal_trace", extra=()):
    return build(compose_cfg([f"scenario={scenario}", f"cost={cost}", *extra]))[1]


def plan(problem, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    theta = problem.init_mean + problem.init_std * rng.standard_normal(problem.dim)
    return np.clip(theta, problem.lower, problem.upper)


def boundary_margins(problem, theta):
    """(min |d - sensing_range| over sightings at the sensing steps, min |t_k - segment end|)."""
    sc, system = problem.scenario, problem.scenario.system
    rec = problem.simulate(theta[None], None, record=True).recording
    sensing = system.sensing_steps(sc.horizon_steps)
    poses = rec.true_poses[0, 1:][sensing]  # (sensing steps, R, 3): where sightings are taken
    targets = np.concatenate(
        [
            poses[..., :2],
            np.broadcast_to(system.landmarks, (poses.shape[0],) + system.landmarks.shape),
        ],
        axis=1,
    )
    obs, tgt = system.pairs[:, 0], system.pairs[:, 1]
    d = np.linalg.norm(targets[:, tgt] - poses[:, obs, :2], axis=-1)
    durations, _ = problem.controls_map.split(theta[None])
    ends = np.cumsum(durations[0], axis=-1)[:, :-1]  # (R, S-1)
    t = np.arange(sc.horizon_steps + 1) * sc.dt  # the t_k (a step's mean acceleration)
    return np.abs(d - system.sensing_range).min(), np.abs(t[:, None, None] - ends).min(), rec


#: (scenario, cost, seed of a plan that sees landmarks / robots and keeps every sighting
#: >= 5 mm off the sensing boundary and every t_k >= 5 ms off a segment end; there the sharp
#: sigmoids are saturated, SHARP * 5e-3 * min V > 40, so the two models must agree exactly)
CASES = [
    ("single_robot", "terminal_trace", 0),
    ("single_robot", "information_gain", 0),
    ("two_robot_obstacle", "terminal_trace", 15),
    ("two_robot_no_landmarks", "information_gain", 20),
]


@pytest.mark.parametrize("scenario,cost,seed", CASES)
def test_sharp_symbolic_model_equals_numpy_model(scenario, cost, seed):
    problem = problem_for(scenario, cost)
    theta = plan(problem, seed)
    range_margin, time_margin, rec = boundary_margins(problem, theta)
    assert range_margin > 5e-3 and time_margin > 5e-3  # a plan the comparison is meant for
    assert rec.visible[0].sum() >= 20  # with sightings: the updates are compared too
    sym = problem.symbolic(SHARP)
    got = sym.terms(theta)
    batch = problem.simulate(theta[None], None)
    want = problem.evaluate(theta[None])
    np.testing.assert_allclose(got["cov"], batch.final_belief.cov[0], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(
        got["poses"].ravel(), batch.final_true[0, : 3 * problem.scenario.n_robots], atol=1e-9
    )
    for term in ("goal", "uncertainty", "control"):
        assert got[term] == pytest.approx(want.terms[term][0], rel=1e-9, abs=1e-9), term
    if np.isfinite(want.total[0]):  # an obstacle-entering plan is +inf in numpy, not here
        assert got["total"] == pytest.approx(want.total[0], rel=1e-9)
    assert got["information_gain"] == pytest.approx(batch.information_gain[0], rel=1e-9)
    assert float(sym.cost_function(theta)) == pytest.approx(got["total"], rel=1e-12)
    assert isinstance(problem.cost, InformationGain) == (cost == "information_gain")


def test_sharp_smoothstep_sensing_equals_numpy_model_too():
    scenario, cost, seed = CASES[0]
    problem = problem_for(scenario, cost)
    theta = plan(problem, seed)
    got = problem.symbolic(SHARP, sensing="smoothstep").terms(theta)
    want = problem.simulate(theta[None], None).final_belief.cov[0]
    np.testing.assert_allclose(got["cov"], want, rtol=1e-9, atol=1e-15)
    with pytest.raises(ValueError, match="sensing"):
        problem.symbolic(sensing="step")


@pytest.mark.parametrize("backend", ["auto", "numpy"])
def test_clearance_constraints_match_the_numpy_trajectory(backend):
    problem = problem_for("two_robot_obstacle", extra=[f"backend={backend}"])
    theta = plan(problem, 4)
    sym = problem.symbolic(SHARP)
    sc = problem.scenario
    rec = problem.simulate(theta[None], None, record=True).recording
    xy = rec.true_poses[0, 1:, :, :2]  # steps 1..N
    (obs,) = sc.obstacle_list
    want = ((xy - obs.center) ** 2).sum(-1)  # (N, R)
    g = np.asarray(sym.constraint_function(theta), float).ravel()
    np.testing.assert_allclose(g, want.T.ravel(), rtol=1e-10)  # robot-major, then step
    np.testing.assert_allclose(sym.lbg, (obs.radius + sc.safety_margin) ** 2)
    assert np.all(np.isinf(sym.ubg))
    items = sym.constraints(ca.DM(theta))
    assert len(items) == sc.n_robots
    for r, (expr, lo, hi) in enumerate(items):
        np.testing.assert_allclose(np.asarray(expr, float).ravel(), want[:, r], rtol=1e-10)
        assert lo == pytest.approx((obs.radius + sc.safety_margin) ** 2) and hi == np.inf
    # the clearance of the same plan from the recorded true poses: the symbolic constraints
    # cover steps 1..N, the numpy rollout's min_clearance t_0..N (the start lies outside the
    # circle by design); both equal the distance computed here, step by step
    all_xy = rec.true_poses[0, :, :, :2]  # (N+1, R, 2), t_0 included
    clearance = np.sqrt(((all_xy - obs.center) ** 2).sum(-1)) - obs.radius  # (N+1, R)
    assert np.sqrt(g.min()) - obs.radius == pytest.approx(clearance[1:].min(), abs=1e-12)
    batch = problem.simulate(theta[None], None)
    assert batch.min_clearance[0] == pytest.approx(clearance.min(), abs=1e-12)
    assert clearance[0].min() > 0  # the start is outside the circle


def test_constraint_stride_subsamples_steps_and_keeps_the_last():
    problem = problem_for("two_robot_obstacle")
    sym = problem.symbolic(constraint_stride=60)
    steps = sym.core.constraint_steps
    assert steps[0] == 60 and steps[-1] == problem.scenario.horizon_steps
    assert sym.lbg.size == problem.scenario.n_robots * steps.size


def test_gradient_matches_finite_differences_at_default_smoothing():
    problem = problem_for("single_robot")
    sym = problem.symbolic()
    theta = plan(problem, 5)
    f, grad = sym.cost_gradient_function(theta)
    grad = np.asarray(grad, float).ravel()
    assert float(f) == pytest.approx(float(sym.cost_function(theta)), rel=1e-12)
    step = 1e-6 * np.maximum(1.0, np.abs(theta))
    for i in range(problem.dim):
        e = np.zeros(problem.dim)
        e[i] = step[i]
        fd = (float(sym.cost_function(theta + e)) - float(sym.cost_function(theta - e))) / (
            2 * step[i]
        )
        assert grad[i] == pytest.approx(fd, rel=1e-4, abs=1e-6 * np.abs(grad).max()), i
    # durations matter through the smoothed segment boundaries (nonzero gradient)
    assert np.all(grad[problem.controls_map.duration_mask()] != 0)


def test_smoothed_covariance_is_symmetric_positive_definite():
    problem = problem_for("two_robot_obstacle")
    cov = problem.symbolic(3.0).terms(plan(problem, 6))["cov"]
    np.testing.assert_array_equal(cov, cov.T)
    assert np.linalg.eigvalsh(cov).min() > 0


def test_cost_accepts_mx_sx_and_numbers_and_core_is_shared():
    # a very short horizon: an SX theta inlines every step into one scalar graph
    problem = problem_for("single_robot", extra=["scenario.duration_s=5"])  # 20 steps
    sym = problem.symbolic()
    theta = plan(problem, 7)
    mx, sx = ca.MX.sym("theta", problem.dim), ca.SX.sym("theta", problem.dim)
    values = [float(ca.Function("f", [x], [sym.cost(x)])(theta)) for x in (mx, sx)]
    values.append(float(sym.cost(theta)))
    assert values == pytest.approx([values[2]] * 3, rel=1e-12)
    assert problem.symbolic(20.0).core is sym.core  # one build per problem


def test_unsupported_cost_is_refused():
    problem = problem_for("single_robot")

    class Other:
        goal_weight = control_weight = 1.0

    with pytest.raises(ValueError, match="^cost: .*symbolic form of Other"):
        SymbolicCore(problem.scenario, Other())


@pytest.mark.parametrize("estimator", ["ukf", "plugin"])
def test_gradient_planners_refuse_an_estimator_without_a_symbolic_model(estimator):
    """The symbolic rollout models exactly the EKF and the Joseph EKF: the UKF, or a subclass
    that may change the maths, is refused naming the estimator -- never planned with the EKF.
    """
    from activeslam.estimators.ekf import JosephEKF

    if estimator == "ukf":
        problem = problem_for("single_robot", extra=["estimator=ukf"])
    else:

        class Inflated(JosephEKF):
            pass

        problem = problem_for("single_robot")
        problem.estimator = Inflated()
    name = type(problem.estimator).__name__
    with pytest.raises(ValueError, match=rf"^estimator: .*{name}"):
        problem.symbolic()
    for ok in ("ekf", "joseph_ekf"):
        assert problem_for("single_robot", extra=[f"estimator={ok}"]).symbolic().dim > 0
