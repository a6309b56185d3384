"""The ops namespace of each backend: what the model's equations and the costs' symbolic terms call.

The model (:mod:`activeslam.model.equations`) and the costs' ``symbolic_uncertainty`` are written
once against an ops namespace ``xp``. For numpy and torch that is the array namespace
(:func:`activeslam.core.arrays.namespace`); CasADi names its functions differently (``fmax``,
``fabs``, ``trace`` of one ``(n, n)`` matrix), so :func:`casadi_ops` gives the same names over
CasADi ``SX`` / ``MX`` / ``DM``. :func:`trace` and :func:`log_det` dispatch on the argument, so a
cost's symbolic term is one expression for the CasADi graph and the batched torch rollout alike.
"""

from __future__ import annotations

import functools
from types import SimpleNamespace
from typing import Any

from activeslam.core.arrays import namespace

__all__ = ["casadi_ops", "is_casadi", "log_det", "pose_block", "trace"]


def is_casadi(x: object) -> bool:
    """Whether ``x`` is a CasADi object (``SX``, ``MX``, ``DM``)."""
    return type(x).__module__.split(".")[0] == "casadi"


@functools.cache
def casadi_ops() -> SimpleNamespace:
    """The ops namespace of :mod:`activeslam.model.equations` on CasADi (imported on first use)."""
    import casadi as ca

    return SimpleNamespace(
        sin=ca.sin,
        cos=ca.cos,
        tanh=ca.tanh,
        exp=ca.exp,
        log1p=ca.log1p,
        abs=ca.fabs,
        maximum=ca.fmax,
        clip=lambda x, lo, hi: ca.fmin(ca.fmax(x, lo), hi),
        matrix_transpose=lambda a: a.T,
        trace=ca.trace,
        log_det=_casadi_log_det,
    )


@functools.cache
def _log_det_function(n: int) -> Any:
    """CasADi ``A (n, n) SPD -> log det A = 2 sum_i log L_ii`` by an unrolled Cholesky (SX)."""
    import casadi as ca

    A = ca.SX.sym("A", n, n)
    L: list[list[Any]] = [[None] * n for _ in range(n)]
    logdet: Any = 0

    for j in range(n):
        diag = A[j, j] - sum((L[j][k] * L[j][k] for k in range(j)), ca.SX(0))
        L[j][j] = ca.sqrt(diag)
        logdet = logdet + ca.log(diag)  # 2 log L_jj
        for i in range(j + 1, n):
            L[i][j] = (A[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), ca.SX(0))) / L[j][j]
    return ca.Function("log_det", [A], [logdet])


def _casadi_log_det(S: Any) -> Any:
    """``log det S`` of a symmetric positive definite CasADi matrix ``S (n, n)`` (MX or SX)."""
    return _log_det_function(int(S.shape[0]))(S)


def trace(cov: Any) -> Any:
    """``trace`` of a CasADi ``(n, n)`` matrix or of a batch ``(..., n, n)`` of numpy / torch."""
    if is_casadi(cov):
        return casadi_ops().trace(cov)
    return namespace(cov).linalg.trace(cov)


def log_det(S: Any) -> Any:
    """``log det S = 2 sum_i log L_ii`` (Cholesky) of a CasADi or batched SPD matrix."""
    if is_casadi(S):
        return casadi_ops().log_det(S)
    xp = namespace(S)
    L = xp.linalg.cholesky(S)
    return 2.0 * xp.sum(xp.log(xp.linalg.diagonal(L)), axis=-1)


def pose_block(cov: Any, m: int) -> Any:
    """The leading ``(m, m)`` block of a CasADi ``(n, n)`` or batched ``(..., n, n)`` matrix."""
    return cov[:m, :m] if is_casadi(cov) else cov[..., :m, :m]
