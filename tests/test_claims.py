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
from studies.paper import claims as C
from studies.paper.claims import (
    GOAL_TOLERANCE,
    SIGHTING_DROP,
    SIGHTINGS_FACTOR,
    TRACE_REDUCTION,
    first_mutual_drop,
)

REDUCED = ["profile=reduced", "evaluation.runs=8", "output.figures=false"]


def fig1_claim(without: dict, with_trace: dict) -> bool:
    """Fig. 1 as the claims report states it: >= 1.3x the landmark sightings, a final trace at
    least 20% lower, a lower position RMSE, and both plans at their target (< 0.5 m).
    """
    return bool(
        with_trace["landmark_sightings"] >= SIGHTINGS_FACTOR * without["landmark_sightings"]
        and with_trace["final_trace"] <= (1 - TRACE_REDUCTION) * without["final_trace"]
        and with_trace["final_position_rmse"] < without["final_position_rmse"]
        and max(without["final_goal_error"], with_trace["final_goal_error"]) < GOAL_TOLERANCE
    )


@pytest.mark.parametrize("seed", [11])
def test_fig1_claim_fails_when_the_trace_term_is_ignored(tmp_path, seed):
    """The fig1_trace preset with its trace weight zeroed is the w = 0 problem again: the same
    measurement that holds for the real preset (tests/test_behaviour.py) must not hold.

    The zeroed preset composes to exactly ``fig1_no_trace`` (checked), so comparing it with
    ``fig1_no_trace`` at the same seed would compare a row with itself (the claim's strict
    inequalities fail on any such pair). The broken run is therefore the w = 0 problem at
    another seed (another search, other evaluation noise): the claim's margins must not be met
    by the w = 0 plan's scatter from seed to seed, in either direction.
    """

    def overrides(preset, run_seed, *extra):
        return [*REDUCED, f"experiment={preset}", f"seed={run_seed}", *extra]

    def row(preset, run_seed, *extra):
        cfg = compose_cfg(overrides(preset, run_seed, *extra), fast=False)
        return run(cfg, tmp_path / f"{preset}{run_seed}{len(extra)}", verbose=False)

    zeroed = compose_cfg(overrides("fig1_trace", seed, "cost.w_trace=0"), fast=False)
    assert zeroed == compose_cfg(overrides("fig1_no_trace", seed), fast=False)

    without = row("fig1_no_trace", seed)
    assert fig1_claim(without, row("fig1_trace", seed))
    broken = row("fig1_trace", seed + 1, "cost.w_trace=0")
    assert broken["cost_total"] != without["cost_total"]  # a different run, not a copy
    assert not fig1_claim(without, broken)
    assert not fig1_claim(broken, without)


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
    real = _nominal_record("fig2_meet")
    drop = first_mutual_drop(real)
    assert drop is not None and drop["drop"] >= SIGHTING_DROP, drop
    broken = _nominal_record("fig2_meet", "scenario.robot_sensing=false")
    # without robot sensing the model has no robot-robot pair at all (so the claim's function
    # finds no sighting by construction: that alone says nothing about the variances)
    R = real["nominal_pose_var"].shape[1]
    assert not (np.asarray(broken["pairs"]).reshape(-1, 2)[:, 1] < R).any()
    assert first_mutual_drop(broken) is None
    assert first_mutual_drop(broken, require_blind=False) is None
    # the measurement itself, on the same plan: the two models agree up to the step before
    # the first robot-robot sighting; at that step the real model's blind robots lose at least
    # SIGHTING_DROP of their position variance, the broken model's gain (prediction only)
    k = drop["step"]
    var_real = real["nominal_pose_var"][..., :2].sum(-1)  # (N+1, R): var_x + var_y
    var_broken = broken["nominal_pose_var"][..., :2].sum(-1)
    np.testing.assert_allclose(var_broken[:k], var_real[:k], rtol=1e-9)
    for r in drop["robot"]:
        assert 1 - var_real[k, r] / var_real[k - 1, r] >= SIGHTING_DROP
        assert var_broken[k, r] >= var_broken[k - 1, r]  # no information: it only grows


def test_mutual_sightings_shrink_the_final_bounds():
    """What Figs. 4-7 rest on: without landmarks, the robots' only information is each other.
    The same plan with robot-robot sightings dropped ends with a looser terminal covariance.

    Extra Kalman updates at the same linearisation points can only lower the trace, so the
    bare ``with < without`` holds for any update at all; the claim is about how much: measured,
    the sightings leave 0.42 of the trace and of each robot's position variance (0.039 against
    0.092). Checked: at most 0.6 of each, the sightings taken, no landmark seen by either.
    """
    batches = []
    for extra in ([], ["scenario.robot_sensing=false"]):
        scenario, problem, _, _ = build(
            compose_cfg(
                ["experiment=fig5_7_no_landmarks_trace", "profile=reduced", *extra], fast=False
            )
        )
        batches.append(problem.simulate(problem.init_mean[None], None))
    with_sightings, without = batches
    assert with_sightings.landmark_sightings[0] == without.landmark_sightings[0] == 0
    assert with_sightings.robot_sightings[0] > 0 and without.robot_sightings[0] == 0
    cov_with, cov_without = with_sightings.final_belief.cov[0], without.final_belief.cov[0]
    assert np.trace(cov_with) <= 0.6 * np.trace(cov_without)
    for r in range(scenario.n_robots):
        position = [3 * r, 3 * r + 1]
        var_with = np.trace(cov_with[np.ix_(position, position)])
        var_without = np.trace(cov_without[np.ix_(position, position)])
        assert var_with <= 0.6 * var_without, r


def _fig10_runs(blind_after=1.0, seeing_after=0.44, late_blind=0.9, runs=3):
    """Two robots, one landmark (pair targets >= 2 are landmarks): robot 0 sees the landmark
    at steps 1-2, the robots see each other at step 3, robot 0 sees the landmark again at 4.
    Position variances P (var_x = var_y = P / 2) per step and robot.
    """
    pairs = np.array([[0, 1], [1, 0], [0, 2], [1, 2]])
    vis = np.zeros((6, 4), bool)
    vis[[1, 2], 2] = True
    vis[3, [0, 1]] = True
    vis[4, 2] = True
    P = np.array(
        [
            [1.0, 0.5, 0.45, seeing_after, 0.9 * seeing_after, seeing_after],
            [4.0, 4.1, 4.2, blind_after, late_blind, 0.95],
        ]
    ).T
    var = np.repeat((P / 2)[..., None], 3, axis=-1)
    var[..., 2] = 0.01
    return {"visible": np.stack([vis] * runs), "pose_var": np.stack([var] * runs), "pairs": pairs}


def test_fig10_per_robot_reads_each_robots_drop_at_contact_and_after():
    runs = _fig10_runs()
    got = C.robot_drops(runs["visible"][0], runs["pairs"], runs["pose_var"][0])
    assert (got["step"], got["blind"], got["seeing"], got["late"]) == (3, 1, 0, 4)
    assert got["blind_drop"] == pytest.approx(1 - 1.0 / 4.2)
    assert got["seeing_drop"] == pytest.approx(1 - 0.44 / 0.45)
    assert got["late_drops"] == pytest.approx((1 - 0.9 / 1.0, 0.1))
    assert got["seeing_gap"] == 1  # robot 0 saw the landmark at step 2, the contact is at 3
    claims = C.fig10_per_robot("fig8_10", "p", {s: _fig10_runs() for s in range(3)})
    assert [c.holds for c in claims] == [True, True, True]


@pytest.mark.parametrize(
    "kwargs, broken",
    [
        ({"blind_after": 3.0}, 0),  # the blind robot loses 29%: not a sharp drop
        ({"seeing_after": 0.3}, 1),  # the seeing robot loses 33%: drastically reduced
        ({"late_blind": 1.0}, 2),  # the late landmark does not reduce the blind robot
    ],
)
def test_each_fig10_per_robot_claim_fails_when_violated(kwargs, broken):
    runs = {0: _fig10_runs(), 1: _fig10_runs(), 2: _fig10_runs(**kwargs)}  # one bad seed
    holds = [c.holds for c in C.fig10_per_robot("fig8_10", "p", runs)]
    assert holds[broken] is False
    assert all(h for i, h in enumerate(holds) if i != broken)


def test_fig10_per_robot_is_undetermined_on_one_seed_and_skips_unclear_roles():
    assert [c.holds for c in C.fig10_per_robot("x", "p", {0: _fig10_runs()})] == [None] * 3
    both_blind = _fig10_runs()
    both_blind["visible"][:, [1, 2], 2] = False  # nobody saw a landmark before the contact
    claims = C.fig10_per_robot("x", "p", {0: both_blind, 1: both_blind})
    assert all(c.n == 0 and c.holds is None for c in claims)
    assert "6 executions without one blind and one seeing robot" in claims[0].detail


def _executions(outside: float, seed: int = 0, M: int = 10, N: int = 100):
    """Two robots whose pose errors are exactly 2 sigma, except a share ``outside`` of the steps
    of robot 2's heading at 4 sigma (wrapped: sigma small).
    """
    rng = np.random.default_rng(seed)
    var = np.full((M, N + 1, 2, 3), 0.01)
    sign = np.where(rng.random((M, N + 1, 2, 3)) < 0.5, -1.0, 1.0)
    err = 2.0 * 0.1 * sign
    bad = rng.random((M, N + 1)) < outside
    err[..., 1, 2] = np.where(bad, 4.0 * 0.1 * sign[..., 1, 2], err[..., 1, 2])
    est = rng.standard_normal((M, N + 1, 2, 3))
    return {"true_poses": est + err, "est_poses": est, "pose_var": var}


def test_inside_three_sigma_counts_each_robot_state():
    share = C.inside_three_sigma(**_executions(outside=0.1))
    assert share.shape == (2, 3)
    assert np.all(share[0] == 1.0) and np.all(share[1, :2] == 1.0)
    assert share[1, 2] == pytest.approx(0.9, abs=0.02)


def test_consistency_through_the_trajectory_fails_when_one_seed_leaves_the_bounds():
    good = {s: _executions(outside=0.0, seed=s) for s in range(3)}
    assert C.consistent_through_trajectory("fig2_3", "p", good).holds is True
    bad = {**good, 3: _executions(outside=0.05, seed=3)}  # 95% inside: below 99%
    claim = C.consistent_through_trajectory("fig2_3", "p", bad)
    assert claim.holds is False and "robot 2 heading" in claim.detail
    assert C.consistent_through_trajectory("fig2_3", "p", {}).holds is None


def test_drift_distance_is_the_mean_distance_of_the_shifted_gaussian():
    cov = np.stack([np.diag([0.04, 0.04]), np.diag([0.01, 0.09])])
    # on target: the mean of a Rayleigh(0.2) for robot 1; far off target: about the offset
    at = C.drift_distance(np.zeros((1, 2)), cov[:1])
    assert at == pytest.approx(0.2 * np.sqrt(np.pi / 2), rel=0.02)
    far = C.drift_distance(np.array([[10.0, 0.0], [0.0, -10.0]]), cov)
    assert far == pytest.approx(10.0, rel=0.01)


def _drift_seeds(plan=0.05, noise=0.2, ratio=1.0, n=5):
    return {
        s: {
            "plan": plan,
            "noise": noise,
            "predicted": 0.21,
            "measured": 0.21 * ratio * (1 + 0.01 * s),
        }
        for s in range(n)
    }


def test_the_goal_error_claims_fail_when_violated():
    ok = C.goal_error_explained("fig1", "p", _drift_seeds())
    assert [c.holds for c in ok] == [True, True]
    # the plan itself misses by more than the noise; the measured error is 1.5x the predicted
    assert C.goal_error_explained("fig1", "p", _drift_seeds(plan=0.3))[0].holds is False
    assert C.goal_error_explained("fig1", "p", _drift_seeds(ratio=1.5))[1].holds is False
    assert C.goal_error_explained("fig1", "p", _drift_seeds(ratio=0.5))[1].holds is False
    assert [c.holds for c in C.goal_error_explained("fig1", "p", {})] == [None, None]


def test_without_robot_measurements_the_contact_is_the_first_step_in_range():
    """The negative control of the Fig. 10 claims (scenario.robot_sensing = false): no pair
    targets a robot, so the contact is where the robots come within range, and a variance that
    does not drop there breaks the claims.
    """
    runs = _fig10_runs()
    landmark_only = runs["pairs"][2:]  # (0, 2), (1, 2): no robot-robot pair
    vis = runs["visible"][0][:, 2:]
    poses = np.zeros((6, 2, 3))
    poses[:, 1, 0] = [9.0, 8.0, 7.0, 2.0, 1.5, 1.0]  # robot 1 comes within 2.5 m at step 3
    assert C.first_contact(vis, landmark_only, 2) is None  # no range given: no contact
    k, involved, robot_pair = C.first_contact(vis, landmark_only, 2, poses, 2.5)
    assert (k, involved, robot_pair.any()) == (3, [0, 1], False)
    flat = runs["pose_var"][0].copy()
    flat[3:, 1] = flat[2, 1]  # no update at the contact: the blind robot's variance stays
    got = C.robot_drops(vis, landmark_only, flat, poses, 2.5)
    assert got["blind"] == 1 and got["blind_drop"] == pytest.approx(0.0)
    arm = {"visible": np.stack([vis] * 2), "pose_var": np.stack([flat] * 2)}
    arm |= {"pairs": landmark_only, "true_poses": np.stack([poses] * 2), "sensing_range": 2.5}
    claims = C.fig10_per_robot("fig8_10", "p", {0: arm, 1: arm})
    assert claims[0].holds is False  # the blind robot does not drop by half


def _gain_parts(reductions, trace_T, cost_tt, cost_ig, in_view=None):
    red = np.asarray(reductions, float)
    view = np.ones(red.size, int) if in_view is None else np.asarray(in_view)
    return {
        "growth": np.full(red.size, 1e-4),
        "reduction": red,
        "in_view": view,
        "sightings": (red < 0).astype(int) * view,
        "trace_T": trace_T,
        "cost_tt": cost_tt,
        "cost_ig": cost_ig,
    }


def _ig_pairs(ig_trace, ig_cost_of_ig, seeds=4):
    """The TT plan: many small reductions in a dense region; the IG plan: two large ones."""
    out = {}
    for s in range(seeds):
        tt = _gain_parts([-0.001] * 40, 0.05, 1.0, 1.2 + 0.01 * s, in_view=[3] * 40)
        ig = _gain_parts([-0.03, -0.02] + [0.0] * 38, ig_trace + 0.001 * s, 1.3, ig_cost_of_ig)
        out[s] = {"tt": tt, "ig": ig}
    return out


def test_the_information_gain_pathology_is_measured_and_fails_when_absent():
    claims = C.information_gain_pathology("costs", "p", _ig_pairs(ig_trace=0.08, ig_cost_of_ig=1.1))
    shown, prefers, reductions, top, dense = claims
    assert shown.holds is True and prefers.holds is True
    assert reductions.mean == pytest.approx(2 - 40) and reductions.kind == "reported"
    assert top.detail.startswith("IG plan 1, TT plan 0.125")
    assert dense.mean == pytest.approx(0.0 - 1.0)
    # an IG plan that ends with the lower trace: no pathology; one its objective scores worse
    # than the TT plan: a failed search, not the objective's preference
    assert C.information_gain_pathology("c", "p", _ig_pairs(0.03, 1.1))[0].holds is False
    failed = C.information_gain_pathology("c", "p", _ig_pairs(0.08, 1.5))[1]
    assert failed.holds is False and "failed" in failed.detail and "on 4 of 4" in failed.detail


def test_gain_parts_add_up_to_the_rollouts_information_gain_and_final_trace():
    from studies.paper.report import gain_parts

    _, problem, _, _ = build(compose_cfg(["scenario=two_robot_landmarks"]))
    theta = problem.init_mean
    parts = gain_parts(problem, theta)
    batch = problem.simulate(theta[None], None)
    assert parts["reduction"].sum() == pytest.approx(batch.information_gain[0], abs=1e-12)
    assert (parts["reduction"] <= 1e-15).all() and (parts["growth"] >= 0).all()
    trace_0 = np.trace(problem.scenario.prior_cov())
    total = trace_0 + parts["growth"].sum() + parts["reduction"].sum()
    assert total == pytest.approx(np.trace(batch.final_belief.cov[0]), rel=1e-12)
    assert parts["sightings"].sum() == batch.landmark_sightings[0]


def _pose_runs(scale: float, seed: int = 0, M: int = 40, N: int = 50):
    """Executions whose pose errors are drawn from the filter's own covariance times ``scale``."""
    rng = np.random.default_rng(seed)
    cov = np.array([[0.04, 0.01, 0.0], [0.01, 0.02, 0.0], [0.0, 0.0, 0.001]])
    pose_cov = np.broadcast_to(cov, (M, N + 1, 2, 3, 3)).copy()
    err = rng.multivariate_normal(np.zeros(3), cov, size=(M, N + 1, 2)) * np.sqrt(scale)
    est = rng.standard_normal((M, N + 1, 2, 3))
    return {"true_poses": est + err, "est_poses": est, "pose_cov": pose_cov}


def test_the_time_averaged_pose_nees_is_3_and_fails_for_an_overconfident_filter():
    nees = C.pose_nees(**_pose_runs(1.0))
    assert nees.shape == (40, 50, 2) and nees.mean() == pytest.approx(3.0, rel=0.05)
    ok = C.nees_through_trajectory("x", "p", {s: _pose_runs(1.0, s) for s in range(3)})
    assert ok.holds is True and ok.mean == pytest.approx(3.0, rel=0.1)
    off = {0: _pose_runs(1.0, 0), 1: _pose_runs(1.0, 1), 2: _pose_runs(1.6, 2)}
    assert C.nees_through_trajectory("x", "p", off).holds is False  # one seed 1.6x its NEES
    unrecorded = C.nees_through_trajectory("x", "p", {0: {**_pose_runs(1.0), "pose_cov": None}})
    assert unrecorded.holds is None and "no seed recorded" in unrecorded.detail
