"""The final Monte Carlo evaluation every optimizer's plan goes through.

The best plan is executed ``runs`` times with process and measurement noise. The noise is drawn
from the pair (``evaluation.seed``, run ``seed``): every optimizer, estimator and cost run at the
same seed executes its plan on identical noise, so rows compare fairly (paired, common random
numbers), while different seeds draw independent noise, so an interval over seeds carries the
evaluation's own variability and a pooled statistic over S seeds (e.g. the NEES of S*M runs) has
S*M independent draws. (With one evaluation stream for every seed, seeds that end in the same
plan would report the same number S times.) The metrics are the result table's
(``docs/results.md``): cost terms are means over the collision-free runs (NaN when none is);
``collision_rate`` the share of runs whose true path entered a safety circle; the other metrics
are over all runs: ``final_goal_error`` is the mean over
runs and robots of the terminal distance to the target; ``final_trace`` the mean terminal
``trace(Sigma_T)``; ``final_position_rmse`` the RMSE of the estimated robot positions at ``T``
over runs and robots; ``ate`` the absolute trajectory error, the RMSE of the estimated robot
positions against the true ones over every recorded step ``t_0 .. t_N``, runs and robots
(:func:`absolute_trajectory_error`; NaN for a batch without a recording); ``nees`` the mean
over runs of the full-state NEES at ``T`` (its expectation is ``n`` for a consistent filter,
reported with ``nees_dof``); sightings are per run;
``mutual_visibility_fraction`` is the share of *sensing* steps (those with a sensor tick) in
which some pair of robots sees each other; a run that enters a safety circle costs ``inf`` in
the planning problem's scoring, so it is left out of the cost means and counted instead
(``collision_rate``; ``infeasible_fraction``, kept for existing tables, also counts a run a cost
itself marked infeasible; the planning ``safety_margin`` does not apply here);
``min_obstacle_clearance`` the smallest distance of any run's true path to an obstacle's safety
circle (NaN without obstacles).
"""

from __future__ import annotations

import numpy as np

from activeslam.planning.problem import PlanningProblem
from activeslam.rollout.simulate import RolloutBatch, nees


def evaluation_seed(evaluation_seed: int, seed: int) -> tuple[int, int]:
    """The evaluation noise's seed for run ``seed``: the pair, fed to ``np.random.default_rng``
    (a ``SeedSequence`` entropy pool, so nearby pairs give unrelated streams).
    """
    return (int(evaluation_seed), int(seed))


def absolute_trajectory_error(true_poses: np.ndarray, est_poses: np.ndarray) -> float:
    """The absolute trajectory error (ATE) of the robots' estimated paths, metres.

    ``ATE = sqrt(mean_{i,k,r} |p_est[i,k,r] - p_true[i,k,r]|^2)``: the RMSE of the estimated
    position ``(x, y)`` against the true one over runs ``i``, time steps ``k = 0..N`` and robots
    ``r``: the ATE of the TUM RGB-D benchmark (Sturm et al., IROS 2012) that active-SLAM papers
    report, without its alignment step: estimate and truth share the world frame (the prior is
    anchored at the known start), so no rigid transform is fitted away.

    Args:
        true_poses: ``(K, N+1, R, 3)`` true poses ``(x, y, heading)``.
        est_poses: ``(K, N+1, R, 3)`` the filter's estimates at the same steps.
    """
    diff = np.asarray(est_poses, float)[..., :2] - np.asarray(true_poses, float)[..., :2]
    return float(np.sqrt(np.mean(np.sum(diff**2, axis=-1))))


def evaluate_plan(
    problem: PlanningProblem,
    theta: np.ndarray,
    runs: int,
    seed: int | tuple[int, int],
    wheel_noise_scale: float = 1.0,
) -> tuple[dict[str, float | int], RolloutBatch]:
    """Monte Carlo metrics of plan ``theta (m,)`` over ``runs`` noisy executions; ``seed``: an
    int or :func:`evaluation_seed`'s pair; ``wheel_noise_scale``: the true wheel noise as a
    multiple of the one the filter assumes (``evaluation.wheel_noise_scale``; 1: none).

    Returns ``(metrics, batch)``; ``batch`` holds the runs with their per-step recording.
    """
    rng = np.random.default_rng(seed)
    thetas = np.repeat(np.asarray(theta, float)[None], runs, axis=0)
    batch = problem.simulate(thetas, rng, record=True, truth_noise_scale=wheel_noise_scale)
    return evaluation_metrics(problem, batch), batch


def evaluation_metrics(problem: PlanningProblem, batch: RolloutBatch) -> dict[str, float | int]:
    """The metrics of executed runs ``batch`` (one row per run; see the module docstring),
    scored by ``problem``'s cost: the open loop's runs or the closed loop's
    (:mod:`activeslam.planning.closed_loop`).
    """
    runs = batch.K
    sc, system = problem.scenario, problem.scenario.system
    terms = problem.score(batch, margin=0.0)  # the safety circle itself, not the planning margin
    R = sc.n_robots
    true_xy = batch.final_true[:, : 3 * R].reshape(runs, R, 3)[..., :2]
    est_xy = batch.final_belief.mean[:, : 3 * R].reshape(runs, R, 3)[..., :2]
    goal_dist = np.linalg.norm(true_xy - sc.targets, axis=-1)  # (runs, R)
    clearance = batch.min_clearance
    feasible = np.asarray(terms.feasible, bool)
    # the costs over the collision-free runs only: a run that entered a safety circle costs
    # +inf, and one such run would make the mean, and every statistic of a sweep over it,
    # infinite; the collision stays visible in collision_rate (docs/results.md)
    free = feasible & np.isfinite(terms.total)

    def mean_free(values) -> float:
        return float(np.mean(np.asarray(values, float)[free])) if free.any() else float("nan")

    metrics = {
        "cost_total": mean_free(terms.total),
        "cost_goal": mean_free(terms.terms["goal"]),
        "cost_uncertainty": mean_free(terms.terms["uncertainty"]),
        "cost_control": mean_free(terms.terms["control"]),
        "collision_rate": float(np.mean(clearance <= 0.0)) if sc.obstacle_list else 0.0,
        "infeasible_fraction": float(np.mean(~feasible)),
        "final_goal_error": float(goal_dist.mean()),
        "final_trace": float(np.mean(np.einsum("kii->k", batch.final_belief.cov))),
        "final_position_rmse": float(np.sqrt(np.mean(np.sum((true_xy - est_xy) ** 2, -1)))),
        "ate": (
            absolute_trajectory_error(batch.recording.true_poses, batch.recording.est_poses)
            if batch.recording is not None
            else float("nan")
        ),
        "nees": float(np.mean(nees(system, batch.final_true, batch.final_belief))),
        "nees_dof": system.n,
        "landmark_sightings": float(np.mean(batch.landmark_sightings)),
        "robot_sightings": float(np.mean(batch.robot_sightings)),
        # per sensing step, so the fraction does not depend on dt (nor on the sensor rate)
        "mutual_visibility_fraction": (
            float(np.mean(batch.mutual_steps)) / batch.sensing_steps
            if R > 1 and batch.sensing_steps > 0
            else float("nan")
        ),
        "min_obstacle_clearance": (float(np.min(clearance)) if sc.obstacle_list else float("nan")),
        "evaluation_runs": int(runs),
    }
    return metrics
