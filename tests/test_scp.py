"""Sequential convex programming (``activeslam.optimizers.scp``): trust region, linearised
constraints, rollout accounting, argument checks. The shared behaviour (convergence, bounds,
seeds, NaN costs, history) is in the optimizer conformance suite.
"""

from __future__ import annotations

import numpy as np
import pytest

from activeslam.experiments.registry import make
from activeslam.optimizers.casadi_tools import GRADIENT_COST, SymbolicModel
from activeslam.optimizers.problems import FunctionProblem, SymbolicFunction, quadratic, rosenbrock
from activeslam.optimizers.runner import minimize
from activeslam.optimizers.scp import SequentialConvex
from activeslam.optimizers.trust_region import QuadraticModel, TrustRegionSubproblem, psd_factor
from activeslam.planning.costs import CostTerms


def scp(**kwargs) -> SequentialConvex:
    """``conf/optimizer/scp.yaml`` with the mechanics under test: one candidate per iteration
    and one unscreened start, unless a test asks for more (the YAML's ladder of 4, its screen
    and its restarts are checked by the conformance suite).
    """
    kwargs.setdefault("max_iterations", None)
    kwargs.setdefault("max_rollouts", 3000)
    for key, value in {
        "candidates": 1,
        "restarts": 0,
        "restart_samples": 1,
        "initial_samples": 0,
        "sharpness": None,
    }.items():
        kwargs.setdefault(key, value)
    return make("optimizer", "scp", **kwargs)


class DiscProblem(FunctionProblem):
    """``||theta - target||^2`` outside a disc ``||theta - centre||^2 >= radius^2``.

    Like an obstacle in the planning problem: the numeric cost is ``+inf`` inside the disc,
    the symbolic form states the disc as a constraint.
    """

    centre = np.array([0.0, 0.0])
    radius = 0.5

    def symbolic(self, sharpness=None):
        c, r = self.centre, self.radius
        return SymbolicFunction(
            self.fn, lambda t: [((t[0] - c[0]) ** 2 + (t[1] - c[1]) ** 2, r**2, np.inf)]
        )

    def evaluate(self, thetas, rng=None):
        terms = super().evaluate(thetas, rng)
        thetas = np.atleast_2d(thetas)
        inside = ((thetas - self.centre) ** 2).sum(axis=1) < self.radius**2
        total = np.where(inside, np.inf, terms.total)
        return CostTerms(total, terms.terms, np.isfinite(total))


def disc_problem() -> DiscProblem:
    target = np.array([0.2, 0.0])  # inside the disc: the constrained optimum is (0.5, 0)

    def fn(theta):
        return (theta[0] - target[0]) ** 2 + (theta[1] - target[1]) ** 2

    return DiscProblem(
        "disc",
        fn,
        np.full(2, -2.0),
        np.full(2, 2.0),
        np.array([1.5, 0.3]),
        np.full(2, 0.5),
        np.array([0.5, 0.0]),
    )


class Recorder:
    """Records evaluated plans; numeric costs are ``distort(theta, cost)``."""

    def __init__(self, problem, distort):
        self.inner, self.distort, self.seen = problem, distort, []
        for key in ("lower", "upper", "init_mean", "init_std", "dim"):
            setattr(self, key, getattr(problem, key))
        self.rollouts = 0

    def symbolic(self, sharpness=None):
        return self.inner.symbolic(sharpness)

    def evaluate(self, thetas, rng=None):
        thetas = np.atleast_2d(thetas)
        self.seen.append(thetas.copy())
        self.rollouts += thetas.shape[0]
        total = np.array([self.distort(t, self.inner.value(t)) for t in thetas])
        return CostTerms(total, {}, np.isfinite(total))


# ----------------------------------------------------------------- trust region
@pytest.mark.parametrize("kind", ["nan", "poor_agreement"])
def test_rejected_step_shrinks_the_trust_region(kind):
    base = quadratic(4)
    start = base.init_mean.copy()
    if kind == "nan":  # candidates far from the start have no numeric cost

        def distort(t, f):
            return np.nan if np.max(np.abs(t - start)) > 0.2 else f
    else:  # the numeric cost rises steeply away from the start: the model over-predicts

        def distort(t, f):
            return f + 1e3 * np.sum((t - start) ** 2)

    problem = Recorder(base, distort)
    result = minimize(scp(max_rollouts=200), problem, np.random.default_rng(0))
    h = result.history
    assert not h["accepted"].iloc[0]
    assert h["radius"].iloc[1] < h["radius"].iloc[0]
    assert h["radius"].iloc[1] <= 0.25 * h["radius"].iloc[0] + 1e-12
    if kind == "nan":
        assert h["ratio"].iloc[0] == -np.inf
    # after shrinking, it finds steps that are accepted and improve the numeric cost
    assert h["accepted"].any()
    assert result.cost < problem.distort(start, base.value(start))
    assert np.isfinite(result.cost)


def test_candidates_backtrack_within_one_batch():
    base = quadratic(4)
    start = base.init_mean.copy()
    problem = Recorder(base, lambda t, f: np.nan if np.max(np.abs(t - start)) > 0.2 else f)
    result = minimize(scp(candidates=3, max_rollouts=200), problem, np.random.default_rng(0))
    first = result.history.iloc[0]
    assert first["candidates"] == 3 and first["accepted"]  # the r / 4 or r / 16 step passed
    assert first["step"] < first["radius"] and 0 < first["feasible_fraction"] < 1
    # seen[0]: the start plan (the runner), seen[1]: SCP's first start; then the candidates
    assert problem.seen[2].shape[0] == 3  # one evaluate call for the three candidates
    assert result.rollouts == problem.rollouts + result.info["symbolic_rollouts"]


def test_initial_samples_screen_the_start():
    problem = Recorder(rosenbrock(2), lambda t, f: f)
    result = minimize(scp(initial_samples=10), problem, np.random.default_rng(0))
    # the init mean is the run's start plan (seen[0], scored once); then 10 draws, one batch
    np.testing.assert_array_equal(problem.seen[0][0], problem.init_mean)
    assert problem.seen[1].shape == (10, 2)
    screened = np.vstack([problem.seen[0], problem.seen[1]])
    costs = [problem.inner.value(t) for t in screened]
    np.testing.assert_array_equal(result.population[0], screened[int(np.argmin(costs))])
    assert problem.inner.value(result.theta) < 1e-6


def test_a_start_whose_cost_stops_falling_ends_as_stalled():
    """A numeric cost that never falls (a flat plateau the smoothed model does not see): the start
    ends after ``stall_patience`` iterations, long before its radius reaches ``min_radius``.
    """
    problem = Recorder(quadratic(4), lambda t, f: 1.0)
    result = minimize(scp(stall_patience=3), problem, np.random.default_rng(0))
    assert result.status == "stalled" and len(result.history) == 3
    falling = Recorder(quadratic(4), lambda t, f: f)  # the same search where the cost falls
    assert len(minimize(scp(stall_patience=3), falling, np.random.default_rng(0)).history) > 3


def test_radius_grows_on_good_agreement():
    problem = quadratic(4)
    result = minimize(scp(hessian="exact", initial_radius=0.1), problem, np.random.default_rng(0))
    assert result.history["radius"].max() > 0.1
    assert result.history["radius"].iloc[0] == pytest.approx(0.1)


# ------------------------------------------------------------ linearised constraints
def test_subproblem_respects_linearised_constraint():
    qp = TrustRegionSubproblem(2, n_lower=1, n_upper=1, penalty=1e4, solver="CLARABEL")
    factor, grad = np.eye(2), np.array([-1.0, -1.0])  # unconstrained step: (1, 1)
    lo, hi = np.full(2, -2.0), np.full(2, 2.0)
    a_lo, b_lo = np.array([[-1.0, 0.0]]), np.array([-0.25])  # delta_0 <= 0.25
    a_hi, b_hi = np.array([[0.0, 1.0]]), np.array([0.5])  # delta_1 <= 0.5
    delta, status = qp.solve(factor, grad, lo, hi, a_lo, b_lo, a_hi, b_hi)
    assert status == "optimal"
    assert a_lo @ delta >= b_lo - 1e-7 and a_hi @ delta <= b_hi + 1e-7
    np.testing.assert_allclose(delta, [0.25, 0.5], atol=1e-6)
    # the trust-region box binds too
    delta, _ = qp.solve(factor, grad, np.full(2, -0.1), np.full(2, 0.1), a_lo, b_lo, a_hi, b_hi)
    np.testing.assert_allclose(delta, [0.1, 0.1], atol=1e-6)


def test_constrained_problem_stays_feasible_and_reaches_the_boundary():
    problem = disc_problem()
    evaluated = []
    inner_evaluate = problem.evaluate

    def recording(thetas, rng=None):
        evaluated.append(np.atleast_2d(thetas).copy())
        return inner_evaluate(thetas, rng)

    problem.evaluate = recording
    # the trust region's own test ends it (the stall rule would stop its last small steps)
    result = minimize(scp(constraint_margin=0.0, stall_tol=0.0), problem, np.random.default_rng(0))
    seen = np.concatenate(evaluated)
    # the disc constraint is convex, so its linearisation is conservative: no plan enters it
    assert np.all(((seen - problem.centre) ** 2).sum(axis=1) >= problem.radius**2 - 1e-9)
    np.testing.assert_allclose(result.theta, problem.optimum, atol=1e-3)
    assert result.cost == pytest.approx(0.09, abs=1e-4)
    assert result.status == "converged"
    # the default margin keeps the solution strictly outside: 1e-3 * max(1, 0.25) on ||.||^2
    tight = minimize(scp(), disc_problem(), np.random.default_rng(0))
    assert np.sum(tight.theta**2) == pytest.approx(0.251, abs=1e-6)


def test_infeasible_linearisation_uses_slacks_not_a_failure():
    problem = disc_problem()
    problem.init_mean = np.array([0.1, 0.05])  # inside the disc: numeric cost +inf
    result = minimize(scp(), problem, np.random.default_rng(0))
    assert np.isfinite(result.cost)
    assert np.sum((result.theta - problem.centre) ** 2) >= problem.radius**2 - 1e-9
    assert result.info.get("solver_solver_error", 0) == 0


# ------------------------------------------------------------- accounting / info
def test_rollouts_count_numeric_and_symbolic_work():
    problem = rosenbrock(3)
    result = minimize(scp(max_rollouts=100), problem, np.random.default_rng(0))
    assert result.rollouts <= 100
    # the numeric work (the start plan included) and the symbolic work charged to the meter
    assert result.rollouts == result.info["numeric_rollouts"] + result.info["symbolic_rollouts"]
    assert problem.rollouts == result.info["numeric_rollouts"]
    # one gradient at the start and per accepted step (but the last, when the budget ran out
    # before its gradient): GRADIENT_COST each, no constraints
    n_grad = result.info["symbolic_rollouts"] / GRADIENT_COST
    assert n_grad in (result.info["accepted_steps"], result.info["accepted_steps"] + 1)
    assert result.info["final_radius"] > 0
    assert sum(v for k, v in result.info.items() if k.startswith("solver_")) >= result.iterations


def test_budget_is_never_exceeded_with_tiny_budgets():
    smallest = 2 + GRADIENT_COST  # the run's start plan, a linearisation, a candidate
    for budget in (smallest, smallest + 1, smallest + 4, 2 * smallest):
        problem = quadratic(3)
        result = minimize(scp(max_rollouts=budget), problem, np.random.default_rng(0))
        assert problem.rollouts <= result.rollouts <= budget
        assert result.cost <= problem.value(problem.init_mean)
    for budget in (1, smallest - 1):  # below one iteration: an error naming the key
        with pytest.raises(ValueError, match=r"^optimizer\.max_rollouts: the budget allowed no"):
            minimize(scp(max_rollouts=budget), quadratic(3), np.random.default_rng(0))


def test_restarts_are_seeded_and_never_worse():
    a = minimize(
        scp(restarts=2, restart_samples=5, max_rollouts=1500),
        rosenbrock(4),
        np.random.default_rng(3),
    )
    b = minimize(
        scp(restarts=2, restart_samples=5, max_rollouts=1500),
        rosenbrock(4),
        np.random.default_rng(3),
    )
    np.testing.assert_array_equal(a.theta, b.theta)
    assert a.info["starts"] == 3
    assert set(a.history["start"]) == {0, 1, 2}
    assert a.cost <= a.history.loc[a.history["start"] == 0, "best"].iloc[-1]


def test_bfgs_needs_fewer_rollouts_than_proximal():
    """The design choice, measured: on the ill-conditioned quadratic (condition number 100)
    damped BFGS converges within a budget where the proximal (identity) model does not.
    """
    costs = {}
    for hessian in ("bfgs", "proximal"):
        problem = quadratic(8)
        costs[hessian] = minimize(
            scp(hessian=hessian, max_rollouts=300), problem, np.random.default_rng(0)
        ).cost
    assert costs["bfgs"] < 1e-8 < costs["proximal"]


def test_model_helpers_keep_the_quadratic_convex():
    rng = np.random.default_rng(0)
    model = QuadraticModel("bfgs", 3)
    for _ in range(20):  # negative-curvature pairs included
        model.update(rng.standard_normal(3), rng.standard_normal(3))
        assert np.all(np.linalg.eigvalsh(model.matrix()) > 0)
        F = model.factor(None)
        np.testing.assert_allclose(F.T @ F, model.matrix(), rtol=1e-9, atol=1e-9)
    indefinite = np.diag([2.0, -1.0, 0.0])
    F = psd_factor(indefinite)
    np.testing.assert_allclose(F.T @ F, np.diag([2.0, 2e-8, 2e-8]), atol=1e-9)


def test_symbolic_model_stacks_constraints():
    model = SymbolicModel(disc_problem())
    assert model.n_constraints == 1 and model.lbg[0] == 0.25 and model.ubg[0] == np.inf
    lin = model.linearize(np.array([1.0, 2.0]))
    np.testing.assert_allclose(lin.g, [5.0])
    np.testing.assert_allclose(lin.jac, [[2.0, 4.0]])
    np.testing.assert_allclose(lin.grad, [1.6, 4.0])


# ------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "key, value",
    [
        ("hessian", "newton"),
        ("initial_radius", 0.0),
        ("max_radius", 0.5),
        ("min_radius", 2.0),
        ("shrink", 1.0),
        ("grow", 0.5),
        ("accept_ratio", 1.0),
        ("shrink_below", 1.5),
        ("grow_above", 0.1),
        ("pred_tol", -1.0),
        ("proximal_weight", 0.0),
        ("constraint_penalty", -1.0),
        ("constraint_margin", -1e-3),
        ("solver", "NOPE"),
        ("solver", 3),
        ("restarts", -1),
        ("restarts", 1.5),
        ("sharpness", 0.0),
        ("symbol", "XX"),
        ("candidates", 0),
        ("initial_samples", -1),
        ("restart_samples", 0),
        ("max_rollouts", 0),
        ("max_iterations", 0),
        ("max_wall_time_s", -1.0),
    ],
)
def test_bad_arguments_raise_naming_the_key(key, value):
    with pytest.raises(ValueError, match=f"optimizer.{key}"):
        make("optimizer", "scp", **{key: value})


def test_problem_without_symbolic_form_raises():
    class Plain:
        dim, rollouts = 2, 0
        lower, upper = -np.ones(2), np.ones(2)
        init_mean, init_std = np.zeros(2), np.ones(2)

        def evaluate(self, thetas, rng=None):
            return quadratic(2).evaluate(thetas)

    with pytest.raises(ValueError, match="problem"):
        minimize(scp(), Plain(), np.random.default_rng(0))
