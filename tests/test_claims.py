"""The paper's claims against deliberately broken models (issue 8, item 5).

``tests/test_behaviour.py`` checks that the presets show the paper's behaviour; these tests check
that the same measurements *fail* when the model is broken in the ways that would make a claims
table lie: the trace term ignored, robot-robot sightings dropped. (Noise per step instead of per
second is the negative control of ``tests/test_physics.py``.) Each runs at the reduced profile
with a small budget, on seeds the other tests do not use.
"""

import numpy as np
import pytest
from compose_helpers import compose_cfg

from activeslam.experiments.app import build, run
from studies.paper.claims import SIGHTING_DROP, first_mutual_drop

REDUCED = ["profile=reduced", "evaluation.runs=8", "output.figures=false"]


def fig1_claim(without: dict, with_trace: dict) -> bool:
    """Fig. 1 as the claims report states it: >= 1.3x the landmark sightings, a final trace at
    least 20% lower, a lower position RMSE, and both plans at their target (< 0.5 m).
    """
    return bool(
        with_trace["landmark_sightings"] >= 1.3 * without["landmark_sightings"]
        and with_trace["final_trace"] <= 0.8 * without["final_trace"]
        and with_trace["final_position_rmse"] < without["final_position_rmse"]
        and max(without["final_goal_error"], with_trace["final_goal_error"]) < 0.5
    )


@pytest.mark.parametrize("seed", [11])
def test_fig1_claim_fails_when_the_trace_term_is_ignored(tmp_path, seed):
    """The fig1_trace preset with its trace weight zeroed is the w = 0 problem again: the same
    measurement that holds for the real preset (tests/test_behaviour.py) must not hold.
    """

    def row(preset, *extra):
        cfg = compose_cfg([*REDUCED, f"experiment={preset}", f"seed={seed}", *extra], fast=False)
        return run(cfg, tmp_path / f"{preset}{len(extra)}", verbose=False)

    without = row("fig1_no_trace")
    assert fig1_claim(without, row("fig1_trace"))
    broken = row("fig1_trace", "cost.w_trace=0")
    assert not fig1_claim(without, broken)


def _nominal_record(experiment: str, *extra):
    scenario, problem, _, _ = build(
        compose_cfg([f"experiment={experiment}", "profile=reduced", *extra], fast=False)
    )
    rec = problem.simulate(problem.init_mean[None], None, record=True).recording
    return {
        "nominal_visible": rec.visible[0],
        "pairs": scenario.system.pairs,
        "nominal_pose_var": rec.pose_var[0],
    }


def test_fig10_drop_needs_the_robot_sightings():
    """Fig. 10: two_robot_meet's robots see no landmark before they first see each other (their
    arcs pass the landmark line later); that sighting must cut a blind robot's position variance
    by at least the claim's threshold. With robot-robot sightings dropped from the model
    (``scenario.robot_sensing=false``) there is no such sighting, so the claim cannot hold.
    """
    drop = first_mutual_drop(_nominal_record("fig2_meet"))
    assert drop is not None and drop["drop"] >= SIGHTING_DROP, drop
    assert first_mutual_drop(_nominal_record("fig2_meet", "scenario.robot_sensing=false")) is None
    assert (
        first_mutual_drop(
            _nominal_record("fig2_meet", "scenario.robot_sensing=false"), require_blind=False
        )
        is None
    )


def test_mutual_sightings_shrink_the_final_bounds():
    """What Figs. 4-7 rest on: without landmarks, the robots' only information is each other.
    The same plan with robot-robot sightings dropped ends with a looser terminal covariance.
    """
    traces = []
    for extra in ([], ["scenario.robot_sensing=false"]):
        _, problem, _, _ = build(
            compose_cfg(
                ["experiment=fig5_7_no_landmarks_trace", "profile=reduced", *extra], fast=False
            )
        )
        batch = problem.simulate(problem.init_mean[None], None)
        traces.append(float(np.trace(batch.final_belief.cov[0])))
    with_sightings, without = traces
    assert with_sightings < without
