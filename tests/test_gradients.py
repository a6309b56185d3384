"""The gradients the gradient planners descend are right: on a real preset (``fig1_trace``,
``profile=reduced``) CasADi's (casadi, scp) and torch's autograd (torch_adam) gradient of the
smoothed cost match central finite differences of that same cost to 1e-5 relative error.
"""

from __future__ import annotations

import numpy as np
import pytest

from activeslam.testing.optimizers import floor_problem

REL = 1e-5


@pytest.fixture(scope="module")
def case():
    problem = floor_problem()
    draws = problem.space.to_plan(np.random.default_rng(0).standard_normal((3, problem.dim)))
    return problem, problem.symbolic(), np.vstack([problem.init_mean[None], draws])


def _finite_differences(f, theta, span, h=1e-6):
    out = np.empty(theta.size)
    for j in range(theta.size):
        e = np.zeros(theta.size)
        e[j] = h * span[j]
        out[j] = (f(theta + e) - f(theta - e)) / (2 * e[j])
    return out


def _relative(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_casadi_gradient_matches_finite_differences(case):
    problem, sym, thetas = case
    both = sym.cost_gradient_function  # what casadi and scp call: (cost, gradient)
    span = problem.upper - problem.lower
    for theta in thetas:
        fd = _finite_differences(lambda t: float(both(t)[0]), theta, span)
        assert _relative(np.asarray(both(theta)[1]).ravel(), fd) < REL


def test_torch_gradient_matches_finite_differences(case):
    torch = pytest.importorskip("torch")
    problem, sym, thetas = case
    t = torch.tensor(thetas, dtype=torch.float64, requires_grad=True)
    sym.torch_cost(t)[0].sum().backward()
    span = problem.upper - problem.lower

    def cost(theta):
        with torch.no_grad():
            return float(sym.torch_cost(torch.tensor(theta[None], dtype=torch.float64))[0][0])

    for k, theta in enumerate(thetas):
        fd = _finite_differences(cost, theta, span)
        assert _relative(t.grad[k].numpy(), fd) < REL
