"""The CasADi/IPOPT gradient baseline on the planning problem (reduced horizons).

The shared optimizer conformance suite covers the test functions; here: the planning problem's
symbolic form end to end -- improvement over the start mean, strict rollout accounting (symbolic
work charged to ``problem.rollouts``), obstacle constraints giving a feasible plan, budgets,
seeded restarts, continuation stages and the result's info and history.
"""

from __future__ import annotations

import fake_clock
import numpy as np
import pytest
from compose_helpers import compose_cfg

from activeslam.experiments.app import build
from activeslam.experiments.registry import make
from activeslam.optimizers.base import HISTORY_COLUMNS
from activeslam.optimizers.casadi_opt import EXTRA_COLUMNS, CasadiGradient
from activeslam.optimizers.casadi_tools import GRADIENT_COST
from activeslam.optimizers.runner import minimize
from activeslam.reporting.compare import best_so_far

REDUCED = ["scenario.dt=0.25"]  # the horizon in seconds stays; horizon_steps derived


def casadi(**overrides) -> CasadiGradient:
    """``conf/optimizer/casadi.yaml`` with the test's overrides."""
    return make("optimizer", "casadi", **overrides)


def problem_for(scenario: str = "single_robot", extra=()):
    return build(compose_cfg([f"scenario={scenario}", *REDUCED, *extra]))[1]


def test_improves_on_the_start_mean_and_charges_every_evaluation():
    # single_robot starts on its least-turning arc, the w = 0 optimum; without the initial turn
    # rate the start mean misses the target by metres, a start there is to improve on
    problem = problem_for(extra=["scenario.robots.0.initial_omega=0"])
    start = float(problem.evaluate(problem.init_mean[None]).total[0])
    problem.rollouts = 0
    opt = casadi(restarts=0, max_iter=15, max_iterations=None, max_rollouts=400)
    result = minimize(opt, problem, np.random.default_rng(0))
    assert result.cost < 0.5 * start
    assert result.cost == pytest.approx(float(problem.evaluate(result.theta[None]).total[0]))
    info = result.info
    charged = info["cost_evaluations"] + GRADIENT_COST * info["gradient_evaluations"]
    n_scored = result.rollouts - charged - 1  # 1: the start plan (scored by the runner)
    assert 1 <= n_scored <= opt.score_iterates
    # numeric evaluations: the start mean, the scored plans, and the check just above
    assert problem.rollouts == 1 + n_scored + 1
    assert result.rollouts <= 400
    assert set(HISTORY_COLUMNS) | set(EXTRA_COLUMNS) <= set(result.history.columns)
    # one row per IPOPT iteration, the scored plans folded into the last: the history ends at
    # the result, and a budget curve drawn from it is the recorded best at every row (issue
    # 18: casadi's curve was drawn flat at the start plan's cost)
    hist = result.history
    assert len(hist) == result.iterations == info["ipopt_iterations"]
    assert hist["best"].iloc[-1] == result.cost < hist["best"].iloc[0]
    assert hist["rollouts"].iloc[-1] == result.rollouts
    assert hist["rollouts"].is_monotonic_increasing
    rollouts, best = hist["rollouts"].to_numpy(float), hist["best"].to_numpy(float)
    np.testing.assert_array_equal(best_so_far(rollouts, best, rollouts), best)
    assert np.all(result.theta >= problem.lower) and np.all(result.theta <= problem.upper)


def test_rollout_budget_is_never_exceeded():
    problem = problem_for()
    opt = casadi(restarts=3, max_iterations=None, max_rollouts=60)
    result = minimize(opt, problem, np.random.default_rng(1))
    assert problem.rollouts <= result.rollouts <= 60  # symbolic work charged on top
    assert result.status == "max_rollouts"
    assert np.isfinite(result.cost)


#: two_robot_obstacle with both robots heading straight at their targets and not turning (its
#: YAML starts them on their least-turning arcs, which pass outside the circle): the initial
#: mean then runs both robots through the safety circle
STRAIGHT_AT_OBSTACLE = [
    "scenario.robots.0.start=[3.0,0.0,2.1025]",
    "scenario.robots.0.initial_omega=0",
    "scenario.robots.1.start=[-1.0,0.0,1.7628]",
    "scenario.robots.1.initial_omega=0",
]


def test_obstacle_constraints_give_a_feasible_plan():
    problem = problem_for("two_robot_obstacle", STRAIGHT_AT_OBSTACLE)
    start = problem.evaluate(problem.init_mean[None])
    assert not start.feasible[0]  # the straight plans cross the safety circle
    opt = casadi(restarts=0, max_iter=10, max_iterations=None, max_rollouts=600, score_iterates=3)
    result = minimize(opt, problem, np.random.default_rng(0))
    assert np.isfinite(result.cost)
    assert problem.evaluate(result.theta[None]).feasible[0]
    assert result.history["max_violation"].iloc[-1] == 0.0
    assert result.history["constraint_fraction"].iloc[0] < 1.0  # it started infeasible


def test_seeded_restarts_are_reproducible_and_drawn_from_the_initial_distribution():
    problem = problem_for()
    opt = casadi(
        restarts=2,
        max_iter=3,
        stall_tol=0.0,
        max_iterations=None,
        max_rollouts=400,
        score_iterates=2,
    )
    a = minimize(opt, problem, np.random.default_rng(3))
    b = minimize(opt, problem, np.random.default_rng(3))
    np.testing.assert_array_equal(a.theta, b.theta)
    assert a.cost == b.cost and a.info == {**b.info, "symbolic_build_s": a.info["symbolic_build_s"]}
    assert a.info["starts_solved"] == 3
    assert set(a.history["start"]) == {0, 1, 2}


def test_sharpness_continuation_runs_every_stage_per_start():
    problem = problem_for()
    opt = casadi(
        restarts=0, sharpness=[3.0, 30.0], max_iter=4, max_iterations=None, max_rollouts=400
    )
    result = minimize(opt, problem, np.random.default_rng(0))
    assert list(result.history.groupby("stage")["sharpness"].first()) == [3.0, 30.0]
    assert result.info["sharpness"] == "3;30"
    assert len(result.info["ipopt_status"].split(";")) == 2


def test_wall_time_and_iteration_budgets_stop_it(monkeypatch):
    problem = problem_for()
    result = minimize(casadi(restarts=5, max_iterations=7), problem, np.random.default_rng(0))
    assert result.iterations == 7 and result.status == "max_iterations"
    # a fake clock that moves 10 ms at each reading (the budget's, the IPOPT callbacks' pace):
    # deterministic, whatever the machine's load
    clock = fake_clock.install(monkeypatch, per_read=0.01)
    result = minimize(
        casadi(restarts=5, max_iterations=None, max_wall_time_s=1.0),
        problem,
        np.random.default_rng(0),
    )
    assert result.status == "max_wall_time"
    assert result.iterations >= 1 and clock.reads > 0
    # stopped before the limit (it watches its pace), give or take the runner's closing
    # readings of the clock (10 ms each here); an iteration takes far more readings
    assert result.wall_time_s <= 1.0 + 3 * 0.01
    assert result.info["starts_solved"] < 6  # the clock, not the 1 + 5 starts, ended it


@pytest.mark.parametrize(
    "bad", [{"restarts": -1}, {"sharpness": []}, {"sharpness": 0.0}, {"ipopt_options": "adaptive"}]
)
def test_invalid_settings_name_the_key(bad):
    with pytest.raises(ValueError, match="optimizer"):
        casadi(**bad)
