"""The three small numerical helpers every layer shares (one definition each).

* :func:`sym`: the symmetric part ``(P + P^T) / 2`` of a (batch of) square matrices, used to
  remove round-off asymmetry after a covariance update.
* :func:`wrap_angle`: angles to ``[-pi, pi)``.
* :func:`psd_sqrt`: a square root ``L`` with ``L L^T = P`` of a (batch of) covariance(s) that
  tolerates singular and slightly indefinite matrices.
"""

from __future__ import annotations

import numpy as np


def sym(P: np.ndarray) -> np.ndarray:
    """``(P + P^T) / 2`` over the last two axes (a new array)."""
    return 0.5 * (P + np.swapaxes(P, -1, -2))


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to ``[-pi, pi)``."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def _eigen_root(P: np.ndarray, floor: float) -> np.ndarray:
    w, V = np.linalg.eigh(P)
    lo = floor * np.maximum(1.0, np.max(np.abs(w), axis=-1, keepdims=True)) if floor > 0 else 0.0
    return V * np.sqrt(np.maximum(w, lo))[..., None, :]


def psd_sqrt(P: np.ndarray, method: str = "cholesky", floor: float = 0.0) -> np.ndarray:
    """A square root ``L (..., n, n)`` with ``L L^T = P`` of symmetric ``P (..., n, n)``.

    ``P`` is symmetrised first. Two methods, because their callers need different roots:

    * ``"cholesky"`` (sigma points): the lower-triangular Cholesky factor. The batch is
      factorised with one call; if some matrix is not numerically positive definite, each matrix
      is retried on its own (so a sample's result never depends on the others in the batch):
      plain Cholesky, then with a diagonal jitter of ``1e-12`` then ``1e-9`` times its largest
      diagonal entry, and finally the eigen-root below with negative eigenvalues clipped to 0.
    * ``"eigh"`` (noise draws from a prior that may have zero variances; positive definite
      model Hessians): ``L = V sqrt(max(w, floor * max(1, |w|_max)))`` from the symmetric
      eigen-decomposition ``P = V diag(w) V^T``. ``floor = 0`` clips negative eigenvalues to
      zero (an exact root of the PSD projection); ``floor > 0`` makes the root nonsingular.
    """
    P = sym(np.asarray(P, dtype=float))
    if method == "eigh":
        return _eigen_root(P, float(floor))
    if method != "cholesky":
        raise ValueError(f"method: expected 'cholesky' or 'eigh', got {method!r}")
    try:
        return np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        pass
    flat = P.reshape((-1,) + P.shape[-2:])
    out = np.empty_like(flat)
    eye = np.eye(P.shape[-1])
    for k in range(flat.shape[0]):
        scale = max(float(np.max(np.abs(np.diagonal(flat[k])), initial=0.0)), 1e-300)
        for jitter in (0.0, 1e-12, 1e-9):
            try:
                out[k] = np.linalg.cholesky(flat[k] + jitter * scale * eye)
                break
            except np.linalg.LinAlgError:
                continue
        else:
            out[k] = _eigen_root(flat[k], 0.0)
    return out.reshape(P.shape)
