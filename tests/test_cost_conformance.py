"""Cost conformance: every ``conf/cost/*.yaml`` and every plug-in cost goes through the same checks.

The options are ``conf/cost/`` plus the ``cost/`` YAMLs of the folders named by
``ACTIVESLAM_PLUGIN_DIRS`` (``tests/plugin_dirs.py``; default ``examples/plugins``, whose
``position_variance`` is written only to the public protocol). Each is built from its YAML and
checked through the planning problem exactly as the app uses it. No per-name branches: what
differs between costs (a symbolic form or not) is read from the cost itself
(:func:`activeslam.planning.costs.symbolic_uncertainty_of`).

Checks: the protocol (``cost(batch, scenario) -> CostTerms``, ``total (K,)``, the terms goal /
uncertainty / control, each ``(K,)``, finite on a normal batch); NaN and infinite covariances
give a ``+inf`` total (never NaN, never an elite); feasibility (a batch that crosses an obstacle's
safety circle, or its planning margin, is infeasible with a ``+inf`` total, the same as for the
paper's cost); the symbolic form agrees with the numeric one at sharp smoothing where it exists
and is refused naming the cost where it does not; a protocol-only cost runs end to end with cem
and random through ``activeslam.experiments.app.run`` and is refused by casadi and scp; a cost the
symbolic model cannot represent (a subclass with another uncertainty term) and an estimator it
does not model (the UKF) are refused, never silently substituted.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from compose_helpers import compose_cfg
from omegaconf import OmegaConf
from plugin_dirs import group_configs
from test_symbolic import CASES, SHARP, boundary_margins, plan

from activeslam.core.types import Belief, CostTerms
from activeslam.experiments.app import build, run
from activeslam.experiments.registry import instantiate_option, make
from activeslam.optimizers.cem import CrossEntropy
from activeslam.optimizers.runner import minimize
from activeslam.planning.costs import REQUIRED_TERMS, Cost, TerminalTrace, symbolic_uncertainty_of
from activeslam.planning.problem import PlanningProblem
from activeslam.planning.symbolic import SymbolicCore

COSTS = group_configs("cost")
#: the built-in gradient optimizers: they plan on the symbolic form
GRADIENT = ("casadi", "scp")
#: tiny horizon for the end-to-end runs (dt 0.25 s: 20 steps)
SHORT = ["scenario.duration_s=5"]
#: the reduced scale without the sampling optimizers' keys (the gradient optimizers lack them)
PLAIN = ["scenario.dt=0.25", "evaluation.runs=2", "output.figures=false"]


@pytest.fixture(params=list(COSTS), ids=str)
def option(request) -> str:
    return request.param


def cost_of(option: str, **overrides):
    cfg = OmegaConf.load(COSTS[option])
    for key, value in overrides.items():
        cfg[key] = value
    return instantiate_option("cost", cfg)


def problem_with(cost, scenario: str = "two_robot_obstacle", extra=()) -> PlanningProblem:
    base = build(compose_cfg([f"scenario={scenario}", *extra]))[1]
    return PlanningProblem(base.scenario, base.estimator, cost)


def plans(problem, K: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    thetas = problem.init_mean + problem.init_std * rng.standard_normal((K, problem.dim))
    return np.clip(thetas, problem.lower, problem.upper)


def feasible_batch(problem, K=4):
    """K noise-free rollouts that all keep out of every safety circle (and its margin)."""
    for seed in range(20):
        batch = problem.simulate(plans(problem, 3 * K, seed), None)
        ok = np.flatnonzero(batch.min_clearance > problem.scenario.safety_margin)
        if ok.size >= K:
            return _select(batch, ok[:K])
    raise AssertionError("no feasible plans drawn")


def _select(batch, idx):
    fields = {f.name: getattr(batch, f.name) for f in dataclasses.fields(batch)}
    out = {}
    for name, value in fields.items():
        if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == batch.K:
            out[name] = value[idx]
        else:
            out[name] = value
    out["final_belief"] = batch.final_belief[idx]
    return dataclasses.replace(batch, **out)


# ------------------------------------------------------------------ the protocol
def test_protocol_shapes_and_terms(option):
    cost = cost_of(option)
    assert callable(cost) and isinstance(getattr(cost, "name", None), str) and cost.name
    problem = problem_with(cost)
    batch = feasible_batch(problem)
    raw = cost(batch, problem.scenario)
    assert isinstance(raw, CostTerms) and raw.total.shape == (batch.K,)
    for term in REQUIRED_TERMS:
        assert raw.terms[term].shape == (batch.K,), term
    scored = problem.score(batch)
    assert scored.total.shape == (batch.K,) and scored.feasible.all()
    assert np.all(np.isfinite(scored.total))
    parts = sum(raw.terms[t] for t in REQUIRED_TERMS)
    np.testing.assert_allclose(scored.total, parts, rtol=1e-12)  # the total is the terms' sum
    out = problem.evaluate(plans(problem, 5, seed=3))  # through the counted entry point too
    assert out.total.shape == (5,) and set(REQUIRED_TERMS) <= set(out.terms)


def test_nan_and_inf_covariances_give_inf_never_nan(option):
    cost = cost_of(option)
    problem = problem_with(cost)
    batch = feasible_batch(problem)
    cov = batch.final_belief.cov.copy()
    cov[0] = np.nan
    cov[1, 0, 0] = np.inf
    poisoned = dataclasses.replace(batch, final_belief=Belief(batch.final_belief.mean, cov))
    scored = problem.score(poisoned)
    assert not np.any(np.isnan(scored.total))
    clean = problem.score(batch).total
    # a cost that reads the poisoned covariance must answer +inf; one that does not, its value
    for k in (0, 1):
        assert scored.total[k] == np.inf or scored.total[k] == clean[k]
    np.testing.assert_array_equal(scored.total[2:], clean[2:])
    # +inf is never an elite
    weights = make("optimizer", "cem", population=len(scored.total)).weights(
        np.where(np.isinf(scored.total), np.inf, scored.total)
    )
    assert np.all(weights[np.isinf(scored.total)] == 0)


def test_nan_uncertainty_term_is_inf_total_and_never_an_elite():
    class NaNUncertainty(Cost):
        name = "nan_uncertainty"

        def __call__(self, batch, scenario):
            terms = {t: np.zeros(batch.K) for t in REQUIRED_TERMS}
            terms["uncertainty"][::2] = np.nan
            return CostTerms(sum(terms.values()), terms)

    problem = problem_with(NaNUncertainty())
    scored = problem.score(feasible_batch(problem))
    assert np.all(scored.total[::2] == np.inf) and np.all(scored.total[1::2] == 0.0)
    weights = CrossEntropy(population=4, max_iterations=1).weights(scored.total)
    assert np.all(weights[::2] == 0)


def test_crossing_a_safety_circle_is_infeasible_with_inf_total(option):
    cost = cost_of(option)
    problem = problem_with(cost)
    sc = problem.scenario
    assert sc.obstacle_list and sc.safety_margin > 0
    batch = feasible_batch(problem)
    clearance = batch.min_clearance.copy()
    clearance[0] = -0.1  # inside the circle itself
    clearance[1] = 0.5 * sc.safety_margin  # outside the circle, inside the planning margin
    crossing = dataclasses.replace(batch, min_clearance=clearance)
    plan_terms = problem.score(crossing)
    assert list(plan_terms.feasible) == [False, False] + [True] * (batch.K - 2)
    assert np.all(plan_terms.total[:2] == np.inf) and np.all(np.isfinite(plan_terms.total[2:]))
    final = problem.score(crossing, margin=0.0)  # the final evaluation: the circle only
    assert list(final.feasible) == [False] + [True] * (batch.K - 1)
    assert final.total[0] == np.inf and np.isfinite(final.total[1])


def test_a_real_obstacle_crossing_rollout_is_infeasible(option):
    problem = problem_with(cost_of(option))
    sc = problem.scenario
    batch = problem.simulate(plans(problem, 64, seed=1), None, record=True)
    # decided here, from the recorded true positions (t_0 included), not by the rollout's own
    # min_clearance: the closest approach of any robot to any obstacle's circle
    xy = batch.recording.true_poses[..., :2]  # (K, N+1, R, 2)
    clearance = np.min(
        [
            np.linalg.norm(xy - o.center, axis=-1).min(axis=(1, 2)) - o.radius
            for o in sc.obstacle_list
        ],
        axis=0,
    )  # (K,)
    inside = clearance <= 0.0
    in_margin = (clearance > 0.0) & (clearance <= sc.safety_margin)
    clear = clearance > sc.safety_margin
    assert inside.any() and clear.any()  # the draw has both kinds
    scored = problem.score(batch)
    assert np.all(~scored.feasible[inside]) and np.all(scored.total[inside] == np.inf)
    assert np.all(~scored.feasible[in_margin]) and np.all(scored.total[in_margin] == np.inf)
    assert np.all(scored.feasible[clear]) and np.all(np.isfinite(scored.total[clear]))
    # the final evaluation's circle only (margin 0): the margin's plans become feasible
    final = problem.score(batch, margin=0.0)
    np.testing.assert_array_equal(final.feasible, ~inside)


# ------------------------------------------------------------ symbolic agreement
@pytest.mark.parametrize("over", [None, "poses"])
def test_symbolic_form_agrees_with_numeric_or_is_refused(option, over):
    cfg = OmegaConf.load(COSTS[option])
    if over is not None and "over" not in cfg:
        pytest.skip("the cost has no 'over' option")
    cost = cost_of(option, **({} if over is None else {"over": over}))
    scenario, _, seed = CASES[0]  # test_symbolic's plan away from every boundary
    problem = problem_with(cost, scenario)
    if symbolic_uncertainty_of(cost) is None:
        with pytest.raises(ValueError, match=rf"^cost: .*symbolic form of {type(cost).__name__}"):
            problem.symbolic()
        return
    theta = plan(problem, seed)
    range_margin, time_margin, _ = boundary_margins(problem, theta)
    assert range_margin > 5e-3 and time_margin > 5e-3
    got = problem.symbolic(SHARP).terms(theta)
    want = problem.evaluate(theta[None])
    for term in REQUIRED_TERMS:
        assert got[term] == pytest.approx(want.terms[term][0], rel=1e-8, abs=1e-9), term
    assert got["total"] == pytest.approx(want.total[0], rel=1e-8)


def test_log_det_gradient_matches_finite_differences():
    problem = problem_with(make("cost", "log_det"), "single_robot", SHORT)
    sym = problem.symbolic()
    theta = plan(problem, 5)
    _, grad = sym.cost_gradient_function(theta)
    grad = np.asarray(grad, float).ravel()
    for i in range(problem.dim):
        e = np.zeros(problem.dim)
        e[i] = 1e-6 * max(1.0, abs(theta[i]))
        fd = (float(sym.cost_function(theta + e)) - float(sym.cost_function(theta - e))) / (
            2 * e[i]
        )
        assert grad[i] == pytest.approx(fd, rel=1e-4, abs=1e-6 * np.abs(grad).max()), i


def test_over_poses_takes_the_robot_block():
    problem = problem_with(make("cost", "log_det", over="poses", w_logdet=1.0), "single_robot")
    batch = feasible_batch(problem, 2)
    R = problem.scenario.n_robots
    want = np.linalg.slogdet(batch.final_belief.cov[:, : 3 * R, : 3 * R])[1]
    got = problem.cost(batch, problem.scenario).terms["uncertainty"]
    np.testing.assert_allclose(got, want, rtol=1e-12)
    eig = make("cost", "max_eigenvalue", over="state", w_maxeig=1.0)(batch, problem.scenario)
    np.testing.assert_allclose(
        eig.terms["uncertainty"], np.linalg.eigvalsh(batch.final_belief.cov)[:, -1], rtol=1e-12
    )
    with pytest.raises(ValueError, match=r"^cost.over: "):
        make("cost", "log_det", over="robots")


# ------------------------------------------- plug-ins through every optimizer
def _cfg(cost_option: str, optimizer: str, extra=(), fast=True):
    cfg = compose_cfg(
        ["scenario=single_robot", f"optimizer={optimizer}", *SHORT, *extra]
        + ([] if fast else PLAIN),
        fast=fast,
    )
    cfg.cost = OmegaConf.load(COSTS[cost_option])
    return cfg


PROTOCOL_ONLY = [o for o in COSTS if o.endswith("position_variance")]


@pytest.mark.parametrize("optimizer", ["cem", "random"])
def test_protocol_only_cost_runs_end_to_end(tmp_path, optimizer):
    assert PROTOCOL_ONLY, "examples/plugins/cost/position_variance.yaml is missing"
    cost = cost_of(PROTOCOL_ONLY[0])
    assert not isinstance(cost, TerminalTrace) and symbolic_uncertainty_of(cost) is None
    row = run(
        _cfg(PROTOCOL_ONLY[0], optimizer, ["optimizer.max_iterations=2"]), tmp_path, verbose=False
    )
    assert row["status"] == "ok" and row["cost"] == "position_variance"
    assert np.isfinite(row["cost_total"]) and np.isfinite(row["cost_uncertainty"])
    assert (tmp_path / "result.parquet").is_file()


@pytest.mark.parametrize("optimizer", GRADIENT)
def test_gradient_optimizers_refuse_a_cost_without_symbolic_form(tmp_path, optimizer):
    with pytest.raises(ValueError, match=r"^cost: .*symbolic form of PositionVariance"):
        run(_cfg(PROTOCOL_ONLY[0], optimizer, fast=False), tmp_path, verbose=False)
    assert not (tmp_path / "result.parquet").exists()


@pytest.mark.parametrize("optimizer", GRADIENT)
def test_gradient_optimizers_refuse_a_trace_subclass_with_another_term(tmp_path, optimizer):
    class HalfTrace(TerminalTrace):  # inherits TerminalTrace's symbolic form, changes the term
        def uncertainty(self, batch, scenario):
            return 0.5 * super().uncertainty(batch, scenario)

    cfg = compose_cfg(
        ["scenario=single_robot", f"optimizer={optimizer}", *PLAIN, *SHORT], fast=False
    )
    scenario, problem, opt, _ = build(cfg)
    cost = HalfTrace(**{k: v for k, v in vars(problem.cost).items()})
    problem = PlanningProblem(scenario, problem.estimator, cost)
    with pytest.raises(ValueError, match=r"^cost: .*symbolic form of HalfTrace"):
        minimize(opt, problem, np.random.default_rng(0))


@pytest.mark.parametrize("optimizer", GRADIENT)
def test_gradient_optimizers_refuse_an_estimator_they_do_not_model(tmp_path, optimizer):
    cfg = compose_cfg(
        ["scenario=single_robot", "estimator=ukf", f"optimizer={optimizer}", *PLAIN, *SHORT],
        fast=False,
    )
    with pytest.raises(ValueError, match=r"^estimator: .*UKF"):
        run(cfg, tmp_path, verbose=False)


def test_symbolic_core_accepts_exactly_the_modelled_estimators():
    problem = problem_with(make("cost", "terminal_trace"), "single_robot", SHORT)
    for option in ("ekf", "joseph_ekf"):
        SymbolicCore(problem.scenario, problem.cost, estimator=make("estimator", option))
    from activeslam.estimators.ekf import EKF

    class TweakedEKF(EKF):
        pass

    with pytest.raises(ValueError, match=r"^estimator: .*TweakedEKF"):
        SymbolicCore(problem.scenario, problem.cost, estimator=TweakedEKF())


# ------------------------------------------------------------------ weights
def test_criterion_weights_follow_the_written_rule():
    """docs/costs.md: the same response to a uniform relative shrink of Sigma_T as terminal_trace's
    w_trace trace, at single_robot's initial plan (3 significant digits); terminal_trace's
    control and goal weights.
    """
    trace_cost = make("cost", "terminal_trace")
    problem = problem_with(trace_cost, "single_robot")
    cov = problem.simulate(problem.init_mean[None], None).final_belief.cov[0]
    scale = trace_cost.w_trace * np.trace(cov)
    rules = {
        "log_det": ("w_logdet", lambda S: scale / S.shape[0]),
        "max_eigenvalue": ("w_maxeig", lambda S: scale / np.linalg.eigvalsh(S)[-1]),
    }
    for option, (key, rule) in rules.items():
        cost = make("cost", option)
        S = cov if cost.over == "state" else cov[:3, :3]
        assert getattr(cost, key) == pytest.approx(float(f"{rule(S):.2e}"), rel=1e-12), option
        assert cost.control_weight == trace_cost.control_weight, option
        assert cost.goal_weight == trace_cost.goal_weight, option
