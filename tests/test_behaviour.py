"""The paper's qualitative results, at reduced budgets, over several seeds.

The presets themselves (``experiment=fig1_trace`` against ``fig1_no_trace``, ``fig11_obstacle``),
at ``profile=reduced`` (dt = 0.25: the same physics per second, tests/test_physics.py) with
small budgets. The thresholds are the claims of issue 8 (Fig. 1: at least 1.3x the landmark
sightings, a terminal trace at least 20% lower, a lower position RMSE; every robot within 0.5 m
of its target): the scenario layouts make them hold with margin (conf/scenario/*.yaml).
"""

import numpy as np
import pytest
from compose_helpers import compose_cfg

from activeslam.app import run

#: the presets' default optimizer budget (cross-entropy, 100 samples, 30 iterations): a smaller
#: one often keeps the initial plan, the least-turning arc, which is the w_trace = 0 optimum
REDUCED = ["profile=reduced", "evaluation.runs=8", "output.figures=false"]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_trace_weight_buys_lower_trace_and_more_sightings_and_both_reach_target(tmp_path, seed):
    rows = {p: run(compose_cfg([*REDUCED, f"experiment={p}", f"seed={seed}"], fast=False),
                   tmp_path / p, verbose=False) for p in ("fig1_no_trace", "fig1_trace")}
    without, with_trace = rows["fig1_no_trace"], rows["fig1_trace"]
    assert without["cfg.cost.w_trace"] == 0 < with_trace["cfg.cost.w_trace"]
    assert with_trace["final_trace"] <= 0.8 * without["final_trace"], rows
    assert with_trace["landmark_sightings"] >= 1.3 * without["landmark_sightings"], rows
    assert with_trace["final_position_rmse"] < without["final_position_rmse"], rows
    for row in rows.values():  # both reach the target (Monte Carlo mean terminal distance)
        assert row["final_goal_error"] < 0.5, row


@pytest.mark.parametrize("seed", [0, 1])
def test_no_evaluated_trajectory_enters_the_obstacle(tmp_path, seed):
    row = run(compose_cfg(["experiment=fig11_obstacle", "profile=reduced",
                           "optimizer.population=40", "optimizer.max_iterations=10",
                           "evaluation.runs=20", "output.figures=false", f"seed={seed}"],
                          fast=False),
              tmp_path, verbose=False)
    # the straight start-target lines cross the safety circle; the plans go around it
    assert row["min_obstacle_clearance"] > 0.0
    assert row["infeasible_fraction"] == 0.0
    assert np.isfinite(row["cost_total"])
    assert row["final_goal_error"] < 0.5, row  # and both robots reach their targets
