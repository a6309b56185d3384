"""The paper's qualitative results, at reduced budgets, over several seeds.

The presets themselves (``experiment=fig1_trace`` against ``fig1_no_trace``, ``fig11_obstacle``),
at ``profile=reduced`` (dt = 0.25: the same physics per second, tests/test_physics.py) with
small budgets. The thresholds are the claims of issue 8 (Fig. 1: at least 1.3x the landmark
sightings, a terminal trace at least 20% lower, a lower position RMSE; every robot within 0.5 m
of its target): the scenario layouts make them hold with margin (conf/scenario/*.yaml).

The two-robot claims (Figs. 2-3, 4-7, 8-10) are checked on what their layouts were built for:
Fig. 10's drop at the first mutual sighting, Figs. 4-7's longer mutual sight and tighter bounds
with the trace term (checked with PI^2 at its default budget, which finds the later split on
every seed tried; the presets' cross-entropy, at the same budget, mostly stays near the w = 0
plan), and Figs. 2-3's filter consistency over independent noise draws.
"""

import numpy as np
import pytest
from compose_helpers import compose_cfg
from scipy import stats

from activeslam.experiments.app import build, run
from activeslam.rollout.simulate import nees
from studies.paper.claims import SIGHTING_DROP, first_mutual_drop

#: the presets' default optimizer budget (cross-entropy, 100 samples, 30 iterations): a smaller
#: one often keeps the initial plan, the least-turning arc, which is the w_trace = 0 optimum
REDUCED = ["profile=reduced", "evaluation.runs=8", "output.figures=false"]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_trace_weight_buys_lower_trace_and_more_sightings_and_both_reach_target(tmp_path, seed):
    # 100 Monte Carlo runs (the evaluation is cheap): the RMSE of 8 runs scatters by ~18% per
    # seed, as much as the effect, and each seed now draws its own evaluation noise
    rows = {
        p: run(
            compose_cfg(
                [*REDUCED, f"experiment={p}", f"seed={seed}", "evaluation.runs=100"], fast=False
            ),
            tmp_path / p,
            verbose=False,
        )
        for p in ("fig1_no_trace", "fig1_trace")
    }
    without, with_trace = rows["fig1_no_trace"], rows["fig1_trace"]
    assert without["cfg.cost.w_trace"] == 0 < with_trace["cfg.cost.w_trace"]
    assert with_trace["final_trace"] <= 0.8 * without["final_trace"], rows
    assert with_trace["landmark_sightings"] >= 1.3 * without["landmark_sightings"], rows
    assert with_trace["final_position_rmse"] < without["final_position_rmse"], rows
    for row in rows.values():  # both reach the target (Monte Carlo mean terminal distance)
        assert row["final_goal_error"] < 0.5, row


@pytest.mark.parametrize("seed", [0, 1])
def test_no_evaluated_trajectory_enters_the_obstacle(tmp_path, seed):
    row = run(
        compose_cfg(
            [
                "experiment=fig11_obstacle",
                "profile=reduced",  # the preset's own optimizer budget: the start plan enters
                "evaluation.runs=20",  # the circle, so a short search does not get round it
                "output.figures=false",
                f"seed={seed}",
            ],
            fast=False,
        ),
        tmp_path,
        verbose=False,
    )
    # robot 2's start arc runs into the safety circle; the plans go around it
    assert row["min_obstacle_clearance"] > 0.0
    assert row["infeasible_fraction"] == 0.0
    assert np.isfinite(row["cost_total"])
    assert row["final_goal_error"] < 0.5, row  # and both robots reach their targets


@pytest.mark.parametrize("seed", [0, 1])
def test_no_landmarks_trace_term_keeps_the_robots_in_sight_longer(tmp_path, seed):
    """Figs. 4-7: the robots start side by side with parallel headings; the w_trace = 0 plans
    split after ~14 s, the trace plan later, and ends with clearly tighter bounds. PI^2 at its
    default budget (3000 rollouts); both plans reach their targets.
    """
    rows = {
        p: run(
            compose_cfg([*REDUCED, f"experiment={p}", "optimizer=pi2", f"seed={seed}"], fast=False),
            tmp_path / p,
            verbose=False,
        )
        for p in ("fig4_6_no_landmarks_no_trace", "fig5_7_no_landmarks_trace")
    }
    without, with_trace = rows["fig4_6_no_landmarks_no_trace"], rows["fig5_7_no_landmarks_trace"]
    # measured on seeds 0-3: +0.12 to +0.18 and 32-45% lower (noise-free plans)
    assert (
        with_trace["mutual_visibility_fraction"] >= without["mutual_visibility_fraction"] + 0.05
    ), rows
    assert with_trace["final_trace"] <= 0.85 * without["final_trace"], rows
    for row in rows.values():
        assert row["final_goal_error"] < 0.5, row


@pytest.mark.parametrize("seed", [0, 1])
def test_first_mutual_sighting_sharply_cuts_the_blind_robots_bound(tmp_path, seed):
    """Fig. 10: robot 1 sees landmarks first, robot 2 none before the robots first see each
    other; that sighting removes at least half of robot 2's position variance. The preset as
    the study runs it (cross-entropy), at a small budget.
    """
    out = tmp_path / "run"
    row = run(
        compose_cfg(
            [
                *REDUCED,
                "experiment=fig9_10_landmarks_trace",
                "optimizer.max_iterations=20",
                f"seed={seed}",
            ],
            fast=False,
        ),
        out,
        verbose=False,
    )
    art = dict(np.load(out / "trajectory.npz"))
    got = first_mutual_drop(art)
    assert got is not None, "no landmark-blind robot at the first mutual sighting"
    assert got["robot"] == [1], got  # robot 2 (index 1) is the blind one
    assert got["drop"] >= SIGHTING_DROP, got
    assert row["final_goal_error"] < 0.5, row


def test_meeting_robots_filter_is_consistent_over_independent_runs():
    """Figs. 2-3: the mean terminal NEES (18 states: two robots and six landmarks) over 500
    independent noisy executions of the fig2_meet plan lies in its chi2 band. (The study's
    seeds share one evaluation noise seed, so its pooled band counts 20 draws;
    studies/paper/claims.py.) A 99.9% band, so a consistent filter fails it on 0.1% of noise
    seeds (4000 runs measured: mean 17.93 +- 0.10, variance 36.8 against chi2's 36), while the
    9% excess the study's pooled mean showed (19.6, one sigma of a 500-run mean is 0.27) is far
    outside.
    """
    _, problem, _, _ = build(compose_cfg(["experiment=fig2_meet", "profile=reduced"], fast=False))
    runs, system = 500, problem.scenario.system
    batch = problem.simulate(
        np.repeat(problem.init_mean[None], runs, axis=0), np.random.default_rng(12345)
    )
    mean = float(np.mean(nees(system, batch.final_true, batch.final_belief)))
    lo, hi = stats.chi2.ppf([0.0005, 0.9995], runs * system.n) / runs
    assert system.n == 18
    assert lo <= mean <= hi, (mean, lo, hi)
