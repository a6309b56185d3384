"""CasADi callbacks that run the casadi optimizer's IPOPT solves on the run's budget.

:class:`Objective` and :class:`ObjectiveGradient` hand every evaluation IPOPT asks for to a
:class:`Ledger`, which charges it to the runner's meter (1 per cost,
:data:`~activeslam.optimizers.budget.GRADIENT_COST` per gradient, repeated points served from a
small cache) and refuses (NaN) what the budget cannot pay; nothing is raised inside IPOPT.
:class:`Iterations` is IPOPT's iteration callback; :class:`StageMonitor`, which it calls, writes
the history rows and stops IPOPT when the stage has stalled or the budget could not pay for one
more iteration at the dearest pace seen so far (the scoring reserve kept back).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import casadi as ca
import numpy as np

from activeslam.optimizers.budget import GRADIENT_COST


class Ledger:
    """Counts, charges and caches the symbolic evaluations of one start on ``meter`` (the
    runner's :class:`~activeslam.optimizers.runner.Meter`), keeping ``reserve`` rollouts back
    for scoring the start's plans; what the budget cannot pay is refused (NaN, uncharged).
    """

    def __init__(self, meter: Any, reserve: int) -> None:
        self.meter, self.reserve = meter, reserve
        self.n_cost = self.n_grad = self.n_refused = 0

    def stage(self, fns: tuple[Any, Any]) -> None:
        """Begin a stage with its CasADi ``(cost, cost_and_gradient)`` Functions."""
        self.fns, self.refused = fns, False
        self._cache: dict[bytes, tuple] = {}  # theta -> (f, grad or None), the last 8 stored

    def spent(self) -> int:
        """Rollout-equivalents this start has spent."""
        return int(self.meter.spent())

    def affordable(self, k: int) -> bool:
        """Whether the start can pay ``k`` more, the reserve kept back (iterations not counted:
        the monitor stops IPOPT).
        """
        return self.meter.exhausted(k + self.reserve, iterations=False) is None

    def refusal_reason(self) -> str:
        """The budget a refused evaluation ran into."""
        reason = self.meter.exhausted(0, iterations=False)
        return "max_rollouts" if reason is None else str(reason)

    def _pay(self, k: int) -> bool:
        if not self.affordable(k):
            self.refused, self.n_refused = True, self.n_refused + 1
            return False
        self.meter.charge(k)
        return True

    def _store(self, key: bytes, f: float, grad: np.ndarray | None) -> None:
        self._cache.pop(key, None)
        self._cache[key] = (f, grad)
        if len(self._cache) > 8:
            del self._cache[next(iter(self._cache))]

    def value(self, theta: np.ndarray) -> float:
        """The symbolic cost at ``theta``: cached, charged 1, or NaN when refused."""
        key = theta.tobytes()
        if key in self._cache:
            return self._cache[key][0]
        if not self._pay(1):
            return float("nan")
        self.n_cost += 1
        f = float(self.fns[0](theta))
        self._store(key, f, None)
        return f

    def gradient(self, theta: np.ndarray) -> np.ndarray:
        """The symbolic gradient at ``theta``: cached, charged ``GRADIENT_COST``, or NaN."""
        key = theta.tobytes()
        if self._cache.get(key, (None, None))[1] is not None:
            return self._cache[key][1]
        if not self._pay(GRADIENT_COST):
            return np.full(theta.shape, np.nan)
        self.n_grad += 1
        f, grad = self.fns[1](theta)
        grad = np.asarray(grad, float).ravel()
        self._store(key, float(f), grad)
        return grad


class Objective(ca.Callback):
    """``z -> f(theta(z))`` evaluated (and charged) by the ledger, its Jacobian likewise;
    ``theta``: the scaled coordinates to the plan (clipped to the box), ``scale``: their unit.
    One input ``z (m, 1)``, one scalar output (CasADi's defaults).
    """

    def __init__(
        self, name: str, ledger: Ledger, theta: Callable[[Any], np.ndarray], scale: np.ndarray
    ) -> None:
        ca.Callback.__init__(self)
        self.ledger, self.theta, self.scale, self.m = ledger, theta, scale, scale.size
        self._jac: ObjectiveGradient | None = None
        self.construct(name, {})

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        """``z`` is a dense ``(m, 1)`` column."""
        return ca.Sparsity.dense(self.m, 1)

    def eval(self, arg: Sequence[ca.DM]) -> list[float]:
        """``[f(theta(z))]``, charged by the ledger (NaN when refused)."""
        return [self.ledger.value(self.theta(arg[0]))]

    def has_jacobian(self) -> bool:
        """The gradient comes from :class:`ObjectiveGradient`."""
        return True

    def get_jacobian(
        self, name: str, inames: Sequence[str], onames: Sequence[str], opts: Mapping[str, Any]
    ) -> ObjectiveGradient:
        """The :class:`ObjectiveGradient` of this objective (kept alive here)."""
        self._jac = ObjectiveGradient(name, self)
        return self._jac


class ObjectiveGradient(ca.Callback):
    """``(z, f) -> df/dz (1, m)`` for :class:`Objective` (one output)."""

    def __init__(self, name: str, objective: Objective) -> None:
        ca.Callback.__init__(self)
        self.objective = objective
        self.construct(name, {})

    def get_n_in(self) -> int:
        """Two inputs, ``z`` and ``f`` (CasADi's Jacobian signature)."""
        return 2

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        """``z`` a dense ``(m, 1)`` column, ``f`` a scalar."""
        return ca.Sparsity.dense(self.objective.m, 1) if i == 0 else ca.Sparsity.dense(1, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        """``df/dz`` is a dense ``(1, m)`` row."""
        return ca.Sparsity.dense(1, self.objective.m)

    def eval(self, arg: Sequence[ca.DM]) -> list[ca.DM]:
        """``[df/dz] = [scale * df/dtheta]``, charged by the ledger (NaN when refused)."""
        obj = self.objective
        grad = obj.ledger.gradient(obj.theta(arg[0]))
        return [ca.DM(grad * obj.scale).T]


class Iterations(ca.Callback):
    """IPOPT's iteration callback: hands each iterate on, one output ``stop``."""

    def __init__(self, name: str, nx: int, ng: int, on_iterate: Callable[..., bool]) -> None:
        ca.Callback.__init__(self)
        self.nx, self.ng, self.on_iterate = nx, ng, on_iterate
        self.construct(name, {})

    def get_n_in(self) -> int:
        """One input per output of the NLP solver (``x``, ``f``, ``g``, multipliers)."""
        return ca.nlpsol_n_out()

    def get_name_in(self, i: int) -> str:
        """The solver output's name."""
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        """``stop``."""
        return "stop"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        """Dense ``x``, ``lam_x`` (``nx``) and ``g``, ``lam_g`` (``ng``), scalar ``f``, or empty."""
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg: Sequence[ca.DM]) -> list[int]:
        """Hand the iterate to ``on_iterate``; ``[1]`` asks IPOPT to stop, ``[0]`` to go on."""
        values = {ca.nlpsol_out(i): value for i, value in enumerate(arg)}
        x, g = (np.asarray(values[k], float).ravel() for k in ("x", "g"))
        return [1 if self.on_iterate(x, float(values["f"]), g) else 0]


class StageMonitor:
    """One IPOPT stage of one start, as the iteration callback sees it (module docstring).

    Args:
        opt: the casadi optimizer (``stall_tol``, ``stall_patience``).
        ledger: the start's :class:`Ledger`.
        to_theta: ``z -> theta`` (scaled coordinates to plan, clipped to the bounds).
        lbg, ubg: the stage's constraint bounds (untightened: the rows' feasibility).
        labels: ``start``/``stage``/``sharpness`` columns of the stage's rows.
        theta0: the stage's start plan.
        pace: the run's ``{"rollouts", "seconds"}``, the most one iteration has cost.
        callback: the meter's ``record``.
    """

    def __init__(
        self,
        opt: Any,  # the casadi optimizer (imported here it would loop the modules)
        ledger: Ledger,
        to_theta: Callable[[np.ndarray], np.ndarray],
        lbg: np.ndarray,
        ubg: np.ndarray,
        labels: dict[str, Any],
        theta0: np.ndarray,
        pace: dict[str, float],
        callback: Callable[[dict[str, Any]], Any],
    ) -> None:
        self.opt, self.ledger, self.to_theta, self.lbg, self.ubg = opt, ledger, to_theta, lbg, ubg
        self.labels, self.previous, self.pace, self.callback = labels, theta0, pace, callback
        self.iterates: list[tuple[np.ndarray, float, bool]] = []  # (theta, f, feasible)
        self.window: list[Any] = []  # recent objectives, None for an infeasible one
        self.ipopt_iter, self.stop, self.stalled, self.stage_best = 0, None, False, np.inf
        self.mark = (ledger.spent(), time.perf_counter())

    def __call__(self, z: np.ndarray, f: float, g: np.ndarray) -> bool:
        """Record an iterate; True stops IPOPT."""
        theta = self.to_theta(z)
        viol = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0) if g.size else np.zeros(0)
        max_viol = float(viol.max()) if viol.size else 0.0
        feasible = max_viol <= 0.0
        self.iterates.append((theta, f, feasible))
        k, self.ipopt_iter = self.ipopt_iter, self.ipopt_iter + 1
        if feasible and np.isfinite(f):
            self.stage_best = min(self.stage_best, f)
        if k > 0:  # iteration 0 is the start point, not an iteration
            self.callback(
                {
                    "objective": f,
                    "stage_best": self.stage_best,
                    "step_norm": float(np.linalg.norm(theta - self.previous)),
                    "constraint_fraction": float(np.mean(viol <= 0.0)) if viol.size else 1.0,
                    "max_violation": max_viol,
                    **self.labels,
                    "ipopt_iter": k,
                }
            )
            self._watch_stall(f if feasible and np.isfinite(f) else None, f)
        self.previous = theta
        if self.ledger.refused or self.stalled:
            return True
        return self._watch_pace()

    def _watch_stall(self, value: float | None, f: float) -> None:
        """The stall rule: the objective within a relative band for ``stall_patience``
        feasible iterations (``None``: infeasible, which resets it).
        """
        patience, w = self.opt.stall_patience, self.window
        w.append(value)
        del w[: -1 - patience]
        band = self.opt.stall_tol * max(abs(f), 1e-12)
        if self.opt.stall_tol > 0 and len(w) > patience and None not in w:
            self.stalled |= max(w) - min(w) <= band

    def _watch_pace(self) -> bool:
        """Stop unless the budget can pay for the next iteration at the dearest pace seen."""
        spent, now = self.ledger.spent(), time.perf_counter()
        pace = self.pace
        pace["rollouts"] = max(pace["rollouts"], spent - self.mark[0])
        pace["seconds"] = max(pace["seconds"], now - self.mark[1])
        self.mark = (spent, now)
        need = max(1 + GRADIENT_COST, pace["rollouts"])
        self.stop = self.ledger.meter.exhausted(need + self.ledger.reserve, pace["seconds"])
        return self.stop is not None

    def handed_on(self, fallback: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """The plan the stage hands on: its feasible iterate with the lowest finite objective,
        else its last iterate with a finite objective, else ``fallback``.
        """
        finite = [(theta, f, ok) for theta, f, ok in self.iterates if np.isfinite(f)]
        feasible = [(theta, f) for theta, f, ok in finite if ok]
        if feasible:
            fallback = min(feasible, key=lambda item: item[1])[0]
        elif finite:
            fallback = finite[-1][0]
        return np.clip(np.asarray(fallback, float), lower, upper)
