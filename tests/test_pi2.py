"""PI² specifics: the weights, the two exploration rules, argument checks.

What every optimizer must do (convergence, bounds, seeds, NaN, history) is checked by
``tests/test_optimizer_conformance.py`` on ``conf/optimizer/pi2.yaml``.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from activeslam.experiments.registry import CONF_DIR
from activeslam.optimizers.cem import CrossEntropy
from activeslam.optimizers.gaussian import GaussianSearch
from activeslam.optimizers.pi2 import PI2, pi2_weights
from activeslam.optimizers.problems import quadratic, rosenbrock
from activeslam.optimizers.runner import minimize


# ------------------------------------------------------------------ the weights
def test_weights_follow_the_range_normalised_exponential():
    costs = np.array([3.0, 1.0, 2.0, 5.0])
    h = 7.0
    expected = np.exp(-h * (costs - 1.0) / 4.0)
    np.testing.assert_allclose(pi2_weights(costs, h), expected / expected.sum(), rtol=1e-12)
    w = PI2(h=h).weights(costs)
    np.testing.assert_allclose(w, expected / expected.sum(), rtol=1e-12)
    # best over worst is exactly exp(h), whatever the cost scale and offset
    assert w[1] / w[3] == pytest.approx(np.exp(h), rel=1e-12)
    np.testing.assert_allclose(pi2_weights(1e6 * costs - 3e7, h), w, rtol=1e-12)


def test_larger_h_is_greedier():
    costs = np.linspace(0.0, 1.0, 20)
    soft, greedy = pi2_weights(costs, 2.0), pi2_weights(costs, 30.0)
    assert greedy[0] > soft[0] and greedy[-1] < soft[-1]
    np.testing.assert_allclose(
        pi2_weights(costs, 10.0), np.exp(-10 * costs) / np.exp(-10 * costs).sum(), rtol=1e-12
    )


def test_infinite_and_nan_costs_get_zero_weight_and_leave_the_range():
    costs = np.array([2.0, np.inf, 4.0, np.nan, 3.0])
    w = pi2_weights(costs, 10.0)
    assert w[1] == 0.0 and w[3] == 0.0
    finite = np.array([2.0, 4.0, 3.0])
    e = np.exp(-10.0 * (finite - 2.0) / 2.0)  # range of the finite costs only
    np.testing.assert_allclose(w[[0, 2, 4]], e / e.sum(), rtol=1e-12)
    assert w.sum() == pytest.approx(1.0)


def test_ties_give_uniform_weights():
    np.testing.assert_allclose(pi2_weights(np.full(5, 3.5), 10.0), np.full(5, 0.2))
    w = pi2_weights(np.array([1.0, np.inf, 1.0, np.nan]), 10.0)
    np.testing.assert_allclose(w, [0.5, 0.0, 0.5, 0.0])
    np.testing.assert_allclose(pi2_weights(np.array([7.0, np.inf]), 10.0), [1.0, 0.0])
    np.testing.assert_array_equal(pi2_weights(np.array([np.inf, np.nan]), 10.0), [0.0, 0.0])


def test_huge_cost_range_does_not_overflow():
    w = pi2_weights(np.array([-1e308, 1e308, 0.0]), 10.0)
    assert np.all(np.isfinite(w)) and w.sum() == pytest.approx(1.0)
    assert w[0] > w[2] > w[1]


def test_level_is_the_weighted_mean_cost_over_finite_costs():
    opt = PI2()
    costs = np.array([1.0, np.inf, 3.0])
    w = opt.weights(costs)
    gamma, elite_mean = opt.level(costs, w)
    assert gamma == pytest.approx(w[0] * 1.0 + w[2] * 3.0) and elite_mean == gamma


# ------------------------------------------------------------- exploration
def history(opt, problem, seed=0):
    return minimize(opt, problem, np.random.default_rng(seed)).history


def test_decay_shrinks_the_covariance_geometrically():
    problem = quadratic(6)
    # one start (restarts=None): the covariance rule of a single search, not the restarts'
    hist = history(
        PI2(
            population=10,
            exploration="decay",
            decay=0.8,
            max_iterations=12,
            std_floor=0.0,
            patience=100,
            restarts=None,
        ),
        problem,
    )
    # std_norm = sqrt(trace C) and C <- decay C: the ratio is sqrt(decay), whatever the samples
    ratios = hist["std_norm"].to_numpy()[1:] / hist["std_norm"].to_numpy()[:-1]
    np.testing.assert_allclose(ratios, np.sqrt(0.8), rtol=1e-12)
    first = np.sqrt(0.8 * problem.dim)  # the search starts from N(0, I) in the standardized space
    assert hist["std_norm"].iloc[0] == pytest.approx(first, rel=1e-12)


def test_decay_keeps_the_initial_shape_and_stops_at_the_floor():
    opt = PI2(
        population=8, exploration="decay", decay=0.5, std_floor=0.1, max_iterations=20, patience=100
    )
    init_std = np.array([1.0, 2.0, 0.5, 0.5])
    cov = np.diag(init_std**2)
    rng = np.random.default_rng(1)
    samples = rng.normal(size=(8, 4))
    w = opt.weights(rng.random(8))
    np.testing.assert_allclose(
        opt.update_cov(samples, w, samples[0], w @ samples, cov, 1), 0.5 * cov
    )
    hist = history(opt, rosenbrock(4))
    assert hist["std_norm"].iloc[-1] == pytest.approx(0.1 * np.sqrt(4), rel=1e-12)  # in z units


def test_decay_one_keeps_exploration_constant():
    hist = history(
        PI2(population=10, exploration="decay", decay=1.0, max_iterations=5, patience=100),
        quadratic(4),
    )
    np.testing.assert_allclose(hist["std_norm"], np.sqrt(4), rtol=1e-12)  # C = I throughout


@pytest.mark.parametrize("covariance", ["diagonal", "full"])
def test_adapt_refits_the_weighted_covariance_around_the_sampling_mean(covariance):
    opt = PI2(exploration="adapt", covariance=covariance, std_smoothing=0.25)
    rng = np.random.default_rng(3)
    mean = np.array([0.5, -1.0, 2.0])
    samples = mean + rng.normal(size=(12, 3)) * [1.0, 0.3, 2.0]
    w = opt.weights(rng.random(12))
    cov = np.diag([1.0, 0.09, 4.0])
    dev = samples - mean
    fit = (w[:, None] * dev).T @ dev
    if covariance == "diagonal":
        fit = np.diag(np.diag(fit))
    got = opt.update_cov(samples, w, mean, w @ samples, cov, 1)
    np.testing.assert_allclose(got, 0.25 * fit + 0.75 * cov, rtol=1e-12)


def covariances(opt, problem, seed=0):
    """Every covariance ``opt`` produced while minimising ``problem``."""
    seen = []
    rule = opt.update_cov

    def spy(*args):
        seen.append(rule(*args))
        return seen[-1]

    opt.update_cov = spy
    result = minimize(opt, problem, np.random.default_rng(seed))
    return result, seen


def correlation(cov):
    return cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1])


def test_adapt_learns_the_valley_direction_decay_does_not():
    # Rosenbrock's curved valley: the full refit turns strongly correlated along it
    # one start each (restarts=None): the covariance of a single search
    adapt = PI2(
        population=30,
        exploration="adapt",
        covariance="full",
        std_smoothing=0.3,
        max_iterations=40,
        patience=100,
        restarts=None,
    )
    result, covs = covariances(adapt, rosenbrock(2))
    assert result.cost < 0.1  # from 404
    assert max(abs(correlation(c)) for c in covs) > 0.9
    decay = PI2(population=30, exploration="decay", max_iterations=40, patience=100, restarts=None)
    _, covs = covariances(decay, rosenbrock(2))
    assert all(correlation(c) == 0.0 for c in covs)


def test_rank_deficient_full_refit_still_samples():
    # 4 samples in 6 dimensions, no smoothing: the refit is singular (Cholesky fails); the base
    # then samples through a symmetric square root instead of crashing
    opt = PI2(
        population=4,
        exploration="adapt",
        covariance="full",
        std_smoothing=1.0,
        std_floor=0.0,
        max_iterations=6,
        patience=100,
    )
    result, covs = covariances(opt, quadratic(6))
    assert np.linalg.matrix_rank(covs[0]) < 6
    assert result.iterations == 6 and np.isfinite(result.cost)


def test_pi2_and_cem_share_the_loop():
    # the two differ only in weights, level and the covariance rule
    for method in ("start", "ask", "tell"):
        assert getattr(PI2, method) is getattr(GaussianSearch, method)
        assert getattr(CrossEntropy, method) is getattr(GaussianSearch, method)
    assert issubclass(PI2, GaussianSearch)


def test_same_seed_same_result_in_both_modes():
    for exploration in ("decay", "adapt"):
        a = PI2(exploration=exploration, max_rollouts=300, max_iterations=None, population=15)
        b = PI2(exploration=exploration, max_rollouts=300, max_iterations=None, population=15)
        ra = minimize(a, rosenbrock(3), np.random.default_rng(5))
        rb = minimize(b, rosenbrock(3), np.random.default_rng(5))
        np.testing.assert_array_equal(ra.theta, rb.theta)


# ------------------------------------------------------------ argument checks
@pytest.mark.parametrize(
    "key, value",
    [
        ("h", 0.0),
        ("h", -1.0),
        ("h", np.inf),
        ("h", "ten"),
        ("decay", 0.0),
        ("decay", 1.5),
        ("decay", -0.1),
        ("decay", None),
        ("exploration", "cma"),
        ("exploration", 1),
        ("population", 1),
        ("population", 2.5),
        ("std_smoothing", 0.0),
        ("mean_smoothing", 2.0),
        ("std_floor", -1.0),
        ("tol", -1e-3),
        ("patience", 0),
        ("covariance", "sparse"),
        ("max_rollouts", 0),
        ("max_iterations", 1.5),
        ("max_wall_time_s", -1.0),
    ],
)
def test_bad_arguments_raise_naming_the_key(key, value):
    with pytest.raises(ValueError, match=rf"^{key}\b"):  # the argument; the app adds optimizer.
        PI2(**{key: value})


def test_no_budget_at_all_is_refused():
    # refused when it runs (the shared budget.* keys may still supply one)
    opt = PI2(max_iterations=None, max_rollouts=None, max_wall_time_s=None)
    with pytest.raises(ValueError, match="^budget: expected at least one of"):
        minimize(opt, rosenbrock(3), np.random.default_rng(0))
    result = minimize(opt, rosenbrock(3), np.random.default_rng(0), budget={"max_rollouts": 100})
    assert result.rollouts <= 100


def test_yaml_lists_every_argument_and_matches_the_class_defaults():
    cfg = OmegaConf.load(CONF_DIR / "optimizer" / "pi2.yaml")
    args = (
        set(inspect.signature(PI2.__init__).parameters)
        | set(inspect.signature(GaussianSearch.__init__).parameters)
    ) - {"self", "kwargs"}
    assert set(cfg) - {"_target_"} == args
    from_yaml = instantiate(cfg, _convert_="all")
    assert isinstance(from_yaml, PI2)
    assert repr(from_yaml) == repr(PI2(max_iterations=cfg.max_iterations))
