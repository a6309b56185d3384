"""The shared budget: ``Optimizer.run`` and ``BudgetedProblem`` (optimizers/base.py).

The conformance suite checks every YAML against the budget keys; here the mechanism itself:
an optimizer that ignores its budget is stopped by the wrapper, a refusal swallowed by CasADi
inside IPOPT still ends with the right status, the result is the best plan evaluated, and the
app's ``budget.*`` keys reach every optimizer.
"""

from __future__ import annotations

import casadi as ca
import fake_clock
import numpy as np
import pandas as pd
import pytest
from compose_helpers import compose_cfg

from activeslam.experiments.app import build
from activeslam.optimizers.base import (
    HISTORY_COLUMNS,
    Budget,
    BudgetedProblem,
    BudgetExhausted,
    Optimizer,
    OptimizeResult,
)
from activeslam.optimizers.problems import quadratic
from activeslam.optimizers.runner import minimize


class Greedy(Optimizer):
    """Ignores every budget: evaluates batches until something stops it."""

    name = "greedy"

    def __init__(self, population=10):
        self.population = population

    def minimize(self, problem, rng, callback=None):
        it = 0
        while True:
            x = problem.init_mean + problem.init_std * rng.standard_normal(
                (self.population, problem.dim)
            )
            problem.evaluate(np.clip(x, problem.lower, problem.upper), rng)
            it += 1
            callback(
                {
                    "iteration": it,
                    "gamma": 0.0,
                    "best": problem.best_cost,
                    "elite_mean_cost": 0.0,
                    "std_norm": 1.0,
                    "rollouts": problem.rollouts,
                    "feasible_fraction": 1.0,
                    "wall_time_s": problem.elapsed(),
                }
            )


def test_an_optimizer_that_ignores_the_budget_is_stopped_by_the_wrapper():
    rng = np.random.default_rng(0)
    result = Greedy().run(quadratic(3), rng, budget={"max_rollouts": 95})
    assert result.status == "max_rollouts" and result.rollouts <= 95
    assert result.iterations == 9 and len(result.history) == 9  # 1 + 9 x 10 = 91
    result = Greedy().run(quadratic(3), rng, budget={"max_iterations": 4})
    assert result.status == "max_iterations" and result.iterations == 4
    assert result.rollouts == 1 + 4 * 10
    with pytest.raises(ValueError, match=r"^budget: |^optimizer: expected at least one"):
        Greedy().run(quadratic(3), rng)


def test_an_optimizer_that_ignores_the_wall_time_is_stopped_at_the_limit(monkeypatch):
    # each batch takes 0.25 s on a fake clock: the start plan and 3 iterations use up 1 s, the
    # next batch is refused (the clock is never read from the machine)
    clock = fake_clock.install(monkeypatch)
    problem = fake_clock.Ticking(quadratic(3), clock, 0.25)
    result = Greedy().run(problem, np.random.default_rng(0), budget={"max_wall_time_s": 1.0})
    assert result.status == "max_wall_time"
    assert len(problem.seen) == 4 and result.iterations == 3
    assert result.rollouts == 1 + 3 * 10
    assert result.wall_time_s == 1.0
    assert list(result.history["wall_time_s"]) == [0.5, 0.75, 1.0]


def test_the_result_is_the_best_plan_evaluated_never_the_start_when_worse():
    problem = quadratic(3)
    result = Greedy(population=50).run(
        problem, np.random.default_rng(1), budget={"max_iterations": 3}
    )
    assert result.cost == pytest.approx(problem.value(result.theta))
    assert result.cost < problem.value(problem.init_mean)


class IpoptWithoutChecks(Optimizer):
    """A gradient plug-in that charges its work inside IPOPT callbacks and checks nothing."""

    name = "ipopt_plugin"

    def minimize(self, problem, rng, callback=None):
        wrapped = problem

        class Objective(ca.Callback):
            def __init__(self):
                ca.Callback.__init__(self)
                self.construct("f", {"enable_fd": True})

            def get_n_in(self):
                return 1

            def get_n_out(self):
                return 1

            def get_sparsity_in(self, i):
                return ca.Sparsity.dense(wrapped.dim, 1)

            def eval(self, arg):
                theta = np.asarray(arg[0], float).ravel()
                return [float(wrapped.evaluate(theta[None]).total[0])]  # raises when spent

        f = Objective()
        x = ca.MX.sym("x", problem.dim)
        solver = ca.nlpsol(
            "s",
            "ipopt",
            {"x": x, "f": f(x)},
            {
                "ipopt.print_level": 0,
                "print_time": 0,
                "ipopt.max_iter": 500,
                "ipopt.hessian_approximation": "limited-memory",
            },
        )
        solver(x0=problem.init_mean, lbx=problem.lower, ubx=problem.upper)
        stats = solver.stats()
        callback(
            {
                "iteration": 1,
                "gamma": 0.0,
                "best": problem.best_cost,
                "elite_mean_cost": 0.0,
                "std_norm": 0.0,
                "rollouts": problem.rollouts,
                "feasible_fraction": 1.0,
                "wall_time_s": problem.elapsed(),
            }
        )
        return OptimizeResult(
            problem.init_mean,
            np.inf,
            0,
            1,
            0.0,
            pd.DataFrame(columns=list(HISTORY_COLUMNS)),
            f"ipopt_{stats['return_status']}",
        )


def test_a_refusal_swallowed_by_casadi_still_stops_the_run():
    # CasADi turns the BudgetExhausted raised in the callback into a failed evaluation and
    # IPOPT carries on asking; the wrapper keeps refusing and the base reports the budget
    problem = quadratic(4)
    result = IpoptWithoutChecks().run(
        problem, np.random.default_rng(0), budget={"max_rollouts": 40}
    )
    assert result.status == "max_rollouts"
    assert result.rollouts <= 40 and problem.rollouts <= 40
    assert result.cost == pytest.approx(problem.value(result.theta))
    assert result.cost < problem.value(problem.init_mean)


def test_budgeted_problem_refuses_whole_batches_and_then_everything():
    wrapped = BudgetedProblem(quadratic(2), Budget(None, 10, None))
    wrapped.evaluate(np.zeros((8, 2)))
    with pytest.raises(BudgetExhausted):
        wrapped.evaluate(np.zeros((3, 2)))  # 11 > 10: refused whole
    assert wrapped.rollouts == 8 and wrapped.stopped == "max_rollouts"
    with pytest.raises(BudgetExhausted):
        wrapped.evaluate(np.zeros((1, 2)))  # and every later batch
    assert wrapped.inner.rollouts == 8


def test_bad_shared_budget_values_name_the_budget_key():
    opt = Greedy()
    for bad, key in [
        ({"max_rollouts": 0}, "max_rollouts"),
        ({"max_iterations": 1.5}, "max_iterations"),
        ({"max_wall_time_s": -1}, "max_wall_time_s"),
    ]:
        with pytest.raises(ValueError, match=rf"^budget\.{key}: "):
            opt.run(quadratic(2), np.random.default_rng(0), budget=bad)


REDUCED = ["scenario.dt=0.25", "scenario.duration_s=10", "evaluation.runs=2"]


@pytest.mark.parametrize(
    "option", ["cem", "cem_paper", "pi2", "random", "scp", "casadi", "torch_adam"]
)
def test_app_budget_keys_reach_every_optimizer(option):
    cfg = compose_cfg([f"optimizer={option}", *REDUCED, "budget.max_rollouts=60"], fast=False)
    _, problem, opt, _ = build(cfg)
    budget = {k: cfg.budget[k] for k in cfg.budget}
    # as the app runs it (cem_paper's population of 100: one batch cut to the 59 left)
    result = minimize(opt, problem, np.random.default_rng(0), budget=budget)
    assert 1 <= result.rollouts <= 60 and result.iterations >= 1
    assert result.cost <= float(problem.evaluate(problem.init_mean[None]).total[0]) + 1e-9


class Misreporting(Optimizer):
    """Reports its own (wrong) values under the common column names."""

    name = "misreporting"

    def __init__(self):
        self.population = 5

    def minimize(self, problem, rng, callback=None):
        for _ in range(3):
            x = np.clip(
                problem.init_mean + rng.standard_normal((5, problem.dim)),
                problem.lower,
                problem.upper,
            )
            problem.evaluate(x, rng)
            callback(
                {
                    "iteration": 99,
                    "best": -1.0,
                    "rollouts": 0,
                    "wall_time_s": -1.0,
                    "feasible_fraction": 7.0,
                    "mine": 1.0,
                }
            )
        return None


def test_the_base_stamps_the_common_history_columns():
    result = Misreporting().run(
        quadratic(3), np.random.default_rng(0), budget={"max_rollouts": 100}
    )
    hist = result.history
    assert list(hist.columns) == [*HISTORY_COLUMNS, "mine"]
    assert list(hist["iteration"]) == [1, 2, 3]
    assert list(hist["rollouts"]) == [6, 11, 16]  # the start plan, then 5 per iteration
    assert hist["best"].iloc[-1] == result.cost and (hist["best"] > 0).all()
    assert list(hist["feasible_fraction"]) == [1.0, 1.0, 1.0]
    assert (hist["wall_time_s"] > 0).all() and result.iterations == 3
