"""The array namespace a computation runs in: numpy itself, or torch through ``array-api-compat``.

The SLAM model, the Kalman filters and the rollout are written once against an array namespace
``xp`` (the Python array API standard: ``xp.sin``, ``xp.stack``, ``xp.matmul``, ``x.mT`` ...), so
the same code runs on numpy arrays (the reference) and on torch tensors, on the CPU or on CUDA
(``backend=torch``). :func:`namespace` picks it from the inputs:

* numpy inputs get the ``numpy`` module itself rather than ``array_api_compat.numpy``: numpy 2
  already follows the standard for everything this project calls, and the reference path then
  pays no wrapper overhead per call;
* anything else gets ``array_api_compat.array_namespace`` (imported lazily, so the numpy path
  never imports it).

Indices and masks are built on the host (numpy: which sightings are seen drives the filters'
control flow) and moved next to the data they index with :func:`index_like`.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any, TypeAlias

import numpy as np

__all__ = ["Array", "Namespace", "asarray_like", "index_like", "is_numpy", "namespace", "to_numpy"]

#: an array of any namespace this project computes in: a numpy array (the reference), a torch
#: tensor (``backend=torch``) or, where the code runs over :mod:`activeslam.core.ops`, a CasADi
#: symbol; typed ``Any`` because the three libraries share no static type
Array: TypeAlias = Any
#: the namespace a computation calls (``xp``): numpy, torch's array-API namespace, or the CasADi
#: ops of :func:`activeslam.core.ops.casadi_ops`
Namespace: TypeAlias = Any


def is_numpy(x: object) -> bool:
    """Whether ``x`` is a numpy array or scalar (or a plain Python number)."""
    return isinstance(x, (np.ndarray, np.generic, float, int, bool))


def namespace(*arrays: Any) -> ModuleType:
    """The array namespace of ``arrays``: ``numpy`` when all are numpy, else the array-API
    namespace of the others (``array_api_compat``; mixing two non-numpy libraries is an error).
    """
    others = [a for a in arrays if a is not None and not is_numpy(a)]
    if not others:
        return np
    from array_api_compat import array_namespace

    return array_namespace(*others)


def asarray_like(value: Any, like: Array) -> Array:
    """``value`` (numpy or a number) as an array of ``like``'s namespace, float dtype and device
    (``like`` itself unchanged when it is numpy).
    """
    if is_numpy(like):
        return np.asarray(value, dtype=float)
    xp = namespace(like)
    return xp.asarray(np.asarray(value, dtype=float), dtype=like.dtype, device=like.device)


def to_numpy(x: Array) -> np.ndarray:
    """A numpy copy of an array of any namespace (a CUDA tensor is brought to the host)."""
    if is_numpy(x):
        return np.asarray(x)
    if hasattr(x, "detach"):  # torch
        return x.detach().cpu().numpy()
    return np.asarray(x)


def index_like(index: np.ndarray, like: Array) -> Array:
    """A numpy integer or boolean ``index`` as an index array next to ``like`` (numpy: itself;
    torch: a tensor on ``like``'s device, so a CUDA tensor is never indexed from the host).
    """
    if is_numpy(like):
        return index
    return namespace(like).asarray(np.array(index), device=like.device)


def torch_device(device: object, key: str) -> str:
    """The validated torch device name ``device``, errors naming the config ``key``: a name torch
    parses, ``cpu`` or a CUDA device, and CUDA only where it is available (never a silent
    fall-back to the CPU). The one check for every torch user (the rollout backend and
    ``optimizer=torch_adam``). Imports torch, so call it only where torch is wanted.
    """
    import torch

    if not isinstance(device, str) or not device:
        raise ValueError(f"{key}: expected a device name such as 'cpu' or 'cuda', got {device!r}")
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as exc:
        raise ValueError(
            f"{key}: expected a torch device such as 'cpu' or 'cuda', got {device!r}"
        ) from exc
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(
            f"{key}: {device!r} requested but CUDA is not available here "
            f"(torch.cuda.is_available() is False); use {key}=cpu"
        )
    if dev.type not in ("cpu", "cuda"):
        raise ValueError(f"{key}: expected 'cpu' or a CUDA device, got {device!r}")
    return device
