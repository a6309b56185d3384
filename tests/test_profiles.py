"""Rollouts-to-target, data and performance profiles (``activeslam.reporting.profiles``) on
histories whose answers are worked out by hand: the floor and best known per problem, the
expected running time with censored runs, More & Wild's data profile and Dolan & More's
performance profile with problems weighed alike.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from activeslam.reporting import profiles as P


def _run(problem, solver, seed, rollouts, best):
    x, y = np.asarray(rollouts, float), np.asarray(best, float)
    return P.Run((problem,), (solver,), str(seed), x, y)


def _sweep():
    """Problem p: floor 1.0 (gradient g's first row is the start plan), best known 0.0 (a's
    seed 0). The 50% target is 0.5, the 90% target 0.1. Problem q: floor 9 (a's seed 1), best 0 (b).
    """
    return [
        # p: a reaches 0.5 at 20 / 40 rollouts and 0.1 only on seed 0 (at 60)
        _run("p", "a", 0, [10, 20, 60, 100], [0.9, 0.5, 0.0, 0.0]),
        _run("p", "a", 1, [10, 40, 100], [0.8, 0.4, 0.3]),
        # p: g is flat at the start plan until its last row (its final scoring) at 100
        _run("p", "g", 0, [5, 50, 100], [1.0, 1.0, 0.45]),
        _run("p", "g", 1, [5, 50, 100], [1.0, 1.0, 1.0]),
        # q: b reaches both targets at 30 on both seeds; a never gets below 6
        _run("q", "a", 0, [10, 100], [8.0, 6.0]),
        _run("q", "a", 1, [10, 100], [9.0, 7.0]),
        _run("q", "b", 0, [30, 100], [0.0, 0.0]),
        _run("q", "b", 1, [30, 100], [0.5, 0.5]),
    ]


def test_floor_is_the_worst_first_row_and_best_known_the_lowest_value():
    gaps = P.problem_gaps(_sweep())
    assert gaps[("p",)] == (1.0, 0.0) and gaps[("q",)] == (9.0, 0.0)
    np.testing.assert_allclose(P.gap_closed(1.0, [1.0, 0.5, 0.0], 0.0), [0.0, 0.5, 1.0])
    assert np.isnan(P.gap_closed(0.3, 0.3, 0.3))


def test_expected_running_time_counts_the_runs_that_missed_the_target():
    table = P.rollouts_to_target(_sweep()).set_index(["problem", "solver", "target"])
    half = table.loc[(("p",), ("a",), 0.5)]
    assert (half.n, half.reached, half.ert) == (2, 2, 30.0)  # (20 + 40) / 2
    assert half.target_cost == pytest.approx(0.5)
    ninety = table.loc[(("p",), ("a",), 0.9)]
    assert (ninety.reached, ninety.ert) == (1, 160.0)  # (60 + 100 spent) / 1 success
    # the flat gradient run reaches 50% only at its last row (0.45 at 100 rollouts)
    g = table.loc[(("p",), ("g",), 0.5)]
    assert (g.reached, g.ert) == (1, 200.0)
    assert table.loc[(("q",), ("a",), 0.5)].ert == math.inf
    # the bootstrap interval contains the estimate; resamples without a success are inf
    assert half.ci_low <= half.ert <= half.ci_high and ninety.ci_high == math.inf
    assert list(P.rollouts_to_target(_sweep()).columns) == ["problem", "solver", *P.TARGET_COLUMNS]


def test_data_profile_is_the_share_of_problems_solved_within_a_budget():
    prof = P.data_profile(_sweep(), 0.5)
    d = {(s[0], x): f for s, x, f in prof[["solver", "x", "fraction"]].itertuples(index=False)}
    # a: p's seeds at 20 and 40 (half of p each), never q: (1/2 + 0) / 2 problems at 20
    assert d["a", 20.0] == 0.25 and d["a", 40.0] == 0.5 and d["a", 100.0] == 0.5
    # b: never ran on p (counts as unsolved), both seeds of q at 30
    assert d["b", 20.0] == 0.0 and d["b", 30.0] == 0.5
    assert d["g", 40.0] == 0.0 and d["g", 100.0] == 0.25
    assert sorted(set(prof["x"])) == [20.0, 30.0, 40.0, 100.0]


def test_performance_profile_is_the_share_of_instances_within_a_ratio_of_the_fastest():
    prof = P.performance_profile(_sweep(), 0.5)
    rho = {(s[0], x): f for s, x, f in prof[["solver", "x", "fraction"]].itertuples(index=False)}
    # instances (p, 0): a 20, g 100 -> ratios 1, 5; (p, 1): a 40, g inf; q: b 30, a inf
    assert rho["a", 1.0] == 0.5 and rho["b", 1.0] == 0.5 and rho["g", 1.0] == 0.0
    assert rho["g", 5.0] == 0.25 and rho["a", 5.0] == 0.5
    assert min(prof["x"]) == 1.0 and max(prof["x"]) == 5.0


def test_profiles_table_has_both_profiles_at_each_target():
    table = P.profiles(_sweep())
    assert list(table.columns) == ["solver", *P.PROFILE_COLUMNS]
    assert set(zip(table["profile"], table["target"], strict=True)) == {
        (name, t) for name in ("data", "performance") for t in P.TARGETS
    }
    assert (table["problems"] == 2).all()
    assert table["fraction"].between(0, 1).all()
    assert isinstance(table, pd.DataFrame)
