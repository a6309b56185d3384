"""The paper's qualitative results, at reduced budgets, over several seeds.

single_robot (Fig. 1) with half the steps (dt = 0.1, 500 steps: the same 50 s and 15.5 m path),
40 samples, 15 iterations; two_robot_obstacle (Fig. 11) with dt = 0.25.
"""

import numpy as np
import pytest
from compose_helpers import compose_cfg

from activeslam.app import run

REDUCED = ["scenario.dt=0.1", "scenario.horizon_steps=500", "optimizer.population=40",
           "optimizer.rho=0.2", "optimizer.max_iterations=15", "evaluation.runs=8",
           "output.figures=false"]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_trace_weight_buys_lower_trace_and_more_sightings_and_both_reach_target(tmp_path, seed):
    rows = {w: run(compose_cfg([*REDUCED, f"seed={seed}", f"cost.w_trace={w}"], fast=False),
                   tmp_path / str(w), verbose=False) for w in (0.0, 1e5)}
    without, with_trace = rows[0.0], rows[1e5]
    assert with_trace["final_trace"] < without["final_trace"]
    assert with_trace["landmark_sightings"] > without["landmark_sightings"]
    for row in rows.values():  # both reach the target (Monte Carlo mean terminal distance)
        assert row["final_goal_error"] < 1.0, row


@pytest.mark.parametrize("seed", [0, 1])
def test_no_evaluated_trajectory_enters_the_obstacle(tmp_path, seed):
    row = run(compose_cfg(["scenario=two_robot_obstacle", "scenario.dt=0.25",
                           "scenario.horizon_steps=300", "optimizer.population=40",
                           "optimizer.max_iterations=10", "evaluation.runs=20",
                           "output.figures=false", f"seed={seed}"], fast=False),
              tmp_path, verbose=False)
    # the straight start-target lines cross the safety circle, so this is a real avoidance
    assert row["min_obstacle_clearance"] > 0.0
    assert row["infeasible_fraction"] == 0.0
    assert np.isfinite(row["cost_total"])
