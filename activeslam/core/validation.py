"""Input checks shared by every module: each raises ``ValueError`` naming the argument.

Bad input must fail loudly and early, with a message that says which argument (or config key)
was wrong and what was expected, so a user never gets a silently wrong result.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Literal, overload

import numpy as np


def fmt(value: object) -> str:
    """A value as a user typed it: plain numbers (``30.0``, not ``np.float64(30.0)``), lists and
    tuples element by element, strings quoted so that ``'false'`` reads as text.
    """
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        inner = ", ".join(fmt(v) for v in value)
        return f"[{inner}]" if isinstance(value, list) else f"({inner})"
    return repr(value)


def fmt_bound(value: float) -> str:
    """A bound of a check, to 6 significant digits (``1``, not ``1.000000000001``)."""
    return f"{float(value):.6g}"


def check_bool(name: str, value: object) -> bool:
    """Accept only a real boolean (YAML ``true`` / ``false``); ``'false'``, ``0`` or ``'maybe'``
    raise ``ValueError`` naming ``name`` -- ``bool('false')`` would silently be True.
    """
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise ValueError(f"{name}: expected a boolean (true or false, unquoted), got {fmt(value)}")


def as_finite_array(
    name: str,
    value: Any,
    ndim: int | None = None,
    shape: Sequence[int | None] | None = None,
    dtype: Any = float,
) -> np.ndarray:
    """Convert ``value`` to an array and check its finiteness, rank and (optional) shape.

    ``shape`` entries may be ``None`` for "any size". Raises ``ValueError`` naming ``name``.
    """
    device_array = (
        hasattr(value, "device") and hasattr(value, "shape") and not isinstance(value, np.ndarray)
    )  # e.g. a torch tensor (backend=torch): checked where it lives
    try:
        arr = value if device_array else np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a numeric array, got {fmt(value)}") from exc
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name}: expected a {ndim}-d array, got shape {tuple(arr.shape)}")
    if shape is not None:
        if arr.ndim != len(shape) or any(
            s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
        ):
            want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
            raise ValueError(f"{name}: expected shape {want}, got {tuple(arr.shape)}")
    if device_array:
        from activeslam.core.arrays import namespace

        xp = namespace(arr)
        finite = bool(xp.all(xp.isfinite(arr)))
    else:
        finite = bool(np.all(np.isfinite(arr)))
    if not finite:
        raise ValueError(f"{name}: expected finite values, got NaN or infinity")
    return arr


@overload
def check_scalar(
    name: str,
    value: object,
    *,
    positive: bool = ...,
    nonnegative: bool = ...,
    integer: Literal[True],
    minimum: float | None = ...,
    open_interval: tuple[float, float] | None = ...,
) -> int: ...


@overload
def check_scalar(
    name: str,
    value: object,
    *,
    positive: bool = ...,
    nonnegative: bool = ...,
    integer: Literal[False] = ...,
    minimum: float | None = ...,
    open_interval: tuple[float, float] | None = ...,
) -> float: ...


def check_scalar(
    name: str,
    value: Any,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    integer: bool = False,
    minimum: float | None = None,
    open_interval: tuple[float, float] | None = None,
) -> float | int:
    """Check a scalar parameter; returns it as ``float`` (or ``int`` when ``integer``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name}: expected a number, got {fmt(value)}")
    if not math.isfinite(float(value)):
        raise ValueError(f"{name}: expected a finite number, got {fmt(value)}")
    if integer:
        if float(value) != int(value):
            raise ValueError(f"{name}: expected an integer, got {fmt(value)}")
        value = int(value)
    else:
        value = float(value)
    if positive and not value > 0:
        raise ValueError(f"{name}: expected a value > 0, got {fmt(value)}")
    if nonnegative and not value >= 0:
        raise ValueError(f"{name}: expected a value >= 0, got {fmt(value)}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{name}: expected a value >= {fmt_bound(minimum)}, got {fmt(value)}")
    if open_interval is not None:
        lo, hi = open_interval
        if not lo < value < hi:
            raise ValueError(
                f"{name}: expected a value in ({fmt_bound(lo)}, {fmt_bound(hi)}), got {fmt(value)}"
            )
    return value


def check_covariance(
    name: str, cov: Any, n: int | None = None, *, batched: bool = False, rtol: float = 1e-9
) -> np.ndarray:
    """Check a (batch of) covariance matrix: square, finite, symmetric, positive semi-definite.

    ``cov``: ``(n, n)`` or, with ``batched``, ``(K, n, n)``. Tolerances are relative to the
    largest diagonal entry so that the check is scale-free.
    """
    cov = as_finite_array(name, cov, ndim=3 if batched else 2)
    if cov.shape[-1] != cov.shape[-2] or (n is not None and cov.shape[-1] != n):
        want = f"({n}, {n})" if n is not None else "square"
        raise ValueError(f"{name}: expected {want} matrices, got shape {cov.shape}")
    scale = max(float(np.max(np.abs(np.diagonal(cov, axis1=-2, axis2=-1)), initial=0.0)), 1e-300)
    asym = float(np.max(np.abs(cov - np.swapaxes(cov, -1, -2)), initial=0.0))
    if asym > rtol * scale:
        raise ValueError(f"{name}: expected a symmetric matrix (max |P - P^T| = {asym:.3g})")
    if cov.shape[-1] > 0:
        min_eig = float(np.min(np.linalg.eigvalsh(cov)))
        if min_eig < -1e-8 * scale:
            raise ValueError(
                f"{name}: expected a positive semi-definite matrix (min eigenvalue {min_eig:.3g})"
            )
    return cov
