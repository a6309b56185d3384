"""Planning costs: map a batch of rollouts to ``(K,)`` costs and report their terms.

*Terminal trace* (the paper's cost, section VI-A)::

    L = sum_r ||p*_r - p_r(T)||^2  +  w_trace * trace(Sigma_T)  +  1/2 sum_k u_k^T R u_k dt

with ``u = omega`` (the planned rotational speeds; ``V`` is constant) and ``R = control_weight``.

*Information gain* (the paper's discussion, after Sim and Roy)::

    I_gain(t_{k+1}) = trace(Sigma_{k+1|k+1}) - trace(Sigma_{k+1|k})      (<= 0)
    L = sum_r ||p*_r - p_r(T)||^2  +  w_info * sum_k I_gain(t_k)  +  control

so minimising ``L`` maximises the uncertainty removed by the measurements over the horizon.

Obstacles: a trajectory that comes closer to an obstacle than its safety circle (radius plus the
scenario's planning ``safety_margin``) is discarded: its total is ``+inf`` and it is counted
as infeasible; it can never be an elite.

A cost is a plain class with keyword arguments (one YAML in ``conf/cost/``); ``__call__`` returns
:class:`CostTerms`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from slambase.validation import check_scalar


@dataclass(frozen=True)
class CostTerms:
    """Costs of K rollouts: ``total (K,)`` and the named terms (each ``(K,)``).

    ``terms`` always holds ``goal``, ``uncertainty`` and ``control``; ``feasible`` marks the
    trajectories that kept out of every safety circle (``total`` is ``inf`` for the others).
    """

    total: np.ndarray
    terms: dict
    feasible: np.ndarray

    @property
    def K(self) -> int:
        return self.total.shape[0]


def goal_term(batch, scenario) -> np.ndarray:
    """``sum_r ||p*_r - p_r(T)||^2`` on the true final positions: ``(K,)``."""
    R = scenario.n_robots
    xy = batch.final_true[:, : 3 * R].reshape(batch.K, R, 3)[..., :2]
    return ((xy - scenario.targets) ** 2).sum(axis=(1, 2))


class _Cost(ABC):
    """Shared goal / control / feasibility handling; subclasses define the uncertainty term."""

    name = "cost"

    def __init__(self, control_weight: float = 0.0, goal_weight: float = 1.0):
        self.control_weight = check_scalar("cost.control_weight", control_weight,
                                           nonnegative=True)
        self.goal_weight = check_scalar("cost.goal_weight", goal_weight, nonnegative=True)

    @abstractmethod
    def uncertainty(self, batch) -> np.ndarray:
        """The uncertainty term ``(K,)`` of a batch of rollouts."""

    def __call__(self, batch, scenario, margin: float | None = None) -> CostTerms:
        """Costs of ``batch``; a trajectory closer than ``radius + margin`` to an obstacle is
        infeasible (``margin`` defaults to the scenario's planning ``safety_margin``; the final
        evaluation passes 0, the paper's safety circle itself)."""
        goal = self.goal_weight * goal_term(batch, scenario)
        uncertainty = self.uncertainty(batch)
        control = 0.5 * self.control_weight * batch.control_sq
        margin = scenario.safety_margin if margin is None else margin
        feasible = batch.min_clearance > margin
        total = np.where(feasible, goal + uncertainty + control, np.inf)
        total = np.where(np.isnan(total), np.inf, total)
        return CostTerms(total, {"goal": goal, "uncertainty": uncertainty, "control": control},
                         feasible)

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in vars(self).items())
        return f"{type(self).__name__}({args})"


class TerminalTrace(_Cost):
    """Goal + ``w_trace * trace(Sigma_T)`` + control effort (the paper's cost)."""

    name = "terminal_trace"

    def __init__(self, w_trace: float = 1e5, control_weight: float = 0.0,
                 goal_weight: float = 1.0):
        super().__init__(control_weight, goal_weight)
        self.w_trace = check_scalar("cost.w_trace", w_trace, nonnegative=True)

    def uncertainty(self, batch) -> np.ndarray:
        return self.w_trace * np.einsum("kii->k", batch.final_belief.cov)


class InformationGain(_Cost):
    """Goal + ``w_info * sum_k (trace(Sigma_k|k) - trace(Sigma_k|k-1))`` + control effort."""

    name = "information_gain"

    def __init__(self, w_info: float = 1e5, control_weight: float = 0.0,
                 goal_weight: float = 1.0):
        super().__init__(control_weight, goal_weight)
        self.w_info = check_scalar("cost.w_info", w_info, nonnegative=True)

    def uncertainty(self, batch) -> np.ndarray:
        return self.w_info * batch.information_gain
