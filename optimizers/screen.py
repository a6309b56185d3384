"""The screen: a batch of draws around a centre plan that picks a restart's mean and spread.

A restart (:mod:`activeslam.optimizers.multistart`) should begin in the best basin seen, at a
spread that suits it. Both are measured on the problem rather than guessed:

* **Screened restarts** (``screen``). Before a restart, ``screen`` plans are drawn around the
  best plan so far (one batch, charged to that restart); the restart's mean is the best of them
  and the centre, so it begins in the best basin seen.
* **A multi-scale screen** (``screen_scales``). The initial spread ``init_std`` is a guess at
  the basin's size; when it is far too wide every draw is worse than the mean (a plan that
  already reaches its goal, perturbed at full spread, misses it), and a search at that spread
  refits to bad plans. The screen's draws are therefore spread over ``C_0 * 3^-2j``, and the
  start takes the largest spread among the scales at which some draw beats the centre: the
  scale at which good plans are found. A focused search cannot widen again on its own, so a
  restart on stall screens at the same spreads again.
* **From the initial distribution** (``restart_from: initial``). A local method's restart
  screens ``N(init_mean, C_0)`` with the best-so-far not a candidate: a converged local method
  would only converge again from it.
"""

from __future__ import annotations

import numpy as np

from activeslam.optimizers.base import finite_costs, from_plan, to_plan
from activeslam.optimizers.budget import BudgetedProblem
from activeslam.optimizers.restart_policy import RestartPolicy
from activeslam.planning.space import covariance_root

#: ratio between consecutive spreads of a multi-scale screen
SCALE_RATIO = 3.0


def restart_start(
    problem: BudgetedProblem,
    rng: np.random.Generator,
    policy: RestartPolicy,
    share: dict,
    mean0: np.ndarray,
    cov0: np.ndarray,
    cost0: float,
) -> tuple[np.ndarray, np.ndarray, float]:
    """``(mean, cov, cost)`` of a restart granted ``share`` (a mapping of budget keys): the
    screen that ``policy.restart_from`` names, of at most ``policy.screen`` draws (one when
    the policy screens none) and at most half the share's rollouts, so that the restart keeps
    at least half of its share to search.

    ``mean0``, ``cov0``, ``cost0``: the run's start plan (scored), its covariance ``C_0``.
    """
    n = policy.screen if policy.screen else 1
    if share["max_rollouts"] is not None:
        n = max(1, min(n, int(share["max_rollouts"] // 2)))
    if policy.restart_from == "initial":
        mean, cov, cost = screen(problem, rng, mean0, np.inf, cov0, n, policy.screen_scales)
        if not np.isfinite(cost):  # no draw is feasible: the initial mean again
            mean, cost = mean0.copy(), cost0
        return mean, cov, cost
    return screen(
        problem, rng, problem.best_theta.copy(), problem.best_cost, cov0, n, policy.screen_scales
    )


def screen(
    problem: BudgetedProblem,
    rng: np.random.Generator,
    centre: np.ndarray,
    centre_cost: float,
    cov0: np.ndarray,
    n: int,
    scales: int,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Draw ``n`` plans around ``centre`` (already scored: ``centre_cost``) from ``N(centre,
    (3^-j)^2 cov0)`` (``j < scales``, cycling) in one batch; ``(mean, cov, cost)`` of the
    start.

    The mean is the best of the draws and the centre. The spread is the largest at which some
    draw beats the centre: a scale at which better plans exist, the largest such so that a
    lucky small step does not shrink the search below the basin's size (when none beats it,
    the smallest: the centre is a local optimum at every coarser scale).
    """
    lower, upper = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
    scale = SCALE_RATIO ** -(np.arange(n) % scales)
    unit = rng.standard_normal((n, centre.size)) @ covariance_root(cov0).T
    # drawn in the problem's sampling coordinates (its chart, if any), like the searches
    u_centre = from_plan(problem, centre)[0]
    draws = to_plan(problem, np.clip(u_centre + scale[:, None] * unit, lower, upper))
    costs = finite_costs(problem.evaluate(draws, rng).total)
    better = costs < centre_cost
    cov = (scale[better].max() if better.any() else scale.min()) ** 2 * cov0
    i = int(np.argmin(costs))
    if costs[i] < centre_cost:
        return draws[i], cov, float(costs[i])
    return centre.copy(), cov, float(centre_cost)
