"""The one runner (``activeslam.optimizers.runner``) and the standardized space it hands out."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from activeslam.optimizers.base import Optimizer
from activeslam.optimizers.budget import GRADIENT_COST
from activeslam.optimizers.problems import quadratic
from activeslam.optimizers.runner import HISTORY_COLUMNS, minimize
from activeslam.planning.space import SearchSpace, covariance_root, principal_root
from activeslam.testing.optimizers import floor_problem


class Draws:
    """Asks ``k`` draws of ``N(0, I)`` each iteration; records what it was told."""

    def __init__(self, k=30, max_iterations=None, max_rollouts=None, converge_after=None):
        self.k, self.converge_after = k, converge_after
        self.max_iterations, self.max_rollouts = max_iterations, max_rollouts
        self.told, self.spaces = [], []

    def start(self, space, rng):
        self.m, self.n, self.asked = space.dim, 0, False
        self.spaces.append(space)
        self.origin_told = []

    def ask(self, rng):
        self.asked = True
        return rng.standard_normal((self.k, self.m))

    def tell(self, z, costs):
        if not self.asked:  # the origin and its cost, right after start
            self.origin_told.append((z.copy(), costs.copy()))
            return None
        self.n += 1
        self.told.append((z.copy(), costs.copy()))
        done = self.converge_after is not None and self.n >= self.converge_after
        return {"mine": self.n, "converged": done}


@pytest.fixture(scope="module")
def planning():
    return floor_problem()


def test_the_budget_is_spent_exactly_and_the_last_batch_is_cut():
    opt = Draws(k=30)
    result = minimize(opt, quadratic(4), np.random.default_rng(0), {"max_rollouts": 100})
    assert result.rollouts == 100 and result.status == "max_rollouts"
    assert [len(z) for z, _ in opt.told] == [30, 30, 30, 9]  # 1 start plan + 99
    # before its first ask, the search is told the origin (the start plan) and its cost
    ((origin, cost),) = opt.origin_told
    np.testing.assert_array_equal(origin, np.zeros((1, 4)))
    problem = quadratic(4)
    assert cost[0] == pytest.approx(problem.value(problem.init_mean), rel=1e-12)
    assert list(result.history["rollouts"]) == [31, 61, 91, 100]
    assert list(result.history.columns[: len(HISTORY_COLUMNS)]) == list(HISTORY_COLUMNS)
    assert list(result.history["mine"]) == [1, 2, 3, 4]  # the optimizer's own column


def test_iterations_count_ask_tell_rounds():
    result = minimize(Draws(k=5), quadratic(4), np.random.default_rng(0), {"max_iterations": 3})
    assert result.iterations == 3 and result.status == "max_iterations"
    assert result.rollouts == 1 + 3 * 5


def test_the_wall_time_budget_reads_the_runners_clock():
    ticks = iter(range(1000))
    result = minimize(
        Draws(k=5),
        quadratic(4),
        np.random.default_rng(0),
        {"max_wall_time_s": 4.5},
        clock=lambda: float(next(ticks)),
    )
    assert result.status == "max_wall_time"
    assert 1 <= result.iterations < 5  # the clock advances at least once per iteration


def test_shared_budget_overrides_the_optimizers_own():
    opt = Draws(k=5, max_iterations=2)
    assert minimize(opt, quadratic(4), np.random.default_rng(0)).iterations == 2
    assert (
        minimize(opt, quadratic(4), np.random.default_rng(0), {"max_iterations": 4}).iterations == 4
    )


def test_no_limit_and_bad_batches_are_errors_naming_them():
    with pytest.raises(ValueError, match=r"^budget: expected at least one of"):
        minimize(Draws(), quadratic(4), np.random.default_rng(0))

    class Wrong(Draws):
        def ask(self, rng):
            return np.zeros((3, self.m + 1))

    with pytest.raises(ValueError, match=r"^optimizer: Wrong.ask returned shape \(3, 5\)"):
        minimize(Wrong(), quadratic(4), np.random.default_rng(0), {"max_iterations": 2})


def test_the_best_plan_is_kept_and_never_worse_than_the_start():
    class Worst(Draws):  # asks far away: every draw is worse than the start
        def ask(self, rng):
            return 50.0 + rng.standard_normal((self.k, self.m))

    problem = quadratic(4)
    start = float(problem.evaluate(problem.init_mean[None]).total[0])
    result = minimize(Worst(), problem, np.random.default_rng(0), {"max_rollouts": 100})
    assert result.cost == pytest.approx(start, rel=1e-12)
    np.testing.assert_allclose(result.theta, problem.init_mean, atol=1e-12)


def test_convergence_ends_the_run_without_a_restart_policy():
    opt = Draws(k=5, converge_after=3)
    result = minimize(opt, quadratic(4), np.random.default_rng(0), {"max_rollouts": 500})
    assert result.status == "converged" and result.iterations == 3


def test_restarts_begin_a_new_start_in_the_space_recentred_at_the_best():
    opt = Draws(k=5, converge_after=2)
    opt.restarts = {"starts": 1, "screen": 10, "screen_scales": 2, "restart_on_stall": True}
    problem = quadratic(4)
    result = minimize(opt, problem, np.random.default_rng(0), {"max_rollouts": 200})
    assert result.rollouts == 200 and result.info["starts"] > 2
    assert list(result.history["start"].unique()) == list(range(result.info["starts"]))
    # a restart's space starts from N(0, I) around a point at least as good as the best so far
    second = opt.spaces[1]
    assert second is not opt.spaces[0]
    centre = problem.value(second.to_plan(np.zeros(4))[0])
    assert centre <= result.history["best"][result.history["start"] == 0].min() + 1e-12


def test_sigint_stops_with_the_best_plan_so_far():
    class Interrupting(Draws):
        def tell(self, z, costs):
            out = super().tell(z, costs)
            if self.n == 2:
                os.kill(os.getpid(), signal.SIGINT)
            return out

    opt = Interrupting(k=5)
    before = signal.getsignal(signal.SIGINT)
    result = minimize(opt, quadratic(4), np.random.default_rng(0), {"max_rollouts": 1000})
    assert result.status == "interrupted" and result.iterations == 2
    assert result.cost <= min(c.min() for _, c in opt.told)
    assert signal.getsignal(signal.SIGINT) is before  # restored


def test_the_space_maps_the_start_distribution_of_every_sampler(planning):
    """``random`` in the space draws what the samplers drew before: ``N(c_0, C_0)`` in the
    end-point chart, clipped to the box, mapped to plans; the same seed, the same plans.
    """
    space = planning.space
    C0 = planning.init_cov
    L = principal_root(C0)
    np.testing.assert_allclose(L @ L.T, C0, atol=1e-12 * np.abs(C0).max())
    chol = covariance_root(C0)
    np.testing.assert_allclose(L @ L.T, chol @ chol.T, atol=1e-12 * np.abs(C0).max())
    z = np.random.default_rng(3).standard_normal((20, space.dim))
    centre = planning.chart.from_plan(
        np.clip(planning.init_mean, planning.lower, planning.upper)[None]
    )[0]
    before = planning.chart.to_plan(np.clip(centre + z @ L.T, planning.lower, planning.upper))
    np.testing.assert_allclose(space.to_plan(z), before, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        space.from_plan(space.to_plan(np.zeros((1, space.dim)))), 0.0, atol=1e-6
    )


def test_projection_stands_for_the_plan_evaluated():
    problem = quadratic(3)
    space = SearchSpace.of(
        problem.init_mean, np.diag(problem.init_std**2), problem.lower, problem.upper
    )
    z = np.array([[100.0, 0.0, -100.0]])  # far outside the box
    np.testing.assert_allclose(space.to_plan(space.project(z)), space.to_plan(z), atol=1e-12)
    G, h = space.box()
    assert np.all(G @ space.project(z)[0] <= h + 1e-9)


def test_a_legacy_optimizer_fails_with_one_line_naming_the_contract():
    """A plug-in of the previous contract never runs with a handicap: it is refused."""

    class Legacy(Optimizer):
        def minimize(self, problem, rng, callback=None):
            raise AssertionError("never called")

    with pytest.raises(ValueError, match=r"^optimizer: Legacy is written against the previous"):
        minimize(Legacy(), quadratic(3), np.random.default_rng(0), {"max_rollouts": 60})


class Steps:
    """A Descent: per iteration one gradient (charged) and one plan evaluated, until told to
    stop; records each start's plan.
    """

    def __init__(self, restarts=None, obey=True):
        self.restarts, self.obey, self.starts = restarts, obey, []

    def descend(self, meter, rng):
        self.starts.append(meter.start_plan.copy())
        theta = meter.start_plan
        for _ in range(7):
            if self.obey and meter.exhausted(1 + GRADIENT_COST) is not None:
                return {"status": meter.exhausted(1 + GRADIENT_COST)}
            assert meter.charge(GRADIENT_COST) or not self.obey
            theta = np.clip(0.5 * theta, meter.lower, meter.upper)
            meter.evaluate(theta[None])
            meter.record({"step": 1.0})
        return {"status": "converged", "mine": len(self.starts)}


def test_a_descent_is_charged_through_the_meter_and_never_overruns():
    opt = Steps()
    result = minimize(opt, quadratic(3), np.random.default_rng(0), {"max_rollouts": 20})
    # the start plan, then 3 iterations of a gradient (5) and a plan (1): 19; a 4th would not fit
    assert result.rollouts == 19 and result.iterations == 3
    assert result.status == "max_rollouts"
    assert list(result.history.columns) == [*HISTORY_COLUMNS, "start", "step"]
    assert list(result.history["rollouts"]) == [7, 13, 19]
    done = minimize(Steps(), quadratic(3), np.random.default_rng(0), {"max_rollouts": 500})
    assert done.status == "converged" and done.iterations == 7 and done.info["mine"] == 1


def test_a_descents_restarts_draw_from_the_start_distribution():
    opt = Steps(
        restarts={
            "screen": 1,
            "restart_on_stall": True,
            "stall_iterations": None,
            "restart_from": "initial",
            "restart_limit": 2,
        }
    )
    result = minimize(opt, quadratic(3), np.random.default_rng(0), {"max_rollouts": 500})
    assert result.info["starts"] == 3 and len(opt.starts) == 3
    assert not np.allclose(opt.starts[1], opt.starts[0])  # a draw, not the start plan again
    assert result.rollouts == 1 + 3 * 7 * (1 + GRADIENT_COST) + 2  # + one screen per restart


def test_a_descent_that_ignores_the_budget_is_an_error_naming_the_contract():
    with pytest.raises(RuntimeError, match=r"^optimizer: Steps.descend evaluated plans after"):
        minimize(Steps(obey=False), quadratic(3), np.random.default_rng(0), {"max_rollouts": 8})


def test_anything_else_is_refused_naming_the_contract():
    with pytest.raises(ValueError, match=r"^optimizer: object has no start/ask/tell"):
        minimize(object(), quadratic(3), np.random.default_rng(0), {"max_iterations": 1})


class ScoresAtTheEnd:
    """A Descent like IPOPT's: its iterations evaluate no plan (a gradient each), and its
    iterates are scored numerically in one batch after its last iteration.
    """

    restarts = None

    def descend(self, meter, rng):
        theta, visited = meter.start_plan, []
        for i in range(5):
            if meter.exhausted(GRADIENT_COST + 3) is not None:
                break
            meter.charge(GRADIENT_COST)
            theta = 0.5 * (theta + np.linspace(-0.5, 0.8, theta.size))  # towards the optimum
            visited.append(theta)
            meter.record({"ipopt_iter": i + 1})
        meter.evaluate(np.array(visited[-3:]))
        return {"status": "converged"}


def test_a_gradient_runs_history_ends_at_its_best_plan_and_its_last_rollout():
    """The final scoring batch is folded into the last history row (still one row per
    iteration): that row carries the result's best cost and rollouts, so a budget curve drawn
    from the rows alone ends where the run did, and at every row it is the recorded best.
    """
    from activeslam.reporting.compare import best_so_far

    problem = quadratic(3)
    result = minimize(ScoresAtTheEnd(), problem, np.random.default_rng(0), {"max_rollouts": 500})
    hist = result.history
    assert result.iterations == len(hist) == 5 and list(hist["iteration"]) == [1, 2, 3, 4, 5]
    assert list(hist["rollouts"]) == [6, 11, 16, 21, 29]  # the last: 26 + the 3 plans scored
    start = problem.value(problem.init_mean)
    assert list(hist["best"].iloc[:4]) == pytest.approx([start] * 4)  # no plan evaluated yet
    assert hist["best"].iloc[-1] == result.cost < start
    assert hist["rollouts"].iloc[-1] == result.rollouts
    assert hist["feasible_fraction"].iloc[-1] == 1.0 and np.isnan(hist["batch_best"].iloc[0])
    assert list(hist["ipopt_iter"]) == [1, 2, 3, 4, 5]  # the method's own columns stay
    rollouts, best = hist["rollouts"].to_numpy(float), hist["best"].to_numpy(float)
    np.testing.assert_array_equal(best_so_far(rollouts, best, rollouts), best)
