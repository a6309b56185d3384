"""The three small numerical helpers every layer shares (one definition each).

* :func:`sym`: the symmetric part ``(P + P^T) / 2`` of a (batch of) square matrices, used to
  remove round-off asymmetry after a covariance update.
* :func:`wrap_angle`: angles to ``[-pi, pi)``.
* :func:`psd_sqrt`: a square root ``L`` with ``L L^T = P`` of a (batch of) covariance(s) that
  tolerates singular and slightly indefinite matrices.
"""

from __future__ import annotations

import numpy as np

from activeslam.core.arrays import Array, is_numpy, namespace


def sym(P: Array) -> Array:
    """``(P + P^T) / 2`` over the last two axes (a new array)."""
    return 0.5 * (P + np.swapaxes(P, -1, -2))


def wrap_angle(a: Array) -> Array:
    """Wrap angles to ``[-pi, pi)`` (numbers and sequences as numpy; a tensor stays one)."""
    if is_numpy(a) or not hasattr(a, "shape"):
        a = np.asarray(a)
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _eigen_root(P, floor: float):
    xp = namespace(P)
    w, V = xp.linalg.eigh(P)
    lo = floor * xp.maximum(1.0, xp.max(xp.abs(w), axis=-1, keepdims=True)) if floor > 0 else 0.0
    return V * xp.sqrt(xp.maximum(w, lo))[..., None, :]


def _try_cholesky(P):
    """The lower Cholesky factor of every matrix of ``P``, or ``None`` when some matrix is not
    numerically positive definite: numpy raises; torch's ``cholesky_ex`` reports it in ``info``
    (no exception, and on CUDA one host read of ``info`` instead of an error check per call).
    """
    if isinstance(P, np.ndarray):
        try:
            return np.linalg.cholesky(P)
        except np.linalg.LinAlgError:
            return None
    xp = namespace(P)
    L, info = xp.linalg.cholesky_ex(P)
    return None if bool(xp.any(info != 0)) else L


def psd_sqrt(P: Array, method: str = "cholesky", floor: float = 0.0) -> Array:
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

    Written once on the array API: numpy (anything that is not an array is taken as numpy) or
    torch tensors (``backend=torch``), where a factor that falls back to the eigen-root may
    differ from numpy's by the eigenvectors' signs (any root gives the same ``L L^T``).
    """
    xp = namespace(P) if hasattr(P, "shape") else np  # a nested list is taken as numpy
    P = sym(np.asarray(P, dtype=float) if xp is np else P)
    if method == "eigh":
        return _eigen_root(P, float(floor))
    if method != "cholesky":
        raise ValueError(f"method: expected 'cholesky' or 'eigh', got {method!r}")
    L = _try_cholesky(P)
    if L is not None:
        return L
    n = P.shape[-1]
    flat = xp.reshape(P, (-1, n, n))
    eye = xp.eye(n, dtype=P.dtype, **({} if xp is np else {"device": P.device}))
    roots = []
    for k in range(flat.shape[0]):
        A = flat[k]
        scale = max(float(xp.max(xp.abs(xp.linalg.diagonal(A)))) if n else 0.0, 1e-300)
        for jitter in (0.0, 1e-12, 1e-9):
            root = _try_cholesky(A + jitter * scale * eye)
            if root is not None:
                break
        else:
            root = _eigen_root(A, 0.0)
        roots.append(root)
    return xp.reshape(xp.stack(roots), P.shape)
