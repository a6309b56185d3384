"""Batched gradient planner: many starts descend in parallel by Adam on torch autograd.

The problem's smoothed form (``problem.symbolic(sharpness)``, as for casadi and scp) offers
``torch_cost(thetas) -> (cost (K,), violation (K,))``: the smoothed belief rollout of K plans at
once on torch tensors (:mod:`activeslam.smoothed` for the planning problem; the test functions'
own formula for :class:`optimizers.problems.FunctionProblem`), ``violation >= 0`` the summed
squared shortfall of its constraints (obstacle clearances). One backward pass gives every start's
gradient. Each iteration:

1. ``f_i = cost_i + penalty * violation_i`` for the K starts, and its gradient (autograd);
2. one Adam step (Kingma & Ba 2015) per start, in coordinates normalised to the box,
   ``u = (theta - lower) / (upper - lower)``, so one learning rate suits every plan parameter
   (accelerations in rad/s^2, duration fractions in [0, 1]); then ``u`` is clipped to
   ``[0, 1]`` (projected Adam);
3. the learning rate decays geometrically (``lr_decay`` per iteration): Adam's step has a
   roughly constant length ``lr``, so without decay it circles the optimum at that distance;
4. every ``score_every`` iterations, and at the end, the K current plans are scored by
   ``problem.evaluate`` -- the exact (unsmoothed) model every optimizer is judged by -- so the
   result is the best plan so far under the same numbers as cem's or casadi's.

Starts: the first is the problem's ``init_mean``, the others draws from
``N(init_mean, init_std^2)`` clipped to the box (the sampling planners' start distribution). A
start whose smoothed objective is not finite is frozen (its gradient is zeroed).

Budget: every gradient is charged :data:`optimizers.casadi_tools.GRADIENT_COST`
rollout-equivalents per start, as for every gradient optimizer, and every scored plan one
rollout; ``max_iterations`` counts Adam steps. It stops as ``converged`` when no start improved
its smoothed objective by more than ``tol`` (relative) over the last ``patience`` iterations.

The obstacle penalty replaces IPOPT's constraints (Adam has none): ``penalty`` (per m^4 of
squared shortfall) must make a plan that enters a safety circle costlier than any plan that
does not; the exact scoring makes such plans infeasible (``+inf``) anyway, so the penalty only
steers the descent.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from optimizers.base import HISTORY_COLUMNS, Budget, Optimizer, OptimizeResult, finite_costs
from optimizers.casadi_tools import GRADIENT_COST
from slambase.validation import check_scalar


class TorchAdam(Optimizer):
    """Projected Adam from ``starts`` starts at once on the problem's smoothed torch cost.

    Args:
        starts: plans descending in parallel (>= 1).
        learning_rate: Adam's initial step, in box-normalised units (> 0).
        lr_decay: learning-rate factor per iteration, in (0, 1].
        sharpness: smoothing passed to ``problem.symbolic`` (``None``: the problem's default).
        penalty: weight of the squared constraint shortfall (>= 0).
        score_every: score the current plans with ``problem.evaluate`` every this many
            iterations (and at the end).
        tol, patience: the convergence test (relative improvement, iterations).
        device: torch device of the rollout (``"cpu"`` or ``"cuda"``).
        max_iterations, max_rollouts, max_wall_time_s: the :class:`~optimizers.base.Budget`.
    """

    name = "torch_adam"

    def __init__(self, starts: int, learning_rate: float, lr_decay: float,
                 sharpness: float | None, penalty: float, score_every: int, tol: float,
                 patience: int, device: str, max_iterations: int | None,
                 max_rollouts: int | None, max_wall_time_s: float | None):
        self.starts = check_scalar("optimizer.starts", starts, integer=True, minimum=1)
        self.learning_rate = check_scalar("optimizer.learning_rate", learning_rate,
                                          positive=True)
        self.lr_decay = check_scalar("optimizer.lr_decay", lr_decay, positive=True)
        if self.lr_decay > 1:
            raise ValueError(f"optimizer.lr_decay: expected a value in (0, 1], got {lr_decay!r}")
        self.sharpness = None if sharpness is None else check_scalar(
            "optimizer.sharpness", sharpness, positive=True)
        self.penalty = check_scalar("optimizer.penalty", penalty, nonnegative=True)
        self.score_every = check_scalar("optimizer.score_every", score_every, integer=True,
                                        minimum=1)
        self.tol = check_scalar("optimizer.tol", tol, nonnegative=True)
        self.patience = check_scalar("optimizer.patience", patience, integer=True, minimum=1)
        self.device = _check_device(device)
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)

    def rollouts_per_iteration(self) -> int:
        return self.starts * GRADIENT_COST

    def _objective(self, problem):
        sym = problem.symbolic(self.sharpness) if self.sharpness is not None \
            else problem.symbolic()
        fn = getattr(sym, "torch_cost", None)
        if not callable(fn):
            raise ValueError(  # noqa: TRY004 -- a bad config value, named like every other
                f"problem: the smoothed form of {type(problem).__name__} "
                f"({type(sym).__name__}) has no torch_cost(thetas) -> (cost, violation); "
                "torch_adam needs one (use casadi, scp or a sampling optimizer)")
        return fn

    def minimize(self, problem, rng: np.random.Generator, callback=None) -> OptimizeResult:
        import torch

        fn = self._objective(problem)
        lower, upper = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
        mean, std = np.asarray(problem.init_mean, float), np.asarray(problem.init_std, float)
        thetas = np.clip(mean + std * rng.standard_normal((self.starts, mean.size)), lower, upper)
        thetas[0] = np.clip(mean, lower, upper)
        span = np.where(upper > lower, upper - lower, 1.0)
        kw = {"dtype": torch.float64, "device": self.device}
        lo_t, span_t = torch.as_tensor(lower, **kw), torch.as_tensor(span, **kw)
        u = torch.tensor((thetas - lower) / span, **kw, requires_grad=True)
        adam = torch.optim.Adam([u], lr=self.learning_rate)
        decay = torch.optim.lr_scheduler.ExponentialLR(adam, gamma=self.lr_decay)
        start_rollouts = problem.rollouts
        per_step = self.starts * GRADIENT_COST
        best_smooth = np.full(self.starts, np.inf)
        trail: list[np.ndarray] = []  # best smoothed objective per start, per iteration
        rows, iteration, status, feasible = [], 0, None, np.nan

        def plans() -> np.ndarray:
            return np.clip(lower + span * u.detach().cpu().numpy(), lower, upper)

        def score() -> float:
            if problem.exhausted(0, self.starts) is not None:  # rollouts and time only
                return np.nan
            costs = finite_costs(problem.evaluate(plans(), rng).total)
            return float(np.isfinite(costs).mean())

        while True:
            status = self.budget.exhausted(iteration, problem.rollouts - start_rollouts,
                                           problem.elapsed(), per_step)
            if status is not None:
                break
            problem.charge(per_step)
            adam.zero_grad()
            cost, violation = fn(lo_t + span_t * u)
            objective = cost + self.penalty * violation
            finite = torch.isfinite(objective)
            torch.where(finite, objective, torch.zeros_like(objective)).sum().backward()
            with torch.no_grad():
                u.grad[~finite] = 0.0  # a start without a finite objective stays where it is
            adam.step()
            decay.step()
            with torch.no_grad():
                u.clamp_(0.0, 1.0)
            iteration += 1
            values = objective.detach().cpu().numpy()
            values = np.where(np.isfinite(values), values, np.inf)
            best_smooth = np.minimum(best_smooth, values)
            trail.append(best_smooth.copy())
            if iteration % self.score_every == 0:
                feasible = score()
            spread = plans().std(axis=0) if self.starts > 1 else np.zeros(mean.size)
            row = {"iteration": iteration, "gamma": float(values.min()),
                   "best": problem.best_cost,
                   "elite_mean_cost": float(values[np.isfinite(values)].mean())
                   if np.isfinite(values).any() else np.inf,
                   "std_norm": float(np.linalg.norm(spread)),
                   "rollouts": problem.rollouts, "feasible_fraction": feasible,
                   "wall_time_s": problem.elapsed(),
                   "torch_adam_lr": float(adam.param_groups[0]["lr"])}
            rows.append(row)
            if callback is not None:
                callback(row)
            if len(trail) > self.patience:
                old, new = trail[-1 - self.patience], trail[-1]
                gain = (old - new) / np.maximum(np.abs(old), 1e-300)
                if np.all(~np.isfinite(old) | (gain <= self.tol)) and np.isfinite(new).any():
                    status = "converged"
                    break
        if iteration % self.score_every != 0:
            score()  # the final plans, where the budget allows
        columns = [*HISTORY_COLUMNS, "torch_adam_lr"]
        return OptimizeResult(problem.best_theta, problem.best_cost, problem.rollouts, iteration,
                              problem.elapsed(), pd.DataFrame(rows, columns=columns), status,
                              info={"torch_adam_starts": self.starts})


def _check_device(device) -> str:
    """``optimizer.device``: a torch device name; CUDA only where it is available."""
    if not isinstance(device, str):
        raise ValueError(f"optimizer.device: expected 'cpu' or 'cuda', got {device!r}")  # noqa: TRY004
    import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as exc:
        raise ValueError(f"optimizer.device: expected 'cpu' or 'cuda', got {device!r}") from exc
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"optimizer.device: {device!r} requested but CUDA is not available "
                         "here (torch.cuda.is_available() is False); use cpu")
    if dev.type not in ("cpu", "cuda"):
        raise ValueError(f"optimizer.device: expected 'cpu' or 'cuda', got {device!r}")
    return device
