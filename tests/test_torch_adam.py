"""The batched gradient planner (optimizers/torch_adam.py) and its torch smoothed rollout.

The torch rollout (activeslam/rollout/smoothed.py) must be the CasADi one
(activeslam/planning/symbolic.py) for K plans at once: the same smoothed cost terms, final
covariance and gradient (autograd against CasADi's reverse mode), and the same clearance
constraints (as a squared shortfall). Short
horizons keep it fast. The optimizer's generic behaviour (convergence, bounds, budgets, NaN,
determinism) is the optimizer conformance suite's, which picks up conf/optimizer/torch_adam.yaml.
"""

from __future__ import annotations

import numpy as np
import pytest
from compose_helpers import compose_cfg
from test_symbolic import plan, problem_for

from activeslam.experiments.app import build
from activeslam.optimizers.runner import minimize
from activeslam.planning.costs import TerminalTrace
from activeslam.rollout.smoothed import rollout

torch = pytest.importorskip("torch")

SHORT = ["scenario.duration_s=10"]  # 40 steps of 0.25 s


def adam_cfg(extra=()):
    """The app's config with optimizer=torch_adam at reduced scale (no population to shrink)."""
    return compose_cfg(
        ["optimizer=torch_adam", "scenario.dt=0.25", "evaluation.runs=4", *SHORT, *extra],
        fast=False,
    )


def _torch_terms(sym, thetas):
    T = torch.tensor(thetas, dtype=torch.float64, requires_grad=True)
    total, violation, terms = rollout(sym.core, T, sym.sharpness, sym.time_sharpness)
    total.sum().backward()
    return total.detach().numpy(), violation.detach().numpy(), terms, T.grad.numpy()


@pytest.mark.parametrize(
    "scenario,cost",
    [
        ("single_robot", "terminal_trace"),
        ("two_robot_landmarks", "log_det"),
        ("two_robot_no_landmarks", "information_gain"),
    ],
)
def test_torch_rollout_equals_the_casadi_rollout(scenario, cost):
    problem = problem_for(scenario, cost, SHORT)
    sym = problem.symbolic()
    thetas = np.stack([plan(problem, s) for s in range(3)])
    total, _, terms, grad = _torch_terms(sym, thetas)
    for i, theta in enumerate(thetas):
        want = sym.terms(theta)
        _, g = sym.cost_gradient_function(theta)
        g = np.asarray(g, float).ravel()
        assert total[i] == pytest.approx(want["total"], rel=1e-10)
        for key in ("goal", "uncertainty", "control", "information_gain"):
            assert float(terms[key][i].detach()) == pytest.approx(
                want[key], rel=1e-10, abs=1e-12
            ), key
        np.testing.assert_allclose(
            terms["cov"][i].detach().numpy(), want["cov"], rtol=1e-10, atol=1e-15
        )
        np.testing.assert_allclose(grad[i], g, rtol=1e-8, atol=1e-10 * np.abs(g).max())


@pytest.mark.parametrize(
    "sensing,skip_below", [("smoothstep", 1e-12), ("sigmoid", 0.0), ("sigmoid", 0.5)]
)
def test_torch_rollout_follows_the_cores_sensing_weight_and_skipping(sensing, skip_below):
    """Both loops call the same step functions (activeslam/rollout/smoothed.py) with the core's
    options: the compact-support weight, every sighting applied (skip_below = 0), and a coarse
    threshold that drops every sighting weighted below one half.
    """
    from activeslam.planning.symbolic import SymbolicCore, build_symbolic

    problem = problem_for("two_robot_landmarks", "terminal_trace", SHORT)
    core = SymbolicCore(problem.scenario, problem.cost, sensing=sensing, skip_below=skip_below)
    sym = build_symbolic(problem.scenario, problem.cost, core=core)
    thetas = np.stack([plan(problem, s) for s in range(2)])
    total, _, terms, _ = _torch_terms(sym, thetas)
    for i, theta in enumerate(thetas):
        want = sym.terms(theta)
        assert total[i] == pytest.approx(want["total"], rel=1e-10)
        np.testing.assert_allclose(
            terms["cov"][i].detach().numpy(), want["cov"], rtol=1e-10, atol=1e-15
        )


def test_torch_violation_is_the_casadi_clearance_shortfall():
    problem = problem_for("two_robot_obstacle", "terminal_trace")
    sym = problem.symbolic()
    thetas = np.stack([plan(problem, s) for s in (4, 14)])
    _, violation, _, _ = _torch_terms(sym, thetas)
    for i, theta in enumerate(thetas):
        g = np.asarray(sym.constraint_function(theta), float).ravel()
        want = float((np.clip(sym.lbg - g, 0.0, None) ** 2).sum())
        assert violation[i] == pytest.approx(want, rel=1e-10, abs=1e-14)


def test_a_casadi_only_cost_is_refused_naming_the_cost():
    class CasadiTrace(TerminalTrace):
        def uncertainty(self, batch, scenario):
            return super().uncertainty(batch, scenario)

        def symbolic_uncertainty(self, cov, information_gain, scenario):
            import casadi as ca

            return ca.trace(cov)

    problem = problem_for("single_robot", extra=SHORT)
    problem.cost = CasadiTrace(w_trace=1.0, control_weight=1.0, goal_weight=1.0)
    sym = problem.symbolic()
    with pytest.raises(ValueError, match=r"^cost: CasadiTrace\.symbolic_uncertainty"):
        sym.torch_cost(torch.tensor(plan(problem, 0)[None]))


def test_torch_adam_runs_from_the_config_and_never_ends_worse_than_the_start():
    cfg = adam_cfg(
        ["optimizer.max_iterations=3", "optimizer.score_every=2", "optimizer.starts=4"]
        + ["optimizer.screen=50", "optimizer.tol=0"]
    )
    _, problem, optimizer, _ = build(cfg)
    start = float(problem.evaluate(problem.clip(problem.init_mean)[None]).total[0])
    result = minimize(optimizer, problem, np.random.default_rng(0))
    assert result.iterations == 3 and result.status == "max_iterations"
    assert result.cost <= start
    # 3 gradients of 4 starts at 5 rollout-equivalents, the start plan, the screen of 50
    # draws, two scorings of 4
    assert result.rollouts == 3 * 4 * 5 + 1 + 50 + 2 * 4
    assert {"smoothed_best", "learning_rate"} <= set(result.history.columns)
    hist = result.history  # its 3 iterations, the final scoring folded into the last row
    assert hist["smoothed_best"].is_monotonic_decreasing  # backtracking: never up
    assert len(hist) == 3
    assert hist["best"].iloc[-1] == result.cost and hist["rollouts"].iloc[-1] == result.rollouts


def test_torch_adam_starts_are_the_best_of_its_screen():
    """The descent starts from the best plans of the start plan and the screened draws; one
    start with no screen descends from the start plan alone.
    """
    cfg = adam_cfg(["optimizer.max_iterations=1", "optimizer.starts=2", "optimizer.screen=6"])
    _, problem, optimizer, _ = build(cfg)
    seen = []
    evaluate = problem.evaluate

    def recording(thetas, rng=None):
        seen.append(np.atleast_2d(thetas).copy())
        return evaluate(thetas, rng)

    problem.evaluate = recording
    result = minimize(optimizer, problem, np.random.default_rng(0))
    screened = np.vstack(seen[:2])  # the runner's start plan, then the screen of 6
    best_two = set(np.argsort(evaluate(screened).total)[:2])
    assert seen[1].shape[0] == 6 and result.population.shape[0] == 2  # the final scoring
    for final in result.population:  # one Adam step away from one of the two best
        assert int(np.argmin(np.linalg.norm(screened - final, axis=1))) in best_two
    lone = adam_cfg(["optimizer.max_iterations=2", "optimizer.starts=1", "optimizer.screen=0"])
    _, problem, optimizer, _ = build(lone)
    assert minimize(optimizer, problem, np.random.default_rng(0)).iterations == 2


def test_torch_adam_refuses_what_it_cannot_plan_with():
    with pytest.raises(ValueError, match=r"^estimator: .*UKF"):
        _, problem, optimizer, _ = build(adam_cfg(["estimator=ukf"]))
        minimize(optimizer, problem, np.random.default_rng(0))

    class NoTorch:
        dim, lower, upper = 2, -np.ones(2), np.ones(2)
        init_mean, init_std, rollouts = np.zeros(2), np.ones(2), 0

        def evaluate(self, thetas, rng=None):
            from activeslam.core.types import CostTerms

            t = np.sum(np.atleast_2d(thetas) ** 2, axis=1)
            return CostTerms(t, {"goal": t, "uncertainty": 0 * t, "control": 0 * t})

        def symbolic(self, sharpness=None):
            return object()

    _, _, optimizer, _ = build(adam_cfg())
    with pytest.raises(ValueError, match=r"^problem: .*torch_cost"):
        minimize(optimizer, NoTorch(), np.random.default_rng(0))
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match=r"^optimizer\.device: 'cuda' requested"):
            build(adam_cfg(["optimizer.device=cuda"]))
