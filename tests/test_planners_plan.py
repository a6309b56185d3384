"""Planners that plan (issue 8, item 3), at test scale, built from the shipped YAMLs.

* Cross-entropy never declares convergence while its spread is still close to the initial one
  (the paper's rule, ``cem_paper``, does: that is why the default differs).
* On a paper preset at the reduced profile, cross-entropy and PI² beat ``random`` (the best of
  the same number of draws from the same start distribution) at equal budget. The full claim
  (10 seeds, Monte Carlo cost, the gap to the best known plan) is the paper study's
  (``studies/paper/run.py optimizers``); this is its quick guard.
"""

from __future__ import annotations

import numpy as np
import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf
from plugin_dirs import group_configs

from activeslam.optimizers.problems import FunctionProblem

CONFIGS = group_configs("optimizer")


def build(option: str, **overrides):
    cfg = OmegaConf.load(CONFIGS[option])
    for key, value in overrides.items():
        cfg[key] = value
    return instantiate(cfg, _convert_="all")


def flat(dim: int = 6) -> FunctionProblem:
    """A constant cost: no iteration ever improves, so only the spread rule can stop a search."""
    return FunctionProblem(
        "flat",
        lambda theta: 1.0 + 0.0 * theta[0],
        -np.ones(dim) * 5,
        np.ones(dim) * 5,
        np.zeros(dim),
        np.full(dim, 0.5),
        np.zeros(dim),
    )


def test_cross_entropy_does_not_converge_while_wide():
    problem = flat()
    std_norm0 = float(np.linalg.norm(problem.init_std))
    opt = build("cem", restarts=None, max_iterations=None, max_rollouts=900)
    result = opt.run(problem, np.random.default_rng(0))
    final = result.history["std_norm"].iloc[-1]
    if result.status == "converged":
        assert final <= opt.converge_std_ratio * std_norm0 + 1e-12
    else:
        assert result.status == "max_rollouts"
    # the paper's rule stops on a stalled level whatever the spread: after `patience` iterations
    paper = build("cem_paper", max_iterations=None, max_rollouts=3000)
    result = paper.run(problem, np.random.default_rng(0))
    assert result.status == "converged"
    assert result.iterations <= paper.patience + 1
    assert result.history["std_norm"].iloc[-1] > 0.5 * std_norm0


@pytest.fixture(scope="module")
def fig2_meet():
    """The fig2_meet preset at the reduced profile, composed as the app composes it."""
    from pathlib import Path

    from hydra import compose, initialize_config_dir

    from activeslam.experiments.app import build as build_app

    conf = Path(__file__).resolve().parents[1] / "conf"

    def make(option: str):
        with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
            cfg = compose(
                "config",
                overrides=["experiment=fig2_meet", "profile=reduced", f"optimizer={option}"],
            )
        _, problem, opt, _ = build_app(cfg)
        return problem, opt

    return make


BUDGET = 400  # rollouts: a small equal budget for every method
SEEDS = (0, 1)


def test_samplers_beat_random_at_equal_budget(fig2_meet):
    costs = {}
    for option in ("random", "cem", "pi2"):
        costs[option] = []
        for seed in SEEDS:
            problem, opt = fig2_meet(option)
            result = opt.run(problem, np.random.default_rng(seed), budget={"max_rollouts": BUDGET})
            assert result.rollouts <= BUDGET
            costs[option].append(result.cost)
    random_cost = np.array(costs["random"])
    for option in ("cem", "pi2"):
        # lower on every seed, by a clear margin on average (measured margins are several
        # times this; see the study's report)
        assert np.all(np.array(costs[option]) < random_cost), (option, costs)
        assert np.mean(random_cost - np.array(costs[option])) > 0.02, (option, costs)
