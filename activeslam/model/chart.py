"""End-point coordinates: the plan space as the sampling optimizers see it.

The goal term is the squared end-point error, and a robot's end point is a strongly curved
function of its plan (eq. 29): the heading integrates omega, the position integrates the heading,
so a change ``da`` of an early segment's acceleration moves the end point by about
``V da (T - t)^2 / 2`` at first order, and a change along the directions that keep the end point
at first order still moves it at second order (``~ V T dphi^2 / 2`` for a heading change
``dphi``). The plans that (nearly) reach the targets form a thin curved valley: 2 constraints per
robot in its ``2S - 1`` parameters. A Gaussian sampler straddles it -- at the scenario's spread
nearly every draw misses the targets by metres, so best-of-N returns the start plan and the
elites collapse onto it -- and a narrow Gaussian walks along its curve at steps of its width.
A gradient method follows the curve; a sampler needs coordinates in which the valley is straight.

:class:`EndPointChart` gives them. With ``z = (theta - mu_0) / s`` the plan in the units of the
scenario's diagonal start distribution (``mu_0``, ``s``: :meth:`Scenario.initial_distribution`)
and ``A = d p_end / d z`` at ``mu_0`` (``2R x m``, central differences of the noise-free
kinematics), a point ``u`` of the chart stands for the plan ``theta = to_plan(u)`` that

* has the same components as ``u`` along the null space of ``A`` (the directions that keep the
  end points at first order), and
* ends exactly where the first order says ``u`` ends: ``p_end(theta) = p_end(mu_0) + A z(u)``,

found by correcting ``u`` along the row space of ``A`` with a few Gauss-Newton steps
(:data:`REPAIR_STEPS`, each a minimum-norm step ``-s A^+ (p_end(theta) - target)``: the chord
method, with ``A`` fixed at ``mu_0``). Where the chord method converges the end points are
*linear* in ``u`` -- a Gaussian in ``u`` moves them by its linear image -- and the rest of the
plan is ``u``'s. Near the mean (draws within a fraction of the start spread) the chord method
converges and the end points land on their first-order images. At the full start spread the
heading of the widest draws turns by radians and ``A``, fixed at ``mu_0``, no longer points the
right way: the chord steps reduce the miss on most scenarios and can overshoot on others
(``tests/test_initial_covariance.py`` checks what holds; the measurements and the safeguarded
variant that was not adopted: ``docs/decisions.md``). So the chart straightens the valley near
the mean exactly and the far draws partly; the optimizers need no more than that (a sampler
focuses), and every plan evaluated is a real plan either way. ``from_plan`` inverts
``to_plan`` where it converged (the null-space part of ``z(theta)`` plus ``A^+ (p_end(theta) -
p_end(mu_0))``), so a plan found elsewhere (a restart's best) has a chart point too.

What it costs: each ``to_plan`` is :data:`REPAIR_STEPS` noise-free kinematic integrations of
the batch (no filter, no sensing: a few percent of a rollout, which runs the EKF with its
``n x n`` covariance along every step), and it is not charged to the rollout budget; the
plans evaluated are real plans of the scenario, scored by the same rollout as every other
optimizer's, and the best plan returned is one of them. Gradient methods (casadi, scp) do not
use the chart: they follow the curve by themselves.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

#: Gauss-Newton (chord) steps of :meth:`EndPointChart.to_plan` (what three achieve on the
#: shipped scenarios: ``docs/decisions.md``)
REPAIR_STEPS = 3
#: relative cut-off of the pseudo-inverse of ``A`` (the shipped scenarios' smallest singular
#: values are 4-10% of their largest; a straight start arc gives 1e-12)
PINV_RCOND = 1e-6
#: central-difference step of the end-point Jacobian, in units of the start spread ``s``
JACOBIAN_STEP = 1e-3


# scenario: a Scenario (any object with final_positions); scenario imports this module
def end_point_jacobian(scenario: Any, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """``A = d p_end / d z`` at ``mean`` (``(2R, m)``, ``z = (theta - mean) / std``)."""
    m = mean.size
    steps = JACOBIAN_STEP * np.diag(std)
    plus, minus = mean + steps, mean - steps
    lower, upper = getattr(scenario, "plan_bounds", lambda: (None, None))()
    if lower is not None and (np.any(plus > upper) or np.any(minus < lower)):
        # a plan on the box (a warm start's duration fraction at 0 or 1): one-sided there
        plus, minus = np.clip(plus, lower, upper), np.clip(minus, lower, upper)
        ends = scenario.final_positions(np.vstack([plus, minus])).reshape(2 * m, -1)
        return ((ends[:m] - ends[m:]) / (np.diag(plus - minus) / std)[:, None]).T
    ends = scenario.final_positions(np.vstack([plus, minus])).reshape(2 * m, -1)
    return ((ends[:m] - ends[m:]) / (2 * JACOBIAN_STEP)).T


class EndPointChart:
    """Coordinates ``u`` in which the end points are linear (see the module docstring).

    Args:
        scenario: gives ``final_positions(thetas) -> (K, R, 2)`` (noise-free kinematics).
        mean, std: the scenario's diagonal start distribution (the chart's origin and units).
        lower, upper: the plan box (plans are kept inside it).
    """

    def __init__(
        self, scenario: Any, mean: ArrayLike, std: ArrayLike, lower: ArrayLike, upper: ArrayLike
    ) -> None:
        self.scenario = scenario
        self.mean, self.std = np.asarray(mean, float), np.asarray(std, float)
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.A = end_point_jacobian(scenario, self.mean, self.std)
        # (m, 2R); singular values below PINV_RCOND of the largest are dropped: a straight start
        # arc's along-track end point moves at second order only (a zero singular value), and
        # correcting along it would take unbounded steps
        self.A_pinv = np.linalg.pinv(self.A, rcond=PINV_RCOND)
        self.end0 = scenario.final_positions(self.mean[None]).reshape(-1)

    def _ends(self, thetas: np.ndarray) -> np.ndarray:
        return self.scenario.final_positions(thetas).reshape(thetas.shape[0], -1)

    def to_plan(self, u: np.ndarray) -> np.ndarray:
        """Plans ``(K, m)`` for chart points ``u (K, m)``: same null-space part, end points
        ``p_end(mu_0) + A z(u)``.
        """
        u = np.atleast_2d(np.asarray(u, float))
        target = self.end0 + ((u - self.mean) / self.std) @ self.A.T
        theta = np.clip(u, self.lower, self.upper)
        for _ in range(REPAIR_STEPS):
            miss = self._ends(theta) - target
            theta = np.clip(theta - (miss @ self.A_pinv.T) * self.std, self.lower, self.upper)
        return theta

    def from_plan(self, thetas: np.ndarray) -> np.ndarray:
        """Chart points ``(K, m)`` of plans ``thetas (K, m)`` (the inverse of :meth:`to_plan`
        up to its convergence and the box).
        """
        thetas = np.atleast_2d(np.asarray(thetas, float))
        z = (thetas - self.mean) / self.std
        null = z - (z @ self.A.T) @ self.A_pinv.T
        row = (self._ends(thetas) - self.end0) @ self.A_pinv.T
        return self.mean + (null + row) * self.std
