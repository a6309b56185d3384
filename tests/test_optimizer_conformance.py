"""Optimizer conformance: every ``conf/optimizer/*.yaml`` goes through the same checks.

No per-name branches: an optimizer is built from its YAML with a common rollout budget
(``max_rollouts``), run through the runner's ``minimize`` as the app runs it, and must
converge on a bounded quadratic and Rosenbrock function (a baseline that declares
``converges = False`` must instead return the best plan it evaluated and improve on the start),
keep every evaluated plan inside the bounds, be deterministic under a seed, never return a plan
worse than its starting mean, survive NaN and infinite costs from part of a population and
batches in which every plan is infeasible, honour ``max_iterations``, ``max_wall_time_s`` and
the shared ``budget.*`` keys, refuse a budget smaller than one iteration naming the key, and
report the common history columns.

Besides ``conf/optimizer/`` the suite checks every optimizer YAML in the plug-in folders named by
``ACTIVESLAM_PLUGIN_DIRS`` (``tests/plugin_dirs.py``: the same folders a user passes with
``--config-dir``; default ``examples/plugins``; a folder that does not exist is an error):
``ACTIVESLAM_PLUGIN_DIRS=~/my_conf python -m pytest tests/test_optimizer_conformance.py``.
"""

from __future__ import annotations

import fake_clock
import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf
from plugin_dirs import group_configs

from activeslam.experiments.registry import instantiate_option
from activeslam.optimizers.base import HISTORY_COLUMNS, Optimizer, OptimizeResult
from activeslam.optimizers.problems import quadratic, rosenbrock
from activeslam.optimizers.runner import minimize as run_any
from activeslam.planning.costs import CostTerms

BUDGET = 3000  # rollouts, the same for every optimizer
CONFIGS = group_configs("optimizer")


def build(option: str, **overrides) -> Optimizer:
    cfg = OmegaConf.load(CONFIGS[option])
    cfg.max_rollouts = overrides.pop("max_rollouts", BUDGET)
    cfg.max_iterations = None  # the rollout budget is the common limit
    for key, value in overrides.items():
        cfg[key] = value
    return instantiate_option("optimizer", cfg)  # as the app builds it


@pytest.fixture(params=list(CONFIGS))
def option(request):
    return request.param


class Recorder:
    """Wraps a problem: records every evaluated plan; optionally poisons part of them."""

    def __init__(self, problem, poison: bool = False):
        self.inner, self.poison, self.seen = problem, poison, []
        for key in ("lower", "upper", "init_mean", "init_std", "dim", "optimum"):
            setattr(self, key, getattr(problem, key))

    @property
    def rollouts(self):
        return self.inner.rollouts

    def symbolic(self, sharpness=None):
        return self.inner.symbolic(sharpness)

    def value(self, theta):
        return self.inner.value(theta)

    def evaluate(self, thetas, rng=None) -> CostTerms:
        thetas = np.atleast_2d(thetas)
        self.seen.append(np.array(thetas, copy=True))
        terms = self.inner.evaluate(thetas, rng)
        total = terms.total.copy()
        if self.poison:  # NaN on one side of the box, +inf in another corner
            total[thetas[:, 0] > 1.2] = np.nan
            total[thetas[:, 1] < -1.2] = np.inf
        return CostTerms(total, terms.terms, np.isfinite(total))


def minimize(option, problem, seed=0, budget=None, **overrides) -> OptimizeResult:
    return run_any(build(option, **overrides), problem, np.random.default_rng(seed), budget=budget)


def converges(option) -> bool:
    return bool(getattr(build(option), "converges", True))


def test_converges_on_bounded_quadratic(option):
    problem = Recorder(quadratic(8))
    start = problem.value(problem.init_mean)
    result = minimize(option, problem)
    assert result.cost == pytest.approx(problem.value(result.theta), rel=1e-9, abs=1e-12)
    if converges(option):
        assert problem.value(result.theta) < 1e-3 * start
        assert np.linalg.norm(result.theta - problem.optimum) < 0.05
    else:  # a baseline: the best plan it evaluated, better than the start
        seen = np.concatenate(problem.seen)
        assert result.cost == pytest.approx(min(problem.value(t) for t in seen), rel=1e-12)
        assert result.cost < start


def test_converges_on_bounded_rosenbrock(option):
    """Measured at this budget on seeds 100-123 (none of them used to tune an optimizer): every
    converging optimizer ends on the valley floor, ``|theta_2 - theta_1^2| <= 0.0034``, on the
    optimum's side of it, ``theta_1 >= 0.54``; casadi, scp and pi2 reach ``f < 1e-7``,
    torch_adam ``f <= 0.016``, cem ``f <= 0.11`` (median 1.6e-3) and the paper's plain
    cross-entropy (cem_paper), which stalls along the valley, ``0.05 <= f <= 0.21``. The bounds
    below leave about 1.5x of margin on the worst of them; the valley bound alone rejects a plan
    a sample's width off the floor (``100 (theta_2 - theta_1^2)^2`` is then ~0.4, which the
    former bound ``f < 1e-3 start = 0.404`` let through).
    """
    problem = rosenbrock(2)
    start = problem.value(problem.init_mean)  # 404, on the far side of the curved valley
    result = minimize(option, problem, seed=100)
    theta = result.theta
    if converges(option):
        assert problem.value(theta) < 0.3
        assert abs(theta[1] - theta[0] ** 2) < 0.01  # on the valley floor
        assert theta[0] > 0.3  # crossed to the optimum's side (it started at theta_1 = -1)
        assert np.linalg.norm(theta - problem.optimum) < 1.0  # started 2.83 away
    else:
        assert problem.value(theta) < start


@pytest.mark.parametrize("seed", [20, 23])
def test_moves_the_search_towards_a_distant_optimum_on_a_small_budget(option, seed):
    """The search must go where the costs are low, not merely keep the best draw.

    The start mean (1.8, ...) is 1-2.3 from the quadratic's optimum, four start deviations away,
    so draws around the start improve on it only a little (the best of random's 800 draws:
    ``f >= 0.09 start``). Measured on seeds 20-29 at 800 rollouts: every converging optimizer's
    best plan is below ``0.04 start`` (cmaes; the others below ``0.01 start``) and the median
    cost of its last batch below ``0.04 start``; a cross-entropy or PI² that weights the worst
    plans (elites chosen from the top of the costs, or a soft-max with its sign flipped) keeps
    a best plan of ``0.017 start`` or more, and a last batch whose median is above
    ``1.1 start``: it walks away. The last batch is the decisive check.
    """
    problem = quadratic(4)
    problem.init_mean = np.full(4, 1.8)
    start = problem.value(problem.init_mean)
    result = minimize(option, problem, seed=seed, max_rollouts=800)
    best = problem.value(result.theta)
    if not converges(option):  # a baseline: a clear improvement by its draws alone
        assert best < 0.5 * start
        return
    assert best < 0.1 * start
    if result.population is not None and len(result.population) > 1:
        last = np.median([problem.value(theta) for theta in result.population])
        assert last < 0.25 * start


def test_respects_bounds_and_budget(option):
    problem = Recorder(quadratic(6))
    # shift the optimum outside the box: the answer lies on the bound
    problem.lower = np.full(6, 0.0)
    problem.inner.lower = problem.lower
    result = minimize(option, problem, max_rollouts=800)
    seen = np.concatenate(problem.seen)
    assert np.all(seen >= problem.lower - 1e-12) and np.all(seen <= problem.upper + 1e-12)
    assert np.all(result.theta >= problem.lower) and np.all(result.theta <= problem.upper)
    assert result.rollouts <= 800
    # every numeric evaluation is charged (gradient methods also charge their symbolic work)
    assert result.rollouts >= sum(len(batch) for batch in problem.seen)
    # the answer lies on the bound: the box's optimum is the unconstrained one clipped to it (a
    # separable quadratic), its first two coordinates (centres -0.5, -0.24) at the bound 0.
    # Measured on seeds 30-35: every converging optimizer ends within 0.19 of the bound on
    # them (cem_paper; the others within 0.06) and below 0.05 of the start's cost
    boxed = np.clip(problem.optimum, problem.lower, problem.upper)
    on_bound = boxed == problem.lower
    assert on_bound.sum() == 2
    if converges(option):
        assert np.all(result.theta[on_bound] - problem.lower[on_bound] < 0.3)
        assert problem.value(result.theta) < 0.1 * problem.value(problem.init_mean)
    else:
        assert problem.value(result.theta) < problem.value(problem.init_mean)


def test_same_seed_same_result(option):
    a = minimize(option, rosenbrock(4), seed=7, max_rollouts=600)
    b = minimize(option, rosenbrock(4), seed=7, max_rollouts=600)
    np.testing.assert_array_equal(a.theta, b.theta)
    assert a.cost == b.cost and a.rollouts == b.rollouts


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_never_worse_than_start_mean(option, seed):
    problem = rosenbrock(4)
    problem.init_mean = np.array([0.9, 0.8, 0.65, 0.4])  # near the valley: hard to improve on
    result = minimize(option, problem, seed=seed, max_rollouts=150)
    assert result.cost <= problem.value(problem.init_mean) + 1e-12


def test_survives_nan_and_infinite_costs(option):
    problem = Recorder(quadratic(6), poison=True)
    result = minimize(option, problem, max_rollouts=1500)
    assert np.isfinite(result.cost)
    assert result.theta[0] <= 1.2 and result.theta[1] >= -1.2
    if converges(option):
        assert problem.value(result.theta) < 0.1 * problem.value(problem.init_mean)
    else:
        assert problem.value(result.theta) < problem.value(problem.init_mean)


class Infeasible(Recorder):
    """Every plan of the first ``n_batches`` batches (after the start plan) is infeasible."""

    def __init__(self, problem, n_batches: int):
        super().__init__(problem)
        self.n_batches = n_batches

    def evaluate(self, thetas, rng=None) -> CostTerms:
        terms = super().evaluate(thetas, rng)
        if len(self.seen) > 1 and len(self.seen) <= 1 + self.n_batches:
            total = np.full(len(terms.total), np.inf)
            return CostTerms(total, terms.terms, np.zeros(len(total), bool))
        return terms


@pytest.mark.parametrize("n_batches", [2, 10**9])
def test_survives_batches_where_every_plan_is_infeasible(option, n_batches):
    problem = Infeasible(quadratic(4), n_batches)
    start = problem.value(problem.init_mean)
    result = minimize(option, problem, max_rollouts=400)
    assert np.isfinite(result.cost) and result.rollouts <= 400
    assert result.cost <= start + 1e-12
    if n_batches > 100:  # nothing but the start was feasible: the start is the answer
        np.testing.assert_array_equal(result.theta, problem.init_mean)


def test_honours_max_iterations(option):
    result = minimize(option, quadratic(4), max_rollouts=None, max_iterations=3)
    assert 1 <= result.iterations <= 3 and len(result.history) == result.iterations
    assert result.status in ("max_iterations", "converged") or result.status.startswith("ipopt")


#: the fake clock's limit and what one evaluated batch costs on it (exact binary fractions)
WALL_LIMIT_S, TICK_S = 1.0, 0.25


def _check_stopped_by_the_clock(result, problem):
    """Stopped by ``max_wall_time`` within one batch of the limit, never past it; the result's
    wall time is the fake clock's (it moved only in the evaluations).
    """
    allowed = int(WALL_LIMIT_S / TICK_S)  # batches that fit before the limit (the start included)
    assert result.status == "max_wall_time"
    # never an evaluation after the limit; a cooperative optimizer may stop one batch early
    assert allowed - 1 <= len(problem.seen) <= allowed
    assert result.wall_time_s == TICK_S * len(problem.seen)
    assert result.iterations >= 1


def test_honours_max_wall_time(option, monkeypatch):
    clock = fake_clock.install(monkeypatch)
    problem = fake_clock.Ticking(quadratic(4), clock, TICK_S)
    result = minimize(
        option, problem, max_rollouts=None, max_iterations=None, max_wall_time_s=WALL_LIMIT_S
    )
    _check_stopped_by_the_clock(result, problem)


def test_shared_budget_keys_override_the_optimizers(option, monkeypatch):
    problem = Recorder(quadratic(4))
    result = minimize(option, problem, budget={"max_rollouts": 300, "max_iterations": None})
    assert result.rollouts <= 300 < BUDGET  # the YAML's max_rollouts (BUDGET) is overridden
    assert result.rollouts >= sum(len(batch) for batch in problem.seen)
    few = minimize(option, quadratic(4), max_rollouts=None, budget={"max_iterations": 2})
    assert 1 <= few.iterations <= 2
    clock = fake_clock.install(monkeypatch)
    ticking = fake_clock.Ticking(quadratic(4), clock, TICK_S)
    timed = minimize(option, ticking, max_rollouts=None, budget={"max_wall_time_s": WALL_LIMIT_S})
    _check_stopped_by_the_clock(timed, ticking)


def test_budget_below_one_iteration_names_the_key(option):
    opt, rng = build(option), np.random.default_rng(0)
    too_small = 1  # the start plan alone: no iteration is left
    with pytest.raises(ValueError, match=r"^budget\.max_rollouts: "):
        run_any(opt, quadratic(4), rng, budget={"max_rollouts": too_small})
    with pytest.raises(ValueError, match=r"^optimizer\.max_rollouts: "):
        run_any(build(option, max_rollouts=too_small), quadratic(4), rng)
    with pytest.raises(ValueError, match=r"^budget\.max_rolouts: unknown"):
        run_any(opt, quadratic(4), rng, budget={"max_rolouts": 100})


def test_reports_history_with_common_columns(option):
    result = minimize(option, quadratic(4), max_rollouts=400)
    assert isinstance(result.history, pd.DataFrame) and len(result.history) >= 1
    assert set(HISTORY_COLUMNS) <= set(result.history.columns)
    assert result.history["rollouts"].is_monotonic_increasing
    assert result.history["rollouts"].iloc[-1] <= result.rollouts
    assert result.iterations == len(result.history)
    assert result.wall_time_s > 0 and isinstance(result.status, str) and result.status
    # the common columns are the base's, first, with one meaning for every optimizer
    hist = result.history
    assert list(hist.columns[: len(HISTORY_COLUMNS)]) == list(HISTORY_COLUMNS)
    assert list(hist["iteration"]) == list(range(1, len(hist) + 1))
    assert hist["best"].is_monotonic_decreasing and hist["best"].iloc[-1] >= result.cost
    assert hist["wall_time_s"].is_monotonic_increasing
    assert hist["wall_time_s"].iloc[-1] <= result.wall_time_s
    fraction = hist["feasible_fraction"].dropna()
    assert ((fraction >= 0) & (fraction <= 1)).all()
