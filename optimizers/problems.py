"""Test problems in plan-parameter space with the planning problem's protocol.

:class:`FunctionProblem` offers what optimizers rely on (``dim``, ``lower``, ``upper``,
``init_mean``, ``init_std``, ``evaluate``, ``rollouts``) plus ``symbolic()`` for gradient methods,
so that the optimizer conformance suite can check every optimizer on a bounded quadratic and a
bounded Rosenbrock function before trusting it on the SLAM planning problem. The functions are
written with plain arithmetic and indexing so the same code evaluates numpy arrays, CasADi
symbols and torch tensors (``torch_cost``, for the batched gradient planner).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from activeslam.core.types import CostTerms

#: ``f(theta (m,))`` as plain arithmetic: a float for numpy, an expression for CasADi / torch
TestFunction = Callable[[Any], Any]
#: ``theta (m,) -> [(expr, lower, upper), ...]``
ConstraintFunction = Callable[[Any], list[tuple[Any, Any, Any]]]


@dataclass
class SymbolicFunction:
    """What gradient methods need: ``cost(theta) -> expr`` and ``constraints(theta)``.

    ``constraints`` returns a list of ``(expr, lower, upper)`` (empty when unconstrained).
    """

    fn: TestFunction
    constraint_fn: ConstraintFunction | None = None

    def cost(self, theta: Any) -> Any:
        """The test function at ``theta`` (a CasADi expression for a symbolic ``theta``)."""
        return self.fn(theta)

    def constraints(self, theta: Any) -> list[tuple[Any, Any, Any]]:
        """The ``(expr, lower, upper)`` constraints at ``theta`` (empty when unconstrained)."""
        return [] if self.constraint_fn is None else self.constraint_fn(theta)

    def torch_cost(self, thetas: Any) -> tuple[Any, Any]:
        """``(cost (K,), violation (K,))`` of torch plans ``thetas (K, m)`` for autograd (the
        batched gradient planner): the same formula, row by row, and the summed squared
        violation of the constraints' bounds.
        """
        import torch

        cost = torch.stack([self.fn(t) for t in thetas])
        violation = []
        for theta in thetas:
            v = cost.new_zeros(())
            for expr, lo, hi in self.constraints(theta):
                v = (
                    v
                    + (
                        torch.clamp(lo - expr, min=0.0) ** 2 + torch.clamp(expr - hi, min=0.0) ** 2
                    ).sum()
                )
            violation.append(v)
        return cost, torch.stack(violation)


@dataclass
class FunctionProblem:
    """A box-bounded test function ``f(theta)`` (vectorised over rows of ``thetas``)."""

    name: str
    fn: TestFunction  # f(theta (m,)) -> scalar; works on numpy and casadi
    lower: np.ndarray
    upper: np.ndarray
    init_mean: np.ndarray
    init_std: np.ndarray
    optimum: np.ndarray
    rollouts: int = field(default=0, init=False)

    @property
    def dim(self) -> int:
        """Dimension ``m`` of the search space."""
        return len(self.lower)

    def value(self, theta: Any) -> float:
        """The function's value at one point ``theta (m,)`` (not counted)."""
        return float(self.fn(np.asarray(theta, float)))

    def evaluate(self, thetas: np.ndarray, rng: np.random.Generator | None = None) -> CostTerms:
        """Values of ``thetas (K, m)`` as ``CostTerms`` (all in ``goal``; non-finite plans
        ``inf``), counted in ``rollouts``.
        """
        thetas = np.atleast_2d(np.asarray(thetas, float))
        total = np.array([self.fn(t) for t in thetas], dtype=float)
        total = np.where(np.all(np.isfinite(thetas), axis=1), total, np.inf)
        self.rollouts += thetas.shape[0]
        zeros = np.zeros_like(total)
        return CostTerms(
            total, {"goal": total, "uncertainty": zeros, "control": zeros}, np.isfinite(total)
        )

    def symbolic(self, sharpness: float | None = None) -> SymbolicFunction:
        """The function for gradient methods (already smooth: ``sharpness`` is ignored)."""
        return SymbolicFunction(self.fn)


def quadratic(dim: int = 12) -> FunctionProblem:
    """``sum_i w_i (theta_i - c_i)^2`` with condition number 100, optimum inside the box."""
    weights = np.logspace(0, 2, dim)
    center = np.linspace(-0.5, 0.8, dim)

    def fn(theta: Any) -> Any:
        return sum(weights[i] * (theta[i] - center[i]) ** 2 for i in range(dim))

    return FunctionProblem(
        "quadratic",
        fn,
        -2.0 * np.ones(dim),
        2.0 * np.ones(dim),
        np.full(dim, 1.0),
        np.full(dim, 0.5),
        center,
    )


def rosenbrock(dim: int = 4) -> FunctionProblem:
    """``sum_i 100 (theta_{i+1} - theta_i^2)^2 + (1 - theta_i)^2`` on ``[-2, 2]^m``."""

    def fn(theta: Any) -> Any:
        return sum(
            100.0 * (theta[i + 1] - theta[i] ** 2) ** 2 + (1.0 - theta[i]) ** 2
            for i in range(dim - 1)
        )

    return FunctionProblem(
        "rosenbrock",
        fn,
        -2.0 * np.ones(dim),
        2.0 * np.ones(dim),
        np.full(dim, -1.0),
        np.full(dim, 0.5),
        np.ones(dim),
    )
