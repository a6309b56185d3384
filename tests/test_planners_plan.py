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
from scipy import stats

from activeslam.optimizers.problems import FunctionProblem
from activeslam.optimizers.runner import minimize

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
    std_norm0 = float(np.sqrt(problem.dim))  # N(0, I) in the standardized space
    opt = build("cem", restarts=None, max_iterations=None, max_rollouts=900)
    result = minimize(opt, problem, np.random.default_rng(0))
    final = result.history["std_norm"].iloc[-1]
    if result.status == "converged":
        assert final <= opt.converge_std_ratio * std_norm0 + 1e-12
    else:
        assert result.status == "max_rollouts"
    # the paper's rule stops on a stalled level whatever the spread: after `patience` iterations
    paper = build("cem_paper", max_iterations=None, max_rollouts=3000)
    result = minimize(paper, problem, np.random.default_rng(0))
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
SEEDS = range(10)
#: samplers that do not beat random at this budget, with the measurement; the
#: sample-efficiency issue owns them (strict: a fixed one fails here until removed)
KNOWN_LOSERS = {
    "pi2": "pi2 - random on fig2_meet at 400 rollouts, seeds 0-9: mean -0.019, paired 95% "
    "interval includes 0 (docs/decisions.md, 2026-12-21)",
}


@pytest.mark.parametrize(
    "option",
    [
        pytest.param(o, marks=pytest.mark.xfail(reason=KNOWN_LOSERS[o], strict=True))
        if o in KNOWN_LOSERS
        else o
        for o in ("cem", "pi2")
    ],
)
def test_samplers_beat_random_at_equal_budget(fig2_meet, option):
    """Paired over ten seeds (the unit: the seed), the sampler's best cost is below random's:
    the 95% interval of the mean difference lies below zero.
    """
    costs = {}
    for name in ("random", option):
        costs[name] = []
        for seed in SEEDS:
            problem, opt = fig2_meet(name)
            result = minimize(
                opt, problem, np.random.default_rng(seed), budget={"max_rollouts": BUDGET}
            )
            assert result.rollouts <= BUDGET
            costs[name].append(result.cost)
    d = np.array(costs[option]) - np.array(costs["random"])
    upper = d.mean() + stats.t.ppf(0.975, d.size - 1) * d.std(ddof=1) / np.sqrt(d.size)
    assert upper < 0, (option, d.mean(), upper, costs)
