"""Test problems with the planning problem's protocol (:class:`FunctionProblem`): a bounded
quadratic and Rosenbrock, in plain arithmetic that numpy, CasADi and torch all evaluate.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from activeslam.core.types import CostTerms

TestFunction = Callable[[Any], Any]  #: ``f(theta (m,))``: a float, a CasADi or torch expression
ConstraintFunction = Callable[[Any], list[tuple[Any, Any, Any]]]  #: ``-> [(expr, lo, hi)]``


@dataclass
class SymbolicFunction:
    """What gradient methods need: ``cost(theta) -> expr`` and ``constraints(theta)``."""

    fn: TestFunction
    constraint_fn: ConstraintFunction | None = None

    def cost(self, theta: Any) -> Any:
        """The test function at ``theta`` (a CasADi expression for a symbolic ``theta``)."""
        return self.fn(theta)

    def constraints(self, theta: Any) -> list[tuple[Any, Any, Any]]:
        """The ``(expr, lower, upper)`` constraints at ``theta`` (empty when unconstrained)."""
        return [] if self.constraint_fn is None else self.constraint_fn(theta)

    def torch_cost(self, thetas: Any) -> tuple[Any, Any]:
        """``(cost (K,), violation (K,))`` of torch plans ``thetas (K, m)`` (squared excess)."""
        import torch

        def excess(e: Any, lo: Any, hi: Any) -> Any:
            return (torch.clamp(lo - e, min=0.0) ** 2 + torch.clamp(e - hi, min=0.0) ** 2).sum()

        cost = torch.stack([self.fn(t) for t in thetas])
        zero = cost.new_zeros(())
        violation = [sum((excess(*c) for c in self.constraints(t)), zero) for t in thetas]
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
        """Values of ``thetas (K, m)`` as ``CostTerms`` (all in ``goal``), counted."""
        thetas = np.atleast_2d(np.asarray(thetas, float))
        total = np.array([self.fn(t) for t in thetas], dtype=float)
        total = np.where(np.all(np.isfinite(thetas), axis=1), total, np.inf)
        self.rollouts += thetas.shape[0]
        terms = {
            "goal": total,
            "uncertainty": np.zeros_like(total),
            "control": np.zeros_like(total),
        }
        return CostTerms(total, terms, np.isfinite(total))

    def symbolic(self, sharpness: float | None = None) -> SymbolicFunction:
        """The function for gradient methods (already smooth: ``sharpness`` is ignored)."""
        return SymbolicFunction(self.fn)


def quadratic(dim: int = 12) -> FunctionProblem:
    """``sum_i w_i (theta_i - c_i)^2`` with condition number 100, optimum inside the box."""
    weights, center = np.logspace(0, 2, dim), np.linspace(-0.5, 0.8, dim)

    def fn(theta: Any) -> Any:
        return sum(weights[i] * (theta[i] - center[i]) ** 2 for i in range(dim))

    box = 2.0 * np.ones(dim)
    return FunctionProblem("quadratic", fn, -box, box, np.full(dim, 1.0), np.full(dim, 0.5), center)


def rosenbrock(dim: int = 4) -> FunctionProblem:
    """``sum_i 100 (theta_{i+1} - theta_i^2)^2 + (1 - theta_i)^2`` on ``[-2, 2]^m``."""

    def fn(t: Any) -> Any:
        return sum(100.0 * (t[i + 1] - t[i] ** 2) ** 2 + (1.0 - t[i]) ** 2 for i in range(dim - 1))

    box, mean, std = 2.0 * np.ones(dim), np.full(dim, -1.0), np.full(dim, 0.5)
    return FunctionProblem("rosenbrock", fn, -box, box, mean, std, np.ones(dim))
