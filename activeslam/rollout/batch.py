"""What a batch of rollouts produces: :class:`RolloutBatch` and its per-step :class:`Recording`.

Every rollout backend (the numpy / torch reference of :mod:`activeslam.rollout.simulate`, the
compiled kernel of :mod:`activeslam.rollout.kernel`) returns this one type, and the costs, the
evaluation and the figures read it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from activeslam.core.types import Belief

__all__ = ["Recording", "RolloutBatch"]


@dataclass(frozen=True)
class Recording:
    """Per-step record of a rollout (index 0 is t_0): for figures and the trajectory artifact."""

    true_poses: np.ndarray  # (K, N+1, R, 3)
    est_poses: np.ndarray  # (K, N+1, R, 3)
    pose_var: np.ndarray  # (K, N+1, R, 3) diagonal of each robot block of the covariance
    trace: np.ndarray  # (K, N+1)
    visible: np.ndarray  # (K, N+1, J) sightings taken at each step (none at t_0 and at
    #                      steps without a sensor tick)
    est_landmarks: np.ndarray  # (K, L, 2) final landmark estimates
    pose_cov: np.ndarray | None = None  # (K, N+1, R, 3, 3) each robot's pose covariance block


@dataclass(frozen=True)
class RolloutBatch:
    """What K rollouts produced. All per-sample arrays have leading dimension K."""

    final_true: np.ndarray  # (K, n)
    final_belief: Belief
    landmark_sightings: np.ndarray  # (K,) landmark sightings over the horizon
    robot_sightings: np.ndarray  # (K,) robot-robot sightings over the horizon
    mutual_steps: np.ndarray  # (K,) sensing steps in which some pair of robots sees each other
    information_gain: np.ndarray  # (K,) sum_k trace(P_k|k) - trace(P_k|k-1)  (<= 0)
    control_sq: np.ndarray  # (K,) sum_k sum_r omega_r(t_k)^2 dt
    min_clearance: np.ndarray  # (K,) min over time/robots/obstacles of distance - radius
    horizon_steps: int
    sensing_steps: int  # number of sensing steps in the horizon (the measurements taken)
    recording: Recording | None = None

    @property
    def K(self) -> int:
        """Number of rollouts in the batch."""
        return self.final_true.shape[0]
