"""The shared budget as the runner keeps it (``optimizers/runner.py``, ``optimizers/budget.py``).

The conformance suite checks every YAML against the budget keys; here the mechanism itself: the
wall-time budget on a fake clock, the result is the best plan evaluated, the common history
columns are the runner's whatever an optimizer reports, bad ``budget.*`` values name their key,
and the app's ``budget.*`` keys reach every optimizer.
"""

from __future__ import annotations

import fake_clock
import numpy as np
import pytest
from compose_helpers import compose_cfg

from activeslam.experiments.app import build
from activeslam.optimizers.budget import HISTORY_COLUMNS
from activeslam.optimizers.problems import quadratic
from activeslam.optimizers.runner import minimize


class Greedy:
    """Asks ``population`` draws of ``N(0, I)`` each iteration; never converges."""

    converges = False

    def __init__(self, population: int = 10, report: dict | None = None):
        self.population, self.report = population, report or {}

    def start(self, space, rng):
        self.dim = space.dim

    def ask(self, rng):
        return rng.standard_normal((self.population, self.dim))

    def tell(self, z, costs):
        return dict(self.report)


def test_the_wall_time_budget_stops_the_run_at_the_limit(monkeypatch):
    # each batch takes 0.25 s on a fake clock: the start plan and 3 iterations use up 1 s, the
    # next batch is refused (the clock is never read from the machine)
    clock = fake_clock.install(monkeypatch)
    problem = fake_clock.Ticking(quadratic(3), clock, 0.25)
    result = minimize(Greedy(), problem, np.random.default_rng(0), {"max_wall_time_s": 1.0})
    assert result.status == "max_wall_time"
    assert len(problem.seen) == 4 and result.iterations == 3
    assert result.rollouts == 1 + 3 * 10
    assert result.wall_time_s == 1.0
    assert list(result.history["wall_time_s"]) == [0.5, 0.75, 1.0]


def test_the_result_is_the_best_plan_evaluated_never_the_start_when_worse():
    problem = quadratic(3)
    result = minimize(Greedy(50), problem, np.random.default_rng(1), {"max_iterations": 3})
    assert result.cost == pytest.approx(problem.value(result.theta))
    assert result.cost < problem.value(problem.init_mean)


def test_the_runner_writes_the_common_history_columns():
    """An optimizer that reports its own (wrong) values under the common names is ignored."""
    wrong = {"iteration": 99, "best": -1.0, "rollouts": 0, "wall_time_s": -1.0}
    wrong |= {"feasible_fraction": 7.0, "mine": 1.0}
    result = minimize(
        Greedy(5, wrong), quadratic(3), np.random.default_rng(0), {"max_rollouts": 16}
    )
    hist = result.history
    assert list(hist.columns) == [*HISTORY_COLUMNS, "start", "mine"]
    assert list(hist["iteration"]) == [1, 2, 3]
    assert list(hist["rollouts"]) == [6, 11, 16]  # the start plan, then 5 per iteration
    assert hist["best"].iloc[-1] == result.cost and (hist["best"] > 0).all()
    assert list(hist["feasible_fraction"]) == [1.0, 1.0, 1.0]
    assert (hist["wall_time_s"] > 0).all() and result.iterations == 3


def test_bad_shared_budget_values_name_the_budget_key():
    for bad, key in [
        ({"max_rollouts": 0}, "max_rollouts"),
        ({"max_iterations": 1.5}, "max_iterations"),
        ({"max_wall_time_s": -1}, "max_wall_time_s"),
        ({"max_rolouts": 5}, "max_rolouts"),
    ]:
        with pytest.raises(ValueError, match=rf"^budget\.{key}: "):
            minimize(Greedy(), quadratic(2), np.random.default_rng(0), bad)


REDUCED = ["scenario.dt=0.25", "scenario.duration_s=10", "evaluation.runs=2"]


@pytest.mark.parametrize(
    "option", ["cem", "cem_paper", "pi2", "random", "cmaes", "scp", "casadi", "torch_adam"]
)
def test_app_budget_keys_reach_every_optimizer(option):
    cfg = compose_cfg([f"optimizer={option}", *REDUCED, "budget.max_rollouts=60"], fast=False)
    _, problem, opt, _ = build(cfg)
    budget = {k: cfg.budget[k] for k in cfg.budget}
    # as the app runs it (cem_paper's population of 100: one batch cut to the 59 left)
    result = minimize(opt, problem, np.random.default_rng(0), budget=budget)
    assert 1 <= result.rollouts <= 60 and result.iterations >= 1
    assert result.cost <= float(problem.evaluate(problem.init_mean[None]).total[0]) + 1e-9
