"""The checks shipped in ``activeslam.testing``: every registered option passes them, the
tutorial's plug-ins pass them, and each fails a deliberately broken variant.

The options are every YAML of ``conf/<group>/`` and of the plug-in folders named by
``ACTIVESLAM_PLUGIN_DIRS`` (``tests/plugin_dirs.py``), so a new option is checked with no edit
here. Known failures are data (``FLOOR_KNOWN_FAILURES``), never branches in a test.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf
from plugin_dirs import group_configs

from activeslam.core.types import CostTerms
from activeslam.experiments.registry import instantiate_option, make
from activeslam.optimizers.gaussian import GaussianSearch
from activeslam.testing import check_cost, check_estimator, check_floor, check_optimizer
from activeslam.testing.optimizers import floor_problem

PLUGINS = Path(__file__).resolve().parents[1] / "examples" / "plugins"
OPTIMIZERS = group_configs("optimizer")
ESTIMATORS = group_configs("estimator")
COSTS = group_configs("cost")
#: built-ins that are worse than ``random`` at the floor check's budget: the reason, and whether
#: the check runs (strict: a fixed one fails here until it is removed); none since scp and
#: torch_adam start from a screen (docs/decisions.md, 2026-12-25)
FLOOR_KNOWN_FAILURES: dict[str, tuple[str, bool]] = {}


def _build(group: str, configs: dict, option: str):
    if str(PLUGINS) not in sys.path:
        sys.path.insert(0, str(PLUGINS))
    return instantiate_option(group, OmegaConf.load(configs[option]))


@pytest.fixture(scope="module")
def planning():
    return floor_problem()


@pytest.mark.parametrize("option", list(OPTIMIZERS))
def test_every_optimizer_passes_check_optimizer(option):
    check_optimizer(_build("optimizer", OPTIMIZERS, option), floor=False)


@pytest.mark.slow
@pytest.mark.parametrize(
    "option",
    [
        pytest.param(
            o,
            marks=pytest.mark.xfail(
                reason=FLOOR_KNOWN_FAILURES[o][0], run=FLOOR_KNOWN_FAILURES[o][1], strict=True
            ),
        )
        if o in FLOOR_KNOWN_FAILURES
        else o
        for o in OPTIMIZERS
    ],
)
def test_every_optimizer_passes_the_floor_check(option, planning):
    check_floor(_build("optimizer", OPTIMIZERS, option), planning)


@pytest.mark.parametrize("option", list(ESTIMATORS))
def test_every_estimator_passes_check_estimator(option):
    check_estimator(_build("estimator", ESTIMATORS, option))


@pytest.mark.parametrize("option", list(COSTS))
def test_every_cost_passes_check_cost(option):
    check_cost(_build("cost", COSTS, option))


# ---------------------------------------------------------------- negative controls
class PlanCoordinates:
    """Unfair: draws ``N(init_mean, init_std^2)`` in the plan's own coordinates (what a sampler
    written against the problem's raw ``init_std`` did), mapped into the space.
    """

    def __init__(self, problem, k=20):
        self.problem, self.k = problem, k

    def start(self, space, rng):
        self.space = space

    def ask(self, rng):
        p = self.problem
        return self.space.from_plan(p.init_mean + p.init_std * rng.standard_normal((self.k, p.dim)))

    def tell(self, z, costs):
        return None


def test_the_floor_check_fails_a_sampler_that_ignores_the_space(planning):
    with pytest.raises(AssertionError, match=r"^check_optimizer: floor: .*worse than random"):
        check_floor(PlanCoordinates(planning), planning)


def test_check_optimizer_fails_a_search_that_keeps_the_worst_plans():
    class WorstElites(GaussianSearch):
        name = "worst"

        def weights(self, costs):
            finite = np.isfinite(costs)
            order = np.argsort(np.where(finite, costs, -np.inf))[::-1][:5]  # the worst five
            w = np.zeros(costs.shape[0])
            w[order] = 1 / 5
            return w

        def level(self, costs, weights):
            return float(costs[weights > 0].max()), float(costs[weights > 0].mean())

    with pytest.raises(AssertionError, match=r"^check_optimizer: improves"):
        check_optimizer(WorstElites(population=20), floor=False)


def test_check_estimator_fails_a_filter_that_mutates_or_is_inexact():
    base = make("estimator", "ekf")

    class Mutating(type(base)):
        def predict(self, belief, system, u):
            out = super().predict(belief, system, u)
            belief.cov[...] *= 1.0 + 1e-9
            return out

    class Inflating(type(base)):
        def predict(self, belief, system, u):
            out = super().predict(belief, system, u)
            return type(out)(out.mean, 1.01 * out.cov)

    with pytest.raises(AssertionError, match=r"^check_estimator: no_mutation"):
        check_estimator(Mutating(), exact=False)
    with pytest.raises(AssertionError, match=r"^check_estimator: linear_exact"):
        check_estimator(Inflating())
    check_estimator(Inflating(), exact=False)


def test_check_cost_fails_a_cost_whose_total_is_not_its_terms_or_nan():
    good = make("cost", "terminal_trace")

    class Doubled(type(good)):
        def __call__(self, batch, scenario):
            terms = super().__call__(batch, scenario)
            return CostTerms(2 * terms.total, terms.terms, terms.feasible)

    with pytest.raises(AssertionError, match=r"^check_cost: protocol: the total is not"):
        check_cost(
            Doubled(
                w_trace=good.w_trace,
                control_weight=good.control_weight,
                goal_weight=good.goal_weight,
            )
        )
    with pytest.raises(AssertionError, match=r"^check_cost: protocol: returned a dict"):
        check_cost(lambda batch, scenario: {"total": np.zeros(batch.K)})


def test_the_tutorial_plugins_pass_their_checks(planning):
    _build("optimizer", OPTIMIZERS, "plugins/random_search")
    from fading_ekf import FadingEKF
    from position_variance import PositionVariance
    from random_search import RandomSearch

    check_optimizer(RandomSearch(), floor=False)
    check_floor(RandomSearch(), planning)
    check_estimator(FadingEKF())
    check_estimator(FadingEKF(alpha=1.02), exact=False)
    with pytest.raises(AssertionError, match=r"^check_estimator: linear_exact"):
        check_estimator(FadingEKF(alpha=1.02))
    check_cost(PositionVariance(w_position=1.0e5, control_weight=10.0))
