"""The closed-loop study's statistics (studies/closed_loop/run.py) on a hand-made table: the
paired differences, and each claim holding or not at its threshold.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from studies.closed_loop import run as study


def _table(goal_closed: float = 0.5, trace_closed: float = 1.05, collision: float = 0.0):
    """Open loop (both references): goal error 1 + 0.1 s, trace 1 + 0.01 s on seeds s = 0..4;
    closed loop: those times ``goal_closed`` and ``trace_closed``; the same plan cost in open and
    closed loop; one optimizer, cem.
    """
    rows = []
    for preset in study.PRESETS:
        for seed in range(5):
            for mode in study.MODES:
                closed = mode == "closed_loop"
                goal, trace = 1.0 + 0.1 * seed, 1.0 + 0.01 * seed
                rows.append(
                    {
                        "preset": preset,
                        "optimizer": "cem",
                        "mode": mode,
                        "seed": seed,
                        "status": "ok",
                        "final_goal_error": goal * (goal_closed if closed else 1.0),
                        "final_trace": trace * (trace_closed if closed else 1.0),
                        "ate": 0.1,
                        "final_position_rmse": 0.1,
                        "min_obstacle_clearance": 0.2,
                        "collision_rate": collision if closed else 0.0,
                        "replans": 80 if closed else 0,
                        "rollouts_total": 15000 if closed else 3000,
                        "compute_s": 5.0 if closed else 1.0,
                        "plan_cost": 3.0 + seed - (mode == "open_loop_equal"),
                        "evaluation_runs": 20,
                    }
                )
    return pd.DataFrame(rows)


def _verdicts(df):
    return {(c["claim"], c["preset"], c["reference"]): c["holds"] for c in study.claims(df)}


def test_the_paired_difference_is_closed_minus_open_per_seed():
    table = study.paired_table(_table(goal_closed=0.5), "fig1_trace", "cem").set_index("metric")
    goal = table.loc["final_goal_error"]
    # differences -0.5 (1 + 0.1 s) over s = 0..4: mean -0.6, spread 0.05 s
    diffs = -0.5 * (1.0 + 0.1 * np.arange(5))
    half = 2.7764451051977987 * diffs.std(ddof=1) / np.sqrt(5)  # t_{0.975, 4}
    assert goal["diff"] == pytest.approx(diffs.mean())
    assert (goal["lo"], goal["hi"]) == pytest.approx((diffs.mean() - half, diffs.mean() + half))
    assert goal["n"] == 5 and goal["relative"] == pytest.approx(-0.5)
    assert "collision_rate" not in table.index
    obstacle = study.paired_table(_table(), "fig11_obstacle", "cem")
    assert "collision_rate" in obstacle["metric"].values


def test_the_claims_hold_and_fail_at_their_thresholds():
    ok = _verdicts(_table(goal_closed=0.65, trace_closed=1.05))
    assert all(ok.values()), ok
    assert {r for _, _, r in ok} == {"open_loop", "open_loop_equal", "-"}
    # 25% lower goal error: not 30%; 15% higher trace: beyond the margin; one collision
    bad = _verdicts(_table(goal_closed=0.75, trace_closed=1.15, collision=0.05))
    assert not any(bad.values()), bad


def test_the_report_states_each_verdict():
    text = study.report(_table(goal_closed=0.75))
    for reference in study.REFERENCES:
        assert (
            f"cem, against {reference}: goal error at least 30% lower, on every preset: "
            "does not hold"
        ) in text
        assert (
            f"cem, against {reference}: final trace at most 10% above, on every preset: holds"
        ) in text
    assert "open and closed loop on every seed of every preset and optimizer: yes" in text
    assert "`icem`: the issue asks for them" in text  # what the table lacks is said


def test_equal_rollouts_are_one_executions_share():
    # 3000 for the initial plan, 20 runs of 7 replans of 150 rollouts each
    closed = {"rollouts": 3000, "rollouts_total": 3000 + 20 * 7 * 150, "evaluation_runs": 20}
    assert study.equal_rollouts(closed) == 3000 + 7 * 150
    assert study.overrides("fig1_trace", "icem", "open_loop_equal", 3, None, 4050)[-2:] == [
        "budget.max_rollouts=4050",
        "optimizer.max_iterations=null",
    ]
