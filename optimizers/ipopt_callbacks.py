"""CasADi callbacks that run the casadi optimizer's IPOPT solves on the run's budget.

IPOPT evaluates the objective and its gradient through :class:`Objective` and
:class:`ObjectiveGradient`, CasADi ``Callback`` s that hand every evaluation to a
:class:`Ledger`, which charges it to the runner's meter
(:meth:`activeslam.optimizers.runner.Meter.charge`) as it happens -- 1 rollout-equivalent per
cost, :data:`~activeslam.optimizers.budget.GRADIENT_COST` per gradient, points already
evaluated served from a small cache, uncharged. It checks the budget first and refuses (NaN)
what it cannot pay; nothing is raised inside IPOPT.

:class:`Iterations` is IPOPT's iteration callback; :class:`StageMonitor` is what it calls: it
records each iterate, hands a history row to the run, and stops IPOPT (``User_Requested_Stop``)
when the stage has stalled (``stall_tol``, ``stall_patience``) or the budget left could not pay
for one more iteration at the dearest pace seen so far (the most rollout-equivalents, and
seconds, any one iteration has taken, line search included), keeping the start's scoring batch
in reserve. The pace rule is what keeps refusals -- and CasADi's "NaN detected" warning that
they cause -- out of ordinary runs.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import casadi as ca
import numpy as np

from activeslam.optimizers.budget import GRADIENT_COST


class Ledger:
    """Counts, charges and caches the symbolic evaluations of one start (``meter``: the
    runner's :class:`~activeslam.optimizers.runner.Meter`; ``fns``: the stage's ``(cost,
    cost_and_gradient)`` Functions); refuses what the budget left cannot pay for (NaN,
    uncharged), so no evaluation ever overruns it.
    """

    # fns: CasADi Functions (untyped in CasADi's stubs)
    def __init__(self, meter: Any, fns: tuple[Any, Any]) -> None:
        self.meter, self.fns = meter, fns
        self.reserve = 0  # rollouts kept back for scoring the current start's plan
        self.n_cost = self.n_grad = self.n_refused = 0
        self.refused = False
        self._cache: list = []  # [(key, f, grad or None)], most recent last

    def spent(self) -> int:
        """Rollout-equivalents this start has spent."""
        return int(self.meter.spent())

    def affordable(self, k: int) -> bool:
        """Whether the start's share can pay ``k`` more (the scoring reserve kept back)."""
        # iterations are IPOPT's to count (StageMonitor stops it): the rollouts and the wall
        # time judge an evaluation
        return self.meter.exhausted(k + self.reserve, iterations=False) is None

    def refusal_reason(self) -> str:
        """The budget a refused evaluation ran into."""
        reason = self.meter.exhausted(0, iterations=False)
        return "max_rollouts" if reason is None else str(reason)

    def _lookup(self, key: bytes) -> Any:
        for entry in self._cache:
            if entry[0] == key:
                return entry
        return None

    def _store(self, key: bytes, f: float, grad: np.ndarray | None) -> None:
        self._cache = [e for e in self._cache if e[0] != key][-7:] + [(key, f, grad)]

    def value(self, theta: np.ndarray) -> float:
        """The symbolic cost at ``theta``: cached, charged 1, or NaN when refused."""
        key = theta.tobytes()
        hit = self._lookup(key)
        if hit is not None:
            return hit[1]
        if not self.affordable(1):
            self.refused = True
            self.n_refused += 1
            return float("nan")
        self.meter.charge(1)
        self.n_cost += 1
        f = float(self.fns[0](theta))
        self._store(key, f, None)
        return f

    def gradient(self, theta: np.ndarray) -> np.ndarray:
        """The symbolic gradient at ``theta``: cached, charged ``GRADIENT_COST``, or NaN."""
        key = theta.tobytes()
        hit = self._lookup(key)
        if hit is not None and hit[2] is not None:
            return hit[2]
        cost = GRADIENT_COST
        if not self.affordable(cost):
            self.refused = True
            self.n_refused += 1
            return np.full(theta.shape, np.nan)
        self.meter.charge(cost)
        self.n_grad += 1
        f, grad = self.fns[1](theta)
        grad = np.asarray(grad, float).ravel()
        self._store(key, float(f), grad)
        return grad


class Objective(ca.Callback):
    """``z -> f(theta(z))`` evaluated (and charged) by the ledger; its Jacobian likewise."""

    def __init__(
        self,
        name: str,
        ledger: Ledger,
        scale: np.ndarray,
        shift: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
    ) -> None:
        ca.Callback.__init__(self)
        self.ledger, self.scale, self.shift = ledger, scale, shift
        self.lower, self.upper = lower, upper
        self.m = scale.size
        self._jac: ObjectiveGradient | None = None
        self.construct(name, {})

    def theta(self, z: Any) -> np.ndarray:  # z: a CasADi DM or array-like
        """The plan ``theta(z) = shift + scale * z``, clipped to the box."""
        return np.clip(
            self.shift + self.scale * np.asarray(z, float).ravel(), self.lower, self.upper
        )

    def get_n_in(self) -> int:
        """One input, ``z``."""
        return 1

    def get_n_out(self) -> int:
        """One output, ``f``."""
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        """``z`` is a dense ``(m, 1)`` column."""
        return ca.Sparsity.dense(self.m, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        """``f`` is a scalar."""
        return ca.Sparsity.dense(1, 1)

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
    """``(z, f) -> df/dz (1, m)`` for :class:`Objective`."""

    def __init__(self, name: str, objective: Objective) -> None:
        ca.Callback.__init__(self)
        self.objective = objective
        self.construct(name, {})

    def get_n_in(self) -> int:
        """Two inputs, ``z`` and ``f`` (CasADi's Jacobian signature)."""
        return 2

    def get_n_out(self) -> int:
        """One output, ``df/dz``."""
        return 1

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
    """IPOPT's iteration callback: records each iterate, stops IPOPT when told to."""

    def __init__(
        self,
        name: str,
        nx: int,
        ng: int,
        on_iterate: Callable[[np.ndarray, float, np.ndarray], bool],
    ) -> None:
        ca.Callback.__init__(self)
        self.nx, self.ng, self.on_iterate = nx, ng, on_iterate
        self.construct(name, {})

    def get_n_in(self) -> int:
        """One input per output of the NLP solver (``x``, ``f``, ``g``, multipliers)."""
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        """One output, ``stop``."""
        return 1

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
        names = [ca.nlpsol_out(i) for i in range(ca.nlpsol_n_out())]
        values = dict(zip(names, arg, strict=True))
        stop = self.on_iterate(
            np.asarray(values["x"], float).ravel(),
            float(values["f"]),
            np.asarray(values["g"], float).ravel(),
        )
        return [1 if stop else 0]


class StageMonitor:
    """One IPOPT stage of one start, as the iteration callback sees it (module docstring).

    Args:
        opt: the casadi optimizer (``stall_tol``, ``stall_patience``).
        ledger: the start's :class:`Ledger`.
        to_theta: ``z -> theta`` (scaled coordinates to plan, clipped to the bounds).
        lbg, ubg: the stage's constraint bounds (untightened: the rows' feasibility).
        labels: ``start``/``stage``/``sharpness`` columns of the stage's rows.
        theta0: the stage's start plan; iterations: the start's IPOPT iterations so far.
        pace: the run's ``{"rollouts", "seconds"}``, the most one iteration has cost.
        callback: the meter's ``record``.
    """

    def __init__(
        self,
        opt: Any,  # the casadi optimizer (CasadiOpt; imported here it would loop the modules)
        ledger: Ledger,
        to_theta: Callable[[np.ndarray], np.ndarray],
        lbg: np.ndarray,
        ubg: np.ndarray,
        labels: dict[str, Any],
        theta0: np.ndarray,
        iterations: int,
        pace: dict[str, float],
        callback: Callable[[dict[str, Any]], Any],
    ) -> None:
        self.opt, self.ledger, self.to_theta, self.lbg, self.ubg = opt, ledger, to_theta, lbg, ubg
        self.labels, self.previous, self.iterations = labels, theta0, iterations
        self.pace, self.callback = pace, callback
        self.iterates: list[tuple[np.ndarray, float, bool]] = []  # (theta, f, feasible)
        # recent objectives, None for an infeasible one (min/max run once none is left)
        self.window: list[Any] = []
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
            self.iterations += 1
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
        patience = self.opt.stall_patience
        self.window.append(value)
        del self.window[: -1 - patience]
        if (
            self.opt.stall_tol > 0
            and len(self.window) > patience
            and None not in self.window
            and max(self.window) - min(self.window) <= self.opt.stall_tol * max(abs(f), 1e-12)
        ):
            self.stalled = True

    def _watch_pace(self) -> bool:
        """Stop while the budget can still pay for the next iteration at the dearest pace
        seen so far (an evaluation refused mid-iteration must hand IPOPT a NaN).
        """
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
            theta = min(feasible, key=lambda item: item[1])[0]
        elif finite:
            theta = finite[-1][0]
        else:
            theta = fallback
        return np.clip(np.asarray(theta, float), lower, upper)
