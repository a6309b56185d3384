"""Batched gradient planner: many starts descend in parallel by Adam on torch autograd.

The problem's smoothed form offers ``torch_cost(thetas) -> (cost (K,), violation (K,))``, the
smoothed rollout of K plans at once (``violation``: the summed squared shortfall of the obstacle
clearances). Each start ``k`` descends in coordinates ``w`` of the standardized space's spread
at its own plan, ``theta_k(w) = clip(theta_k0 + D w, lower, upper)`` with ``D = d plan / d z``
at the space's origin (central differences of ``space.to_plan``, not charged: kinematics
only): a step of 1 in ``w`` moves a plan as far as one standard deviation of the start
distribution, whose shape already equalises how far each direction moves the end points.
Each iteration:

1. ``f_i = cost_i + penalty * violation_i`` for the K starts and its gradient (one backward pass);
2. per start, if ``f_i`` did not rise above the start's last accepted value the point is
   accepted: Adam's moments (Kingma & Ba 2015) take its gradient, the rate grows by
   :data:`GROW` and the next point is ``u - rate * adam_direction``; otherwise the start goes
   back to its accepted point, drops its momentum and retries along the preconditioned gradient
   there at :data:`SHRINK` times the rate;
3. every ``score_every`` iterations, and at the end, the K accepted plans are scored by
   ``problem.evaluate``.

Starts: the best ``starts`` of the start plan and ``screen`` scored draws of the start
distribution (a local method descends the basin it starts in, and the start plan's is often a
poor one); a start whose objective is not finite is frozen. ``converged``: no start improved
its accepted objective by more than ``tol`` (relative) over ``patience`` iterations; the runner
then restarts with what is left (``restarts``), each restart screened again.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from activeslam.core.arrays import torch_device
from activeslam.core.params import Integer, ParameterError, Real, validated
from activeslam.optimizers.budget import GRADIENT_COST, Budget
from activeslam.optimizers.restart_policy import RestartPolicy
from activeslam.optimizers.runner import Meter

#: Adam's moment decays and denominator guard (Kingma & Ba 2015's values)
BETA1, BETA2, EPS = 0.9, 0.999, 1e-8
#: backtracking: the rate's factor after a rejected and after an accepted step
SHRINK, GROW = 0.5, 1.1


class TorchAdam:
    """Projected Adam from ``starts`` starts at once on the problem's smoothed torch cost.

    Args:
        starts: plans descending in parallel (>= 1).
        screen: draws of the start distribution scored first, the best ``starts`` of them and
            the start plan descended (>= 0).
        restarts: further starts after one converges (>= 0; ``None``: until the budget is
            spent), each screened anew (around a draw of the start distribution).
        learning_rate: Adam's initial step, in units of the start distribution's spread (> 0).
        sharpness: smoothing passed to ``problem.symbolic`` (``None``: the problem's default).
        penalty: weight of the squared constraint shortfall (>= 0).
        score_every: score the current plans with ``problem.evaluate`` every this many
            iterations (and at the end).
        tol, patience: the convergence test (relative improvement, iterations).
        device: torch device of the rollout (``"cpu"`` or ``"cuda"``).
        max_iterations, max_rollouts, max_wall_time_s: the budget (iterations: Adam steps).
    """

    name = "torch_adam"
    converges = True

    _parameter_constraints = {
        "starts": [Integer(1)],
        "screen": [Integer(0)],
        "restarts": [Integer(0), None],
        "learning_rate": [Real(0, closed="neither")],
        "sharpness": [Real(0, closed="neither"), None],
        "penalty": [Real(0)],
        "score_every": [Integer(1)],
        "tol": [Real(0)],
        "patience": [Integer(1)],
    }

    @validated
    def __init__(
        self,
        starts: int,
        screen: int,
        restarts: int | None,
        learning_rate: float,
        sharpness: float | None,
        penalty: float,
        score_every: int,
        tol: float,
        patience: int,
        device: str,
        max_iterations: int | None,
        max_rollouts: int | None,
        max_wall_time_s: float | None,
    ) -> None:
        self.starts, self.screen, self.learning_rate = starts, screen, learning_rate
        self.sharpness, self.penalty, self.score_every = sharpness, penalty, score_every
        self.tol, self.patience, self.device = tol, patience, _check_device(device)
        self.restarts = RestartPolicy.local(screen=1, limit=restarts)
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)

    def _objective(self, problem):
        sym = problem.symbolic(self.sharpness) if self.sharpness is not None else problem.symbolic()
        fn = getattr(sym, "torch_cost", None)
        if not callable(fn):
            raise ValueError(  # noqa: TRY004 -- a bad config value, named like every other
                f"problem: the smoothed form of {type(problem).__name__} "
                f"({type(sym).__name__}) has no torch_cost(thetas) -> (cost, violation); "
                "torch_adam needs one (use casadi, scp or a sampling optimizer)"
            )
        return fn

    def _starts(self, meter: Meter, rng: np.random.Generator) -> np.ndarray:
        """The ``starts`` best of the start plan and ``screen`` scored draws (fewer draws when
        the budget is short; unscored draws make up the count when ``screen < starts - 1``).
        """
        n = int(min(self.screen, max(0.0, meter.left() - self.starts * GRADIENT_COST)))
        k = max(n, self.starts - 1)
        draws = meter.draws(k, rng) if k else np.empty((0, meter.start_plan.size))
        costs = np.concatenate([[meter.start_cost], meter.evaluate(draws[:n]) if n else []])
        pool = np.vstack([meter.start_plan[None], draws[:n]])
        best = pool[np.argsort(costs, kind="stable")[: self.starts]]
        return np.vstack([best, draws[n:]])[: self.starts]

    def descend(self, meter: Meter, rng: np.random.Generator) -> dict[str, Any]:
        """Adam with backtracking on every start at once, in the start spread's coordinates,
        until the budget or the convergence test stops it.
        """
        import torch

        fn = self._objective(meter.problem)
        lower, upper = np.asarray(meter.lower, float), np.asarray(meter.upper, float)
        thetas = self._starts(meter, rng)
        jac = _spread(meter.space)
        kw: dict[str, Any] = {"dtype": torch.float64, "device": self.device}
        lo_t, hi_t = torch.as_tensor(lower, **kw), torch.as_tensor(upper, **kw)
        origin, jac_t = torch.as_tensor(thetas, **kw), torch.as_tensor(jac, **kw)
        u = torch.zeros_like(origin)  # the point being evaluated (w, per start)
        base = u.clone()  # each start's last accepted point
        first, second = torch.zeros_like(u), torch.zeros_like(u)  # Adam's moments
        g_base = torch.zeros_like(u)  # the gradient at each start's accepted point
        lr = torch.full((self.starts, 1), self.learning_rate, **kw)
        accepted_f = torch.full((self.starts,), np.inf, **kw)
        steps = torch.zeros((self.starts, 1), **kw)  # accepted steps per start (bias correction)
        per_step = self.starts * GRADIENT_COST
        trail: list[np.ndarray] = []
        iteration, status = 0, None

        def plans() -> np.ndarray:
            return np.clip(thetas + base.cpu().numpy() @ jac.T, lower, upper)

        def score() -> None:
            if meter.exhausted(self.starts, iterations=False) is None:
                meter.evaluate(plans())

        while True:
            status = meter.exhausted(per_step)
            if status is not None or not meter.charge(per_step):
                break
            point = u.clone().requires_grad_(True)
            cost, violation = fn(torch.clamp(origin + point @ jac_t.T, lo_t, hi_t))
            objective = cost + self.penalty * violation
            finite = torch.isfinite(objective)
            torch.where(finite, objective, torch.zeros_like(objective)).sum().backward()
            f = torch.where(finite, objective.detach(), torch.full_like(accepted_f, np.inf))
            with torch.no_grad():
                assert point.grad is not None  # set by backward() above
                grad = torch.where(finite[:, None], point.grad, torch.zeros_like(u))
                ok = (f <= accepted_f)[:, None]
                accepted_f = torch.where(ok[:, 0], f, accepted_f)
                base = torch.where(ok, u, base)
                lr = torch.where(ok, lr * GROW, lr * SHRINK)
                first = torch.where(ok, BETA1 * first + (1 - BETA1) * grad, first)
                second = torch.where(ok, BETA2 * second + (1 - BETA2) * grad * grad, second)
                steps = steps + ok
                g_base = torch.where(ok, grad, g_base)
                # a rejected start drops its momentum (its direction need not descend): it
                # retries along the preconditioned gradient at its accepted point, which does
                first = torch.where(ok, first, g_base * (1 - BETA1**steps))
                scale = (second / (1 - BETA2 ** steps.clamp(min=1))).sqrt() + EPS
                direction = first / (1 - BETA1 ** steps.clamp(min=1)) / scale
                u = base - lr * direction  # the box: applied to the plan (clip above)
            iteration += 1
            values = accepted_f.cpu().numpy()
            trail.append(values.copy())
            if iteration % self.score_every == 0:
                score()
            spread = plans().std(axis=0) if self.starts > 1 else np.zeros(lower.size)
            fin = values[np.isfinite(values)]
            meter.record(
                {
                    "smoothed_best": float(values.min()),
                    "smoothed_mean": float(fin.mean()) if fin.size else np.inf,
                    "start_spread": float(np.linalg.norm(spread)),
                    "learning_rate": float(lr.max()),
                }
            )
            if len(trail) > self.patience and np.isfinite(values).any():
                old, new = trail[-1 - self.patience], trail[-1]
                with np.errstate(invalid="ignore"):
                    gain = (old - new) / np.maximum(np.abs(old), 1e-300)
                if np.all(~np.isfinite(new) | (gain <= self.tol)):
                    status = "converged"
                    break
        if iteration % self.score_every != 0:
            score()  # the final plans, where the budget allows
        # the plans it ends with: the runner's last batch would be the screen, not the search
        return {"status": status, "torch_adam_starts": self.starts, "population": plans()}


def _spread(space: Any, h: float = 1e-3) -> np.ndarray:
    """``D (m, m) = d plan / d z`` at the origin of ``space`` (central differences)."""
    steps = h * np.eye(space.dim)
    return ((space.to_plan(steps) - space.to_plan(-steps)) / (2 * h)).T


def _check_device(device: object) -> str:
    """The ``device`` argument: a torch device name; CUDA only where it is available."""
    try:
        return torch_device(device, "device")
    except ValueError as exc:  # as a ParameterError, so that the app names the config key
        raise ParameterError.because("device", str(exc).partition(": ")[2]) from None
