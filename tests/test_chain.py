"""The chain: its stages share one budget exactly, each starts from the best plan so far, and
the history runs on across them.
"""

from __future__ import annotations

import numpy as np
import pytest

from activeslam.experiments.registry import make
from activeslam.optimizers.chain import Chain
from activeslam.optimizers.problems import quadratic
from activeslam.optimizers.runner import minimize


class Counting:
    """A problem that counts the plans it scores."""

    def __init__(self, inner):
        self.inner, self.scored = inner, 0

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def evaluate(self, thetas, rng=None):
        self.scored += np.atleast_2d(thetas).shape[0]
        return self.inner.evaluate(thetas, rng)


@pytest.mark.parametrize("budget", [97, 300, 1001])
def test_budget_is_exact_across_the_stages(budget):
    problem = Counting(quadratic(6))
    chain = Chain(
        [make("optimizer", "random"), make("optimizer", "cem", restarts=None)], shares=[0.3]
    )
    result = minimize(chain, problem, np.random.default_rng(0), {"max_rollouts": budget})
    assert problem.scored == result.rollouts <= budget
    history = result.history
    assert history["rollouts"].is_monotonic_increasing
    assert history["iteration"].tolist() == list(range(1, len(history) + 1))
    assert set(history["stage"]) == {0, 1}
    first = history[history["stage"] == 0]["rollouts"].max()
    assert first <= 1 + int(0.3 * (budget - 1))  # the start plan, then stage 0's share


def test_each_stage_starts_from_the_best_plan_so_far():
    """The second stage is told the first stage's best cost as its start: its history's best
    never rises above it, and the result is the best of both.
    """
    problem = quadratic(6)
    chain = Chain(
        [make("optimizer", "random"), make("optimizer", "cem", restarts=None)], shares=[0.5]
    )
    result = minimize(chain, problem, np.random.default_rng(1), {"max_rollouts": 600})
    history = result.history
    after_first = history[history["stage"] == 0]["best"].iloc[-1]
    assert (history[history["stage"] == 1]["best"] <= after_first).all()
    assert result.cost == history["best"].min()
    assert result.cost < after_first


def test_same_seed_same_plan():
    runs = [
        minimize(
            Chain([make("optimizer", "random"), make("optimizer", "cem", restarts=None)]),
            quadratic(5),
            np.random.default_rng(3),
            {"max_rollouts": 200},
        )
        for _ in range(2)
    ]
    np.testing.assert_array_equal(runs[0].theta, runs[1].theta)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"stages": ["cem"]}, "stages: expected a list of two or more"),
        ({"stages": ["cem", "nope"]}, r"optimizer.stages.1: expected one of \["),
        ({"stages": ["cem", "random"], "shares": [0.5, 0.2]}, "shares: expected 1 fractions"),
        ({"stages": ["cem", "random"], "shares": [1.0]}, "shares: expected fractions in"),
    ],
)
def test_bad_stages_and_shares_name_the_key(overrides, message):
    with pytest.raises(ValueError, match=message):
        make("optimizer", "chain", **overrides)


def test_the_yaml_builds_each_stage_from_its_option():
    chain = make("optimizer", "chain")
    assert [type(s).__name__ for s in chain.stages] == ["CrossEntropy", "CasadiGradient"]
    assert chain.stages[0].population == make("optimizer", "cem").population
