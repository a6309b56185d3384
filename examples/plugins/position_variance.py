"""A cost plug-in written only to the public protocol (``activeslam.planning.costs.Cost``).

``cost(batch, scenario) -> CostTerms``: goal distance plus ``w_position`` times the summed
position variances of the robots at ``T`` (the x and y diagonal entries of each robot's block of
``Sigma_T``), plus control effort. Feasibility (obstacles) is applied by the planning problem.

It has no symbolic form, so the sampling optimizers (cem, pi2, random) run it and the gradient
optimizers (casadi, scp) refuse it with an error naming it. Use it with
``python -m activeslam --config-dir examples/plugins cost=position_variance``.
"""

from __future__ import annotations

import numpy as np

from activeslam.planning.costs import Cost, CostTerms


class PositionVariance(Cost):
    """Goal + ``w_position * sum_r (var x_r + var y_r)`` at ``T`` + control effort."""

    name = "position_variance"

    def __init__(self, w_position: float, control_weight: float):
        if not np.isfinite(w_position) or w_position < 0:
            raise ValueError(f"cost.w_position: expected a value >= 0, got {w_position!r}")
        if not np.isfinite(control_weight) or control_weight < 0:
            raise ValueError(f"cost.control_weight: expected a value >= 0, got {control_weight!r}")
        self.w_position = float(w_position)
        self.control_weight = float(control_weight)

    def __call__(self, batch, scenario) -> CostTerms:
        R = scenario.n_robots
        xy = batch.final_true[:, : 3 * R].reshape(batch.K, R, 3)[..., :2]
        goal = ((xy - scenario.targets) ** 2).sum(axis=(1, 2))
        var = np.diagonal(batch.final_belief.cov, axis1=1, axis2=2)[:, : 3 * R]
        positions = var.reshape(batch.K, R, 3)[..., :2].sum(axis=(1, 2))
        uncertainty = self.w_position * positions
        control = 0.5 * self.control_weight * batch.control_sq
        return CostTerms(
            goal + uncertainty + control,
            {"goal": goal, "uncertainty": uncertainty, "control": control},
        )
