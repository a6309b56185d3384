"""The runner's restarts (``restarts:``, :class:`RestartPolicy`): planned starts split the
budget, a start that ends (or stalls) is followed by a screen and a start in the space
re-centred at what the screen found, the result is the best of all starts; the ``restarts:``
block of the cem and pi2 YAMLs builds the same policy.
"""

from __future__ import annotations

import numpy as np
import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from activeslam.experiments.registry import CONF_DIR
from activeslam.optimizers.problems import quadratic
from activeslam.optimizers.restart_policy import RestartPolicy
from activeslam.optimizers.runner import minimize


class Probe:
    """Asks ``k`` draws of ``N(0, I)`` per iteration, ``iterations`` per start (then it has
    converged); records each start's space and the rollouts its iterations spent.
    """

    def __init__(self, restarts, k: int = 10, iterations: int | None = None):
        self.restarts, self.k, self.iterations = restarts, k, iterations
        self.spaces: list = []
        self.spent: list[int] = []

    def start(self, space, rng):
        self.spaces.append(space)
        self.spent.append(0)
        self.n, self.asked = 0, False

    def ask(self, rng):
        self.asked = True
        return rng.standard_normal((self.k, self.spaces[-1].dim))

    def tell(self, z, costs):
        if not self.asked:  # the origin, right after start
            return None
        self.n += 1
        self.spent[-1] += len(z)
        return {"converged": self.iterations is not None and self.n >= self.iterations}


def test_planned_starts_split_the_budget_and_pass_on_what_a_start_leaves():
    probe = Probe({"starts": 3})
    result = minimize(probe, quadratic(4), np.random.default_rng(0), {"max_rollouts": 301})
    # 300 left after the start plan: 100 for each start, all spent
    assert probe.spent == [100, 100, 100] and result.rollouts == 301
    assert result.info["starts"] == 3 and set(result.history["start"]) == {0, 1, 2}
    assert result.history["rollouts"].is_monotonic_increasing
    # every planned start is the plain search from N(0, I) around the start plan
    for space in probe.spaces:
        np.testing.assert_allclose(space.to_plan(np.zeros(4))[0], quadratic(4).init_mean)
    # a start that ends early (2 iterations of 10) passes its share on to the next ones
    early = Probe({"starts": 3}, iterations=2)
    minimize(early, quadratic(4), np.random.default_rng(0), {"max_rollouts": 301})
    assert early.spent == [20, 20, 20]  # each converged: planned starts only, no restart


def test_a_restart_begins_no_worse_than_the_best_at_a_screened_spread():
    policy = {"screen": 20, "screen_scales": 2, "restart_on_stall": True}
    probe = Probe(policy, iterations=3)
    problem = quadratic(3)
    result = minimize(probe, problem, np.random.default_rng(0), {"max_rollouts": 401})
    assert len(probe.spaces) >= 2 and result.rollouts == 401
    first_best = result.history["best"][result.history["start"] == 0].min()
    assert problem.value(probe.spaces[1].to_plan(np.zeros(3))[0]) <= first_best + 1e-12
    # the restart's spread is one of the screen's, 3^-j with j < 2, relative to the first's
    step = probe.spaces[1].to_plan(np.eye(3)) - probe.spaces[1].to_plan(np.zeros((1, 3)))
    unit = probe.spaces[0].to_plan(np.eye(3)) - probe.spaces[0].to_plan(np.zeros((1, 3)))
    inside = np.all(np.abs(probe.spaces[1].to_plan(np.zeros(3))) < 4)  # clear of the box edges
    if inside:
        ratio = np.linalg.norm(step) / np.linalg.norm(unit)
        assert min(abs(ratio - 1), abs(ratio - 1 / 3)) < 1e-9


def test_local_restarts_draw_from_the_start_distribution_a_limited_number_of_times():
    policy = {"screen": 5, "restart_on_stall": True, "stall_iterations": None}
    policy |= {"restart_from": "initial", "restart_limit": 2}
    probe = Probe(policy, iterations=2)
    problem = quadratic(3)
    result = minimize(probe, problem, np.random.default_rng(0), {"max_rollouts": 2001})
    assert len(probe.spaces) == 3 and result.info["starts"] == 3  # the first and 2 restarts
    assert result.rollouts == 1 + 3 * 20 + 2 * 5  # every start its 2 iterations, 2 screens
    for space in probe.spaces[1:]:
        assert not np.allclose(space.to_plan(np.zeros(3))[0], problem.init_mean)  # a draw


def test_the_result_is_the_best_of_all_starts():
    probe = Probe({"starts": 4, "screen": 60, "screen_scales": 3}, k=5)
    problem = quadratic(2)
    result = minimize(probe, problem, np.random.default_rng(1), {"max_rollouts": 1000})
    assert result.cost == pytest.approx(problem.value(result.theta))
    assert result.cost == pytest.approx(result.history["best"].min())


def test_a_budget_too_small_to_split_goes_to_one_start():
    probe = Probe({"starts": 3})
    result = minimize(probe, quadratic(4), np.random.default_rng(0), {"max_rollouts": 5})
    assert result.rollouts == 5 and probe.spent == [4]  # a share of 1 each: one start takes 4


def test_policy_errors_name_the_key():
    # the policy names its block's argument; the registry prefixes the group (test_bad_input)
    with pytest.raises(ValueError, match=r"^restarts\.starts: "):
        RestartPolicy.from_config({"starts": 0})
    with pytest.raises(ValueError, match=r"^restarts\.screns: unknown"):
        RestartPolicy.from_config({"screns": 10})
    with pytest.raises(ValueError, match=r"^restarts: expected a mapping"):
        RestartPolicy.from_config(3)
    with pytest.raises(ValueError, match=r"^restarts\.restart_from: "):
        RestartPolicy.from_config({"restart_from": "centre"})
    with pytest.raises(ValueError, match=r"^restarts\.restart_limit: "):
        RestartPolicy.from_config({"restart_limit": -1})


@pytest.mark.parametrize("option", ["cem", "pi2"])
def test_yaml_restarts_block_builds_the_policy(option):
    cfg = OmegaConf.load(CONF_DIR / "optimizer" / f"{option}.yaml")
    opt = instantiate(cfg, _convert_="all")
    assert opt.restarts == RestartPolicy.from_config(cfg.restarts)
    result = minimize(opt, quadratic(4), np.random.default_rng(0), budget={"max_rollouts": 400})
    assert result.rollouts <= 400
    assert result.info.get("starts", 0) >= 1
