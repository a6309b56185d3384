"""SCP's convex subproblem: a trust-region QP (cvxpy) and the quadratic models it minimises.

Around the current plan ``theta_k``, in coordinates scaled by ``init_std`` (``theta = theta_k +
S delta``, ``S = diag(init_std)``), :class:`TrustRegionSubproblem` solves::

    minimise_delta   q_k^T delta + 1/2 delta^T B_k delta + rho (1^T s_lo + 1^T s_hi)
    subject to       lo <= delta <= hi                (trust region and parameter bounds, a box)
                     c_k + J_k S delta + s_lo >= lbg,  s_lo >= 0   (linearised constraints)
                     c_k + J_k S delta - s_hi <= ubg,  s_hi >= 0

with ``q_k = S grad f(theta_k)`` and ``c_k, J_k`` the constraint values and Jacobian; the L1
slacks keep the QP feasible. ``B_k`` (:class:`QuadraticModel`, SCP's ``hessian=``): ``"bfgs"``,
scipy's damped BFGS update (Nocedal & Wright, proc. 18.2) from the gradients at accepted plans;
``"exact"``, the CasADi Hessian projected onto the PSD cone; ``"proximal"``, ``proximal_weight *
I``.
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np
from scipy.optimize import BFGS

from activeslam.core.linalg import psd_sqrt
from activeslam.core.params import ParameterError

HESSIANS = ("bfgs", "exact", "proximal")
#: cvxpy solvers that take a convex QP (one of them must be installed to be chosen)
QP_SOLVERS = ("CLARABEL", "OSQP", "SCS", "PIQP", "PROXQP", "ECOS", "CVXOPT", "GUROBI", "MOSEK")


def check_solver(solver: object) -> str:
    """``solver`` upper-cased, or ``ParameterError`` naming the argument ``solver``."""
    if not isinstance(solver, str) or solver.upper() not in QP_SOLVERS:
        raise ParameterError("solver", f"a cvxpy QP solver ({', '.join(QP_SOLVERS)})", solver)
    if solver.upper() not in cp.installed_solvers():
        raise ParameterError.because(
            "solver", f"{solver!r} is not installed; installed: {cp.installed_solvers()}"
        )
    return solver.upper()


class TrustRegionSubproblem:
    """The convex QP above, built once with cvxpy parameters and re-solved.

    Args:
        dim: ``m``.
        n_lower, n_upper: numbers of linearised rows with a finite lower / upper bound.
        penalty: the slacks' L1 weight ``rho``.
        solver: a cvxpy QP solver name (``"CLARABEL"``, ``"OSQP"``, ...).
    """

    def __init__(self, dim: int, n_lower: int, n_upper: int, penalty: float, solver: str) -> None:
        self.solver, self.delta = solver, cp.Variable(dim, name="delta")
        self.factor = cp.Parameter((dim, dim), name="factor")  # F, with B = F^T F
        self.grad, self.lo, self.hi = (cp.Parameter(dim, name=n) for n in ("grad", "lo", "hi"))
        objective = 0.5 * cp.sum_squares(self.factor @ self.delta) + self.grad @ self.delta
        constraints = [self.delta >= self.lo, self.delta <= self.hi]
        self.a_lo = self.b_lo = self.a_hi = self.b_hi = None
        if n_lower:
            self.a_lo, self.b_lo = cp.Parameter((n_lower, dim)), cp.Parameter(n_lower)
            slack = cp.Variable(n_lower, nonneg=True)
            constraints.append(self.a_lo @ self.delta + slack >= self.b_lo)
            objective = objective + penalty * cp.sum(slack)
        if n_upper:
            self.a_hi, self.b_hi = cp.Parameter((n_upper, dim)), cp.Parameter(n_upper)
            slack = cp.Variable(n_upper, nonneg=True)
            constraints.append(self.a_hi @ self.delta - slack <= self.b_hi)
            objective = objective + penalty * cp.sum(slack)
        self.problem = cp.Problem(cp.Minimize(objective), constraints)

    def solve(
        self,
        factor: np.ndarray,
        grad: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        a_lo: np.ndarray | None = None,
        b_lo: np.ndarray | None = None,
        a_hi: np.ndarray | None = None,
        b_hi: np.ndarray | None = None,
    ) -> tuple[np.ndarray | None, str]:
        """``(delta (m,), status)``: ``delta`` ``None`` unless cvxpy's ``status`` is
        ``optimal`` / ``optimal_inaccurate`` with a finite step (``"solver_error"``: it raised).
        """
        self.factor.value, self.grad.value = factor, grad
        self.lo.value, self.hi.value = lo, hi
        if self.a_lo is not None and self.b_lo is not None:  # built together
            self.a_lo.value, self.b_lo.value = a_lo, b_lo
        if self.a_hi is not None and self.b_hi is not None:
            self.a_hi.value, self.b_hi.value = a_hi, b_hi
        try:
            with warnings.catch_warnings():  # "may be inaccurate": the status says so
                warnings.simplefilter("ignore", UserWarning)
                self.problem.solve(solver=self.solver)
        except (cp.error.SolverError, ValueError, ArithmeticError):
            return None, "solver_error"
        status = str(self.problem.status)
        delta = self.delta.value
        solved = status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
        if delta is None or not solved or not np.all(np.isfinite(delta)):
            return None, status
        return np.clip(np.asarray(delta, float), lo, hi), status


def psd_factor(matrix: np.ndarray) -> np.ndarray:
    """``F`` with ``F^T F`` = the PSD projection of the symmetric part of ``matrix``
    (eigenvalues floored at ``1e-8 max(1, |lambda|_max)``, so the QP stays strictly convex).
    """
    return psd_sqrt(matrix, method="eigh", floor=1e-8).T


class QuadraticModel:
    """The model ``B`` of one SCP start, in scaled coordinates (see the module docstring).

    Args:
        kind: one of :data:`HESSIANS`.
        dim: ``m``.
        proximal_weight: ``B = proximal_weight * I`` for ``"proximal"``.
    """

    def __init__(self, kind: str, dim: int, proximal_weight: float = 1.0) -> None:
        self.kind, self.dim, self.proximal_weight = kind, dim, proximal_weight
        self._bfgs = None
        if kind == "bfgs":
            self._bfgs = BFGS(exception_strategy="damp_update", init_scale="auto")
            self._bfgs.initialize(dim, "hess")

    def matrix(self) -> np.ndarray:
        """The current BFGS matrix ``B`` (``"bfgs"`` only)."""
        assert self._bfgs is not None, "matrix: only the 'bfgs' model keeps a matrix"
        return self._bfgs.get_matrix()

    def update(self, step: np.ndarray, grad_change: np.ndarray) -> None:
        """Record an accepted step ``s`` and its gradient change ``y`` (BFGS only)."""
        if self._bfgs is None or not (
            np.all(np.isfinite(step)) and np.all(np.isfinite(grad_change))
        ):
            return
        with warnings.catch_warnings():  # "delta_grad == 0": the update is skipped, as it says
            warnings.simplefilter("ignore", UserWarning)
            self._bfgs.update(step, grad_change)

    def factor(self, hess: np.ndarray | None) -> np.ndarray:
        """``F`` with ``B = F^T F`` (``hess``: the scaled exact Hessian, for ``"exact"``)."""
        m = self.dim
        if self.kind == "proximal":
            return np.sqrt(self.proximal_weight) * np.eye(m)
        if self.kind == "exact":
            assert hess is not None, "hess: the 'exact' model needs the Hessian"
            return psd_factor(hess)
        B = self.matrix()
        return np.linalg.cholesky(B + 1e-12 * max(1.0, float(np.trace(B)) / m) * np.eye(m)).T
