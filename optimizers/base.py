"""What an optimizer sees of a problem, and the previous contract's name.

The runner (:mod:`activeslam.optimizers.runner`) drives every optimizer; the problem it is given
offers (see :mod:`activeslam.planning.problem`)::

    dim, lower (m,), upper (m,), init_mean (m,), init_std (m,), [init_cov (m, m), chart, space]
    evaluate(thetas (K, m), rng) -> CostTerms   (.total (K,); +inf for infeasible plans)
    symbolic(...)                               (the smoothed form, for the gradient methods)

and the optimizer searches its standardized space (:class:`activeslam.planning.space.SearchSpace`).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from activeslam.core.types import CostTerms
from activeslam.optimizers.budget import (  # noqa: F401  (re-exported)
    HISTORY_COLUMNS,
    Budget,
    OptimizeResult,
    finite_costs,
)


@runtime_checkable
class Problem(Protocol):
    """The problem an optimizer sees: a box of plans ``theta (m,)`` and a batched cost.

    The planning problem (:class:`activeslam.planning.problem.PlanningProblem`) and the test
    functions (:class:`activeslam.optimizers.problems.FunctionProblem`) satisfy it. A problem may
    also offer ``init_cov (m, m)`` (the start covariance, :func:`initial_covariance`),
    ``chart`` (the end-point coordinates) or its ``space`` itself; gradient methods need
    ``symbolic`` (:class:`SymbolicProblem`).

    Attributes:
        lower, upper: the box ``(m,)``.
        init_mean: the start plan ``(m,)`` (clipped to the box before it is scored).
        init_std: the per-parameter scale ``(m,)``.
    """

    lower: np.ndarray
    upper: np.ndarray
    init_mean: np.ndarray
    init_std: np.ndarray

    @property
    def dim(self) -> int:
        """``m``, the number of plan parameters."""
        ...

    @property
    def rollouts(self) -> int:
        """Plans evaluated so far (the budget's unit)."""
        ...

    def evaluate(self, thetas: np.ndarray, rng: np.random.Generator | None = None) -> CostTerms:
        """Score a batch of plans.

        Args:
            thetas: plans ``(K, m)``.
            rng: the source of the rollout noise, where the problem has any.

        Returns:
            :class:`CostTerms` with ``total (K,)`` (``+inf`` for an infeasible plan), the terms
            ``goal``, ``uncertainty``, ``control`` (each ``(K,)``) and ``feasible (K,)``.
        """
        ...


@runtime_checkable
class SymbolicProblem(Problem, Protocol):
    """A :class:`Problem` with a smoothed symbolic form, what the gradient methods need."""

    def symbolic(self, sharpness: float | None = None) -> Any:
        """The problem's smoothed symbolic form (not counted in ``rollouts``).

        Args:
            sharpness: how sharply the smoothed sensing range switches (1/m; ``None``: the
                problem's default). The planning problem takes more keyword options
                (:meth:`activeslam.planning.problem.PlanningProblem.symbolic`).

        Returns:
            An object with ``cost(theta)`` (a CasADi scalar of ``theta (m, 1)``),
            ``constraints(theta)`` (a list of ``(expr, lower, upper)``) and
            ``torch_cost(thetas (K, m)) -> (cost (K,), violation (K,))``
            (:class:`activeslam.planning.symbolic.SymbolicPlan`,
            :class:`activeslam.optimizers.problems.SymbolicFunction`).
        """
        ...


class Optimizer:
    """The previous contract's base class (``minimize(problem, rng, callback)`` on the plan
    box), kept so that a plug-in written against it imports, builds, and then fails with one
    ``error:`` line naming the ask/tell contract and ``docs/plugins.md`` instead of running with
    a handicap. The runner runs no subclass of it.
    """

    name: str = "optimizer"


def initial_covariance(problem: Problem) -> np.ndarray:
    """``(m, m)``: the covariance the sampling optimizers (and ``random``) start from.

    A problem may offer ``init_cov`` (the planning problem's is shaped by the plan's kinematics,
    :meth:`activeslam.model.scenario.Scenario.initial_covariance`); otherwise it is
    ``diag(init_std^2)``.
    """
    cov = getattr(problem, "init_cov", None)
    if cov is None:
        return np.diag(np.asarray(problem.init_std, float) ** 2)
    return np.array(cov, dtype=float)
