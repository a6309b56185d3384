"""Planning costs: map a batch of rollouts to ``(K,)`` costs and report their terms.

**The protocol** (what every cost, built-in or plug-in, provides; :class:`Cost`)::

    cost(batch: RolloutBatch, scenario: Scenario) -> CostTerms

``CostTerms.total`` is ``(K,)`` and ``CostTerms.terms`` holds at least ``goal``,
``uncertainty`` and ``control`` (each ``(K,)``). A cost does *not* judge feasibility: the planning
problem does, once, for every cost (:meth:`activeslam.planning.problem.PlanningProblem.score`): a
rollout that came closer to an obstacle than its safety circle (radius plus the scenario's
planning ``safety_margin``; the final evaluation uses the circle itself) is marked infeasible and
its total set to ``+inf``, and so is a NaN total, so neither can ever be an elite.

The built-in costs share one form (:class:`GoalUncertaintyControl`)::

    L = goal_weight sum_r ||p*_r - p_r(T)||^2 + uncertainty + 1/2 control_weight sum_k omega_k^2 dt

with ``u = omega`` (the planned rotational speeds; ``V`` is constant) and differ in the
uncertainty term, written on the belief-trajectory quantities both the numeric rollout
(:class:`~activeslam.rollout.batch.RolloutBatch`) and the symbolic one
(:mod:`activeslam.planning.symbolic`) provide -- the final covariance ``Sigma_T`` and the
accumulated information gain:

* *terminal trace* (the paper's cost, section VI-A; A-optimality): ``w_trace trace(Sigma_T)``;
* *information gain* (the paper's discussion, after Sim and Roy)::

      I_gain(t_{k+1}) = trace(Sigma_{k+1|k+1}) - trace(Sigma_{k+1|k})      (<= 0)
      uncertainty = w_info sum_k I_gain(t_k)

  so minimising ``L`` maximises the uncertainty removed by the measurements over the horizon;
* *log det* (D-optimality, the volume of the uncertainty ellipsoid): ``w_logdet log det S``;
* *max eigenvalue* (E-optimality, the worst direction): ``w_maxeig lambda_max(S)``;

where for the last two ``S`` is ``Sigma_T`` (``over: state``) or its robots' pose block, the
first ``3R`` rows and columns (``over: poses``).

**Symbolic forms.** The gradient optimizers (casadi, scp) plan on a CasADi rollout. A cost offers
them its uncertainty term by defining ``symbolic_uncertainty(cov, information_gain)`` (CasADi
expressions of the final covariance ``(n, n)`` and the accumulated information gain, and the
scenario) *in its own
class body*: the capability is not inherited, so a subclass that changes :meth:`uncertainty`
without re-declaring ``symbolic_uncertainty`` is refused by the gradient optimizers rather than
silently optimised with its parent's term (:func:`symbolic_uncertainty_of`). A cost without a
symbolic form (``max_eigenvalue``: not differentiable where eigenvalues cross; any protocol-only
plug-in) works with every sampling optimizer and is refused, naming the cost, by casadi and scp.
The batched gradient planner (torch_adam) calls the same method with torch tensors, the
covariances ``(K, n, n)`` and gains ``(K,)`` of K plans (:mod:`activeslam.rollout.smoothed`); the
built-in forms take both.

Every weight is a required constructor argument: its value, and the reason for it, live in the
cost's YAML in ``conf/cost/`` only (one source of defaults).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, Protocol, cast, runtime_checkable

import numpy as np

from activeslam.core import ops
from activeslam.core.arrays import Array
from activeslam.core.params import Constraint, Options, Real, validated
from activeslam.core.types import CostTerms
from activeslam.model.scenario import Scenario
from activeslam.rollout.batch import RolloutBatch

__all__ = [
    "REQUIRED_TERMS",
    "Cost",
    "CostProtocol",
    "CostTerms",
    "GoalUncertaintyControl",
    "SymbolicCostProtocol",
    "SymbolicUncertainty",
    "InformationGain",
    "LogDet",
    "MaxEigenvalue",
    "TerminalTrace",
    "goal_term",
    "symbolic_uncertainty_of",
]

#: the terms every cost reports (the result table's ``cost_goal``, ``cost_uncertainty``,
#: ``cost_control``)
REQUIRED_TERMS = ("goal", "uncertainty", "control")
#: where a covariance criterion is taken: the full state, or the robots' pose block
OVER = ("state", "poses")

#: a cost's symbolic uncertainty term: ``(cov, information_gain, scenario) -> expression``, on
#: CasADi ``cov (n, n)`` and a scalar gain, or on torch ``cov (K, n, n)`` and gains ``(K,)``
SymbolicUncertainty = Callable[[Array, Array, Scenario], Array]


@runtime_checkable
class CostProtocol(Protocol):
    """The cost interface: a named callable from a batch of K rollouts to their cost terms.

    The planning problem calls it once per batch and applies feasibility itself
    (:meth:`activeslam.planning.problem.PlanningProblem.score`), so a cost only computes its
    terms. :class:`Cost` (and every built-in cost) satisfies it; so may any plug-in object with
    these two members.

    Attributes:
        name: short name used in result tables.
    """

    name: str

    def __call__(self, batch: RolloutBatch, scenario: Scenario) -> CostTerms:
        """The cost terms of K rollouts.

        Args:
            batch: the rollouts (``final_belief`` ``mean (K, n)``, ``cov (K, n, n)``,
                ``final_true (K, n)``, ``information_gain (K,)``, ``control_sq (K,)``, ...).
            scenario: the scenario they were planned for (``targets (R, 2)``, ``n_robots``).

        Returns:
            :class:`CostTerms` with ``total (K,)`` and ``terms`` holding at least
            :data:`REQUIRED_TERMS` (``goal``, ``uncertainty``, ``control``), each ``(K,)``.
        """
        ...


@runtime_checkable
class SymbolicCostProtocol(CostProtocol, Protocol):
    """A cost that also offers its uncertainty term to the gradient optimizers (casadi, scp,
    torch_adam); see the module docstring for why the method must be in the cost's own class.
    """

    def symbolic_uncertainty(self, cov: Array, information_gain: Array, scenario: Scenario) -> Any:
        """The uncertainty term as an expression of the final covariance and the gain.

        Args:
            cov: the final covariance, a CasADi ``(n, n)`` matrix, or torch ``(K, n, n)``.
            information_gain: the accumulated gain, a CasADi scalar, or torch ``(K,)``.
            scenario: the scenario (``n_robots`` for a pose-block criterion).

        Returns:
            A CasADi scalar expression, or a torch ``(K,)`` tensor.
        """
        ...


class Cost(ABC):
    """The public cost protocol: ``cost(batch, scenario) -> CostTerms`` (see the module).

    Subclass it (or just provide a callable with that signature and a ``name``); the planning
    problem applies feasibility, so a cost only computes its terms.
    """

    #: short name used in result tables
    name: str = "cost"

    @abstractmethod
    def __call__(self, batch: RolloutBatch, scenario: Scenario) -> CostTerms:
        """Terms of K rollouts: ``total (K,)`` and ``terms`` with :data:`REQUIRED_TERMS`."""

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in vars(self).items())
        return f"{type(self).__name__}({args})"


def goal_term(batch: RolloutBatch, scenario: Scenario) -> np.ndarray:
    """``sum_r ||p*_r - p_r(T)||^2`` on the true final positions: ``(K,)``."""
    R = scenario.n_robots
    xy = batch.final_true[:, : 3 * R].reshape(batch.K, R, 3)[..., :2]
    return ((xy - scenario.targets) ** 2).sum(axis=(1, 2))


class GoalUncertaintyControl(Cost):
    """``goal_weight * goal + uncertainty(batch) + 1/2 control_weight * sum_k omega_k^2 dt``.

    Subclasses define :meth:`uncertainty` (numeric) and, where they can, ``symbolic_uncertainty``
    (see the module docstring).

    Args:
        control_weight: ``R`` of the control term (>= 0).
        goal_weight: weight of the squared goal distance (>= 0).
    """

    _parameter_constraints: dict[str, list[Constraint]] = {
        "control_weight": [Real(0)],
        "goal_weight": [Real(0)],
    }

    @validated
    def __init__(self, *, control_weight: float, goal_weight: float) -> None:
        self.control_weight = control_weight
        self.goal_weight = goal_weight

    @abstractmethod
    def uncertainty(self, batch: RolloutBatch, scenario: Scenario) -> np.ndarray:
        """The (weighted) uncertainty term ``(K,)`` of a batch of rollouts."""

    def __call__(self, batch: RolloutBatch, scenario: Scenario) -> CostTerms:
        """The total ``(K,)`` and its ``goal``, ``uncertainty`` and ``control`` terms."""
        goal = self.goal_weight * goal_term(batch, scenario)
        uncertainty = np.asarray(self.uncertainty(batch, scenario), dtype=float)
        control = 0.5 * self.control_weight * batch.control_sq
        return CostTerms(
            goal + uncertainty + control,
            {"goal": goal, "uncertainty": uncertainty, "control": control},
        )


def symbolic_uncertainty_of(cost: object) -> SymbolicUncertainty | None:
    """The cost's own ``symbolic_uncertainty`` method, or ``None`` when it has none.

    Only a method defined in the body of ``type(cost)`` itself counts, and only on a
    :class:`GoalUncertaintyControl` whose ``__call__`` is the shared one (the symbolic rollout
    adds the same goal and control terms): a subclass that inherits the method may have changed
    the numeric term it stands for.
    """
    cls = type(cost)
    if (
        not isinstance(cost, GoalUncertaintyControl)
        or cls.__call__ is not GoalUncertaintyControl.__call__
    ):
        return None
    if "symbolic_uncertainty" not in cls.__dict__ or "uncertainty" not in cls.__dict__:
        return None
    return cast(SymbolicCostProtocol, cost).symbolic_uncertainty


def _block(cov: Array, over: str, n_robots: int) -> Array:
    """``cov (..., n, n)`` (numpy, torch) or ``(n, n)`` (CasADi), or its robots' pose block."""
    return cov if over == "state" else ops.pose_block(cov, 3 * int(n_robots))


class TerminalTrace(GoalUncertaintyControl):
    """Goal + ``w_trace * trace(Sigma_T)`` + control effort (the paper's cost; A-optimality)."""

    name = "terminal_trace"

    _parameter_constraints = {**GoalUncertaintyControl._parameter_constraints, "w_trace": [Real(0)]}

    @validated
    def __init__(self, *, w_trace: float, control_weight: float, goal_weight: float) -> None:
        super().__init__(control_weight=control_weight, goal_weight=goal_weight)
        self.w_trace = w_trace

    def uncertainty(self, batch: RolloutBatch, scenario: Scenario) -> np.ndarray:
        """``w_trace trace(Sigma_T)`` per rollout: ``(K,)``."""
        return self.w_trace * np.einsum("kii->k", batch.final_belief.cov)

    def symbolic_uncertainty(self, cov: Array, information_gain: Array, scenario: Scenario) -> Any:
        """``w_trace trace(Sigma_T)`` of the symbolic final covariance ``cov``."""
        return self.w_trace * ops.trace(cov)


class InformationGain(GoalUncertaintyControl):
    """Goal + ``w_info * sum_k (trace(Sigma_k|k) - trace(Sigma_k|k-1))`` + control effort."""

    name = "information_gain"

    _parameter_constraints = {**GoalUncertaintyControl._parameter_constraints, "w_info": [Real(0)]}

    @validated
    def __init__(self, *, w_info: float, control_weight: float, goal_weight: float) -> None:
        super().__init__(control_weight=control_weight, goal_weight=goal_weight)
        self.w_info = w_info

    def uncertainty(self, batch: RolloutBatch, scenario: Scenario) -> np.ndarray:
        """``w_info`` times the accumulated information gain per rollout: ``(K,)``."""
        return self.w_info * batch.information_gain

    def symbolic_uncertainty(self, cov: Array, information_gain: Array, scenario: Scenario) -> Any:
        """``w_info`` times the symbolic accumulated information gain."""
        return self.w_info * information_gain


class LogDet(GoalUncertaintyControl):
    """Goal + ``w_logdet * log det S`` + control effort (D-optimality).

    ``S`` is ``Sigma_T`` (``over="state"``) or the robots' pose block (``over="poses"``). The
    log determinant is the log volume of the uncertainty ellipsoid: it rewards shrinking any
    direction by the same *relative* amount equally, so a well-known landmark cannot dominate it
    the way a large variance dominates the trace. A singular ``S`` gives ``-inf`` (a perfectly
    known direction); the numeric form uses ``slogdet`` and the symbolic one a Cholesky
    factorisation, ``log det S = 2 sum_i log L_ii``.
    """

    name = "log_det"

    _parameter_constraints = {
        **GoalUncertaintyControl._parameter_constraints,
        "w_logdet": [Real(0)],
        "over": [Options(OVER)],
    }

    @validated
    def __init__(
        self, *, w_logdet: float, over: str, control_weight: float, goal_weight: float
    ) -> None:
        super().__init__(control_weight=control_weight, goal_weight=goal_weight)
        self.w_logdet = w_logdet
        self.over = over

    def uncertainty(self, batch: RolloutBatch, scenario: Scenario) -> np.ndarray:
        """``w_logdet log det(S)`` per rollout (``-inf`` for a singular ``S``, NaN if not PSD)."""
        S = _block(batch.final_belief.cov, self.over, scenario.n_robots)
        finite = np.all(np.isfinite(S), axis=(-2, -1))
        sign, logdet = np.linalg.slogdet(np.where(finite[:, None, None], S, 1.0))
        logdet = np.where(sign > 0, logdet, np.where(sign == 0, -np.inf, np.nan))
        return self.w_logdet * np.where(finite, logdet, np.nan)

    def symbolic_uncertainty(self, cov: Array, information_gain: Array, scenario: Scenario) -> Any:
        """``w_logdet log det(S)`` of the symbolic final covariance (Cholesky form)."""
        return self.w_logdet * ops.log_det(_block(cov, self.over, scenario.n_robots))


class MaxEigenvalue(GoalUncertaintyControl):
    """Goal + ``w_maxeig * lambda_max(S)`` + control effort (E-optimality).

    ``S`` is ``Sigma_T`` (``over="state"``) or the robots' pose block (``over="poses"``): the
    variance along the worst-known direction. It has no symbolic form here: ``lambda_max`` is not
    differentiable where the two largest eigenvalues cross, so the gradient optimizers refuse it.
    """

    name = "max_eigenvalue"

    _parameter_constraints = {
        **GoalUncertaintyControl._parameter_constraints,
        "w_maxeig": [Real(0)],
        "over": [Options(OVER)],
    }

    @validated
    def __init__(
        self, *, w_maxeig: float, over: str, control_weight: float, goal_weight: float
    ) -> None:
        super().__init__(control_weight=control_weight, goal_weight=goal_weight)
        self.w_maxeig = w_maxeig
        self.over = over

    def uncertainty(self, batch: RolloutBatch, scenario: Scenario) -> np.ndarray:
        """``w_maxeig lambda_max(S)`` per rollout (NaN where ``S`` is not finite)."""
        S = _block(batch.final_belief.cov, self.over, scenario.n_robots)
        finite = np.all(np.isfinite(S), axis=(-2, -1))
        out = np.full(S.shape[0], np.nan)
        if finite.any():
            out[finite] = np.linalg.eigvalsh(S[finite])[:, -1]
        return self.w_maxeig * out
