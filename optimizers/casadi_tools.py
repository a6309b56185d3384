"""CasADi helpers shared by the gradient-based optimizers (SCP, the IPOPT baseline).

A problem's ``symbolic(sharpness=None)`` form offers ``cost(theta)`` (a scalar CasADi expression
of ``theta (m,)``) and ``constraints(theta)`` (a list of ``(expr, lower, upper)``); these turn it
into compiled CasADi Functions. Their evaluations are charged as
:mod:`activeslam.optimizers.budget` states, through the runner's meter.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from activeslam.optimizers.budget import GRADIENT_COST


def _bound(value: Any, n: int, name: str) -> np.ndarray:  # value: a number or array-like
    """A constraint bound (scalar or ``(n,)``, +-inf allowed) as an ``(n,)`` array."""
    arr = np.asarray(value, float).ravel()
    if arr.size == 1:
        return np.full(n, arr[0])
    if arr.size != n or np.any(np.isnan(arr)):
        raise ValueError(f"{name}: expected a number or {n} numbers (no NaN), got {value!r}")
    return arr.copy()


# sym: a problem's symbolic form; theta and g: CasADi SX or MX
def stack_constraints(sym: Any, theta: Any) -> tuple[Any, np.ndarray, np.ndarray]:
    """``sym.constraints(theta)`` stacked into one column: ``(g, lbg (n,), ubg (n,))``; a
    ``ValueError`` names a bad item (not ``(expr, lower, upper)``, or bounds of the wrong size).
    """
    exprs, lbs, ubs = [], [], []
    for k, item in enumerate(sym.constraints(theta)):
        try:
            expr, lo, hi = item
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"problem.symbolic: constraint {k}: expected (expr, lower, upper), got {item!r}"
            ) from exc
        expr = ca.vec(expr)
        n = expr.numel()
        exprs.append(expr)
        lbs.append(_bound(lo, n, f"problem.symbolic: constraint {k} lower bound"))
        ubs.append(_bound(hi, n, f"problem.symbolic: constraint {k} upper bound"))
    g = ca.vertcat(*exprs) if exprs else type(theta)(0, 1)
    return (
        g,
        np.concatenate(lbs) if lbs else np.zeros(0),
        np.concatenate(ubs) if ubs else np.zeros(0),
    )


def scalar_cost(sym: Any, theta: Any) -> Any:
    """``sym.cost(theta)``, or ``ValueError`` unless it is a scalar CasADi expression."""
    f = sym.cost(theta)
    if not isinstance(f, (ca.SX, ca.MX)) or f.numel() != 1:
        raise ValueError(
            "problem.symbolic: cost(theta) must be a scalar CasADi expression of theta, "
            f"got {type(f).__name__}"
        )
    return f  # Any: CasADi's stubs type each Function argument as SX or MX, not the union


def tighten_bounds(
    lbg: np.ndarray, ubg: np.ndarray, margin: float
) -> tuple[np.ndarray, np.ndarray]:
    """The finite constraint bounds moved inwards by ``margin * max(1, |bound|)`` (a plan on a
    safety circle is infeasible for the numeric check); infinite bounds stay infinite.
    """
    lbg, ubg = np.array(lbg, float), np.array(ubg, float)
    lo, hi = np.isfinite(lbg), np.isfinite(ubg)
    lbg[lo] += margin * np.maximum(1.0, np.abs(lbg[lo]))
    ubg[hi] -= margin * np.maximum(1.0, np.abs(ubg[hi]))
    return lbg, ubg


@dataclass
class Linearization:
    """First-order data at one plan ``theta``: cost, gradient ``(m,)``, ``g (n_g,)``, ``J``."""

    cost: float
    grad: np.ndarray
    g: np.ndarray
    jac: np.ndarray  # (n_g, m)

    @property
    def finite(self) -> bool:
        """Cost, gradient, constraints and their Jacobian are all finite."""
        return bool(
            np.isfinite(self.cost)
            and np.all(np.isfinite(self.grad))
            and np.all(np.isfinite(self.g))
            and np.all(np.isfinite(self.jac))
        )


class SymbolicModel:
    """Compiled CasADi Functions of a problem's ``symbolic()`` form.

    Args:
        problem: offers ``dim`` and ``symbolic(sharpness)`` (see the module docstring).
        sharpness: passed to ``problem.symbolic`` (``None``: the problem's default smoothing).
        symbol: ``"MX"`` (matrix graph: a problem's folded rollout Functions stay one call) or
            ``"SX"`` (scalar graph: inlines everything; fine for small expressions only).

    Raises:
        ValueError: the problem has no ``symbolic`` form, or it is malformed.
    """

    def __init__(self, problem: Any, sharpness: float | None = None, symbol: str = "MX") -> None:
        require_symbolic(problem, "gradient-based optimizers")
        if symbol not in ("SX", "MX"):
            raise ValueError(f"symbol: expected 'SX' or 'MX', got {symbol!r}")
        sym = problem.symbolic() if sharpness is None else problem.symbolic(sharpness)
        m = int(problem.dim)
        # SX or MX: CasADi's stubs type each Function argument as one of them, not the union
        theta: Any = (ca.SX if symbol == "SX" else ca.MX).sym("theta", m)
        cost = scalar_cost(sym, theta)
        g, self.lbg, self.ubg = stack_constraints(sym, theta)
        self.dim, self.n_constraints = m, int(g.numel())
        self._theta, self._f_expr = theta, cost
        self._g = ca.Function("constraints", [theta], [g])
        self._lin = ca.Function(
            "linearize", [theta], [cost, ca.gradient(cost, theta), g, ca.jacobian(g, theta)]
        )
        self._hess: Any = None  # built on first use

    def constraint_values(self, theta: np.ndarray) -> np.ndarray:
        """The stacked constraints ``g (n_g,)`` at ``theta`` (not charged)."""
        return np.asarray(self._g(np.asarray(theta, float)), float).ravel()

    def linearize(self, theta: np.ndarray) -> Linearization:
        """Cost, gradient, constraint values and Jacobian at ``theta (m,)``
        (:meth:`linearization_cost` rollout-equivalents).
        """
        f, grad, g, jac = self._lin(np.asarray(theta, float))
        return Linearization(
            float(f),
            np.asarray(grad, float).ravel(),
            np.asarray(g, float).ravel(),
            np.asarray(jac, float).reshape(self.n_constraints, self.dim),
        )

    def hessian(self, theta: np.ndarray) -> np.ndarray:
        """The cost Hessian ``(m, m)`` at ``theta`` (:meth:`hessian_cost` rollout-equivalents)."""
        if self._hess is None:
            self._hess = ca.Function(
                "hessian", [self._theta], [ca.hessian(self._f_expr, self._theta)[0]]
            )
        return np.asarray(self._hess(np.asarray(theta, float)), float)

    def linearization_cost(self, gradient_cost: int = GRADIENT_COST) -> int:
        """Rollout-equivalents of :meth:`linearize`: one gradient (constraints are free)."""
        return int(gradient_cost)

    def hessian_cost(self, gradient_cost: int = GRADIENT_COST) -> int:
        """Rollout-equivalents of :meth:`hessian`: ``gradient_cost * m``."""
        return int(gradient_cost) * self.dim


def require_symbolic(problem: object, who: str) -> None:
    """``ValueError`` unless ``problem`` offers ``symbolic()``, which ``who`` needs."""
    if not callable(getattr(problem, "symbolic", None)):
        raise ValueError(  # noqa: TRY004 (the project reports bad input as ValueError)
            f"problem: {type(problem).__name__} has no symbolic() form, which {who} needs"
        )


# sym: a problem's symbolic form; the three Functions are CasADi's (Any to its stubs' users)
def compiled_functions(sym: Any, m: int) -> tuple[Any, Any, Any, np.ndarray, np.ndarray]:
    """``(cost, cost_and_gradient, constraints, lbg, ubg)`` of a symbolic form.

    Uses the form's ready ``cost_function`` / ``cost_gradient_function`` /
    ``constraint_function`` where it has them (the planning problem's), else builds them from
    ``cost(theta)`` and ``constraints(theta)`` on an MX symbol.
    """
    theta = ca.MX.sym("theta", m)
    f_fn = getattr(sym, "cost_function", None)
    fg_fn = getattr(sym, "cost_gradient_function", None)
    if f_fn is None or fg_fn is None:
        f = scalar_cost(sym, theta)
        f_fn = ca.Function("cost", [theta], [f])
        fg_fn = ca.Function("cost_gradient", [theta], [f, ca.gradient(f, theta)])
    g_fn = getattr(sym, "constraint_function", None)
    if g_fn is not None:
        return f_fn, fg_fn, g_fn, np.asarray(sym.lbg, float), np.asarray(sym.ubg, float)
    g, lbg, ubg = stack_constraints(sym, theta)
    return f_fn, fg_fn, ca.Function("constraints", [theta], [g]), lbg, ubg


def accepts_keyword(fn: Callable[..., Any], name: str) -> bool:
    """Whether callable ``fn`` takes a keyword argument ``name``."""
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False
    return name in params or any(p.kind is p.VAR_KEYWORD for p in params.values())


def stage_functions(
    problem: Any, sharpness: float | None, constraint_stride: int = 1
) -> tuple[Any, Any, Any, np.ndarray, np.ndarray]:
    """:func:`compiled_functions` of ``problem.symbolic(sharpness)`` (``constraint_stride``
    passed where the problem's ``symbolic`` takes it).
    """
    require_symbolic(problem, "the casadi optimizer")
    kwargs = {}
    if constraint_stride != 1 and accepts_keyword(problem.symbolic, "constraint_stride"):
        kwargs["constraint_stride"] = constraint_stride
    sym = (
        problem.symbolic(sharpness, **kwargs)
        if sharpness is not None or kwargs
        else problem.symbolic()
    )
    return compiled_functions(sym, int(problem.dim))
