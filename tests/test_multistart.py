"""The multi-start combinator: it splits the run's budget across its starts and returns the best
plan any start evaluated; the restarts: block of the cem and pi2 YAMLs builds the same policy.
"""

from __future__ import annotations

import numpy as np
import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from activeslam.experiments.registry import CONF_DIR
from activeslam.optimizers.base import Optimizer, OptimizeResult
from activeslam.optimizers.multistart import MultiStart, RestartPolicy
from activeslam.optimizers.problems import quadratic
from activeslam.optimizers.runner import minimize
from activeslam.planning.costs import CostTerms


class Probe(Optimizer):
    """A fake inner search: evaluates one batch of ``per_iter`` plans around its start's
    ``init_mean`` per iteration until its budget is spent; records each start.
    """

    name = "probe"

    def __init__(self, per_iter: int = 10, iterations: int | None = None):
        self.population, self.iterations = per_iter, iterations
        self.starts = []  # (init_mean, init_std, budget.max_rollouts, rollouts spent)

    def minimize(self, problem, rng, callback=None) -> OptimizeResult:
        begin, it, start_cost = problem.rollouts, 0, problem.best_cost
        while self.budget.max_rollouts - (problem.rollouts - begin) >= self.population and (
            self.iterations is None or it < self.iterations
        ):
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
                    "std_norm": 0.0,
                    "rollouts": 0,
                    "feasible_fraction": 1.0,
                    "wall_time_s": 0.0,
                }
            )
        self.starts.append(
            (
                np.array(problem.init_mean),
                np.array(problem.init_std),
                self.budget.max_rollouts,
                problem.rollouts - begin,
                start_cost,
                problem._run.best_cost,
            )
        )
        return OptimizeResult(problem.best_theta, problem.best_cost, 0, it, 0.0, None, "converged")


class Trap:
    """A problem whose basins are told apart by the start: cost 1 everywhere except a narrow
    well at ``well`` (cost 0), which only a start placed there can find.
    """

    def __init__(self, problem, well):
        self.inner, self.well = problem, np.asarray(well, float)
        for key in ("lower", "upper", "init_mean", "init_std", "dim"):
            setattr(self, key, getattr(problem, key))

    def evaluate(self, thetas, rng=None):
        thetas = np.atleast_2d(thetas)
        d = np.linalg.norm(thetas - self.well, axis=1)
        total = np.minimum(1.0, d)
        return CostTerms(total, {"d": d}, np.ones(len(total), bool))


def test_splits_the_budget_evenly_and_passes_on_what_a_start_leaves():
    probe = Probe(per_iter=10)
    opt = MultiStart(probe, starts=3, screen=0, max_rollouts=301)
    result = opt.run(quadratic(4), np.random.default_rng(0))
    assert len(probe.starts) == 3
    # 300 left after the start plan: 100 for each start, all spent
    assert [s[2] for s in probe.starts] == [100, 100, 100]
    assert [s[3] for s in probe.starts] == [100, 100, 100]
    assert result.rollouts == 301 and result.info["starts"] == 3
    assert result.history["rollouts"].is_monotonic_increasing
    assert set(result.history["start"]) == {0, 1, 2}
    # every planned start is the plain search: the initial mean with the initial spread
    for mean, std, *_ in probe.starts:
        np.testing.assert_array_equal(mean, quadratic(4).init_mean)
        np.testing.assert_array_equal(std, quadratic(4).init_std)
    # a start that stops early (2 iterations of 10) passes its share on to the next ones
    early = Probe(per_iter=10, iterations=2)
    MultiStart(early, starts=3, screen=0, max_rollouts=301).run(
        quadratic(4), np.random.default_rng(0)
    )
    assert [s[2] for s in early.starts] == [100, 140, 260]


class ShareProbe(Probe):
    """A probe that stops on its start's slice of the budget as the view reports it (not on
    ``self.budget``), recording the slice it saw and what the view said was spent.
    """

    def minimize(self, problem, rng, callback=None) -> OptimizeResult:
        it = 0
        while problem.share_exhausted(it, self.population) is None:
            problem.evaluate(
                np.clip(
                    problem.init_mean
                    + problem.init_std * rng.standard_normal((self.population, problem.dim)),
                    problem.lower,
                    problem.upper,
                ),
                rng,
            )
            it += 1
            callback({"iteration": it})
        self.starts.append(
            (
                problem.share,
                problem.share_spent()[0],
                it,
                problem.share_exhausted(it, self.population),
            )
        )
        return OptimizeResult(
            problem.best_theta, problem.best_cost, 0, it, 0.0, None, "max_rollouts"
        )


def test_the_view_reports_each_starts_slice_of_the_budget():
    probe = ShareProbe(per_iter=10)
    result = MultiStart(probe, starts=3, screen=0, max_rollouts=301).run(
        quadratic(4), np.random.default_rng(0)
    )
    # the view's share is the start's budget (100 of the 300 left after the start plan),
    # counted from the start's own beginning: each start spends exactly its 100
    assert [s[0].max_rollouts for s in probe.starts] == [100, 100, 100]
    assert [s[1] for s in probe.starts] == [100, 100, 100]
    assert [s[3] for s in probe.starts] == ["max_rollouts"] * 3
    assert result.rollouts == 301
    # an iteration cap on the share is the method's count against the start's share
    capped = ShareProbe(per_iter=10)
    MultiStart(capped, starts=2, screen=0, max_iterations=6, max_rollouts=1001).run(
        quadratic(4), np.random.default_rng(0)
    )
    assert [s[0].max_iterations for s in capped.starts] == [3, 3]
    assert [(s[2], s[3]) for s in capped.starts] == [(3, "max_iterations")] * 2


def test_returns_the_best_of_its_starts():
    base = quadratic(2)
    well = base.init_mean + 2.5 * base.init_std  # far from init_mean, inside the bounds
    problem = Trap(base, well)
    probe = Probe(per_iter=5)
    # the screen draws plans at spreads 1, 1/3, 1/9; the best of them (closest to the well)
    # becomes a start, and that start's best is the result
    opt = MultiStart(probe, starts=4, screen=60, screen_scales=3, max_rollouts=1000)
    result = opt.run(problem, np.random.default_rng(1))
    costs = [problem.evaluate(s[0][None]).total[0] for s in probe.starts]
    assert result.cost <= min(costs)
    assert result.cost == pytest.approx(problem.evaluate(result.theta[None]).total[0])
    assert result.cost < 1.0  # some start found the well the start plan cannot see


def test_restart_on_stall_starts_from_the_best_with_a_screened_spread():
    probe = Probe(per_iter=10, iterations=3)  # converges after 3 iterations, budget left
    problem = quadratic(3)
    opt = MultiStart(
        probe, starts=1, screen=20, screen_scales=2, restart_on_stall=True, max_rollouts=401
    )
    opt.run(problem, np.random.default_rng(0))
    assert len(probe.starts) >= 2
    # the restart begins no worse than the best plan of the start before it ...
    assert probe.starts[1][4] <= probe.starts[0][5]
    # ... with a spread the screen chose among init_std * 3^-j, j < 2
    ratio = probe.starts[1][1] / np.asarray(problem.init_std)
    assert np.allclose(ratio, ratio[0]) and min(abs(ratio[0] - 1), abs(ratio[0] - 1 / 3)) < 1e-12


def test_local_restarts_draw_from_the_initial_distribution_a_limited_number_of_times():
    """restart_from="initial" (SCP, casadi): each restart begins at the best of the screen's
    draws from N(init_mean, init_std^2), even when that is worse than the best so far; at most
    restart_limit restarts; without a stall test a start ends only by itself.
    """
    probe = Probe(per_iter=10, iterations=2)
    opt = MultiStart(probe, starts=1, max_rollouts=2001)
    opt.policy = RestartPolicy(
        starts=1,
        screen=5,
        restart_on_stall=True,
        stall_iterations=None,
        restart_from="initial",
        restart_limit=2,
    )
    problem = quadratic(3)
    result = opt.run(problem, np.random.default_rng(0))
    assert len(probe.starts) == 3 and result.info["starts"] == 3  # the first and 2 restarts
    for mean, std, _, _, cost, _best_before in probe.starts[1:]:
        np.testing.assert_array_equal(std, problem.init_std)  # one scale: the initial spread
        assert not np.array_equal(mean, problem.init_mean)  # a draw, not the best so far
        assert cost == pytest.approx(problem.value(mean))
    assert probe.starts[1][4] > probe.starts[0][5]  # taken although worse than the best so far
    assert result.rollouts == 1 + 3 * 20 + 2 * 5  # every start ran its own 2 iterations
    with pytest.raises(ValueError, match=r"^restarts\.restart_from: "):
        RestartPolicy.from_config({"restart_from": "centre"})
    with pytest.raises(ValueError, match=r"^restarts\.restart_limit: "):
        RestartPolicy.from_config({"restart_limit": -1})


def test_policy_errors_name_the_key():
    # the policy names its block's argument; the registry prefixes the group (test_bad_input)
    with pytest.raises(ValueError, match=r"^restarts\.starts: "):
        RestartPolicy.from_config({"starts": 0})
    with pytest.raises(ValueError, match=r"^restarts\.screns: unknown"):
        RestartPolicy.from_config({"screns": 10})
    with pytest.raises(ValueError, match=r"^restarts: expected a mapping"):
        RestartPolicy.from_config(3)


@pytest.mark.parametrize("option", ["cem", "pi2"])
def test_yaml_restarts_block_builds_the_policy(option):
    cfg = OmegaConf.load(CONF_DIR / "optimizer" / f"{option}.yaml")
    opt = instantiate(cfg, _convert_="all")
    assert opt.restarts == RestartPolicy.from_config(cfg.restarts)
    result = minimize(opt, quadratic(4), np.random.default_rng(0), budget={"max_rollouts": 400})
    assert result.rollouts <= 400
    assert result.info.get("starts", 0) >= 1


def test_a_budget_too_small_to_split_goes_to_one_start():
    probe = Probe(per_iter=10)
    result = MultiStart(probe, starts=3, max_rollouts=25).run(
        quadratic(4), np.random.default_rng(0)
    )
    assert result.iterations >= 1 and result.rollouts <= 25
    assert probe.starts[0][2] == 24  # all that was left after the start plan
