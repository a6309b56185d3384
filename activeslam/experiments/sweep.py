"""Sweep bookkeeping: job folder names, thread pinning, the multirun callback.

A job's life, as the app runs it (:func:`activeslam.experiments.app.main`):

1. its folder is named by its overrides (:func:`job_dir_name`, the ``activeslam_job_dir``
   resolver used by ``hydra.sweep.subdir``), so re-running a sweep maps every job to the same
   folder and a bigger sweep adds folders beside the old ones;
2. before any work it writes ``job.json`` (:mod:`activeslam.experiments.markers`) with
   ``status = running``, the config hash and its overrides; the final status (``ok``,
   ``failed``, ``interrupted``) replaces it at the end. A folder whose marker is not final and
   that has no ``result.parquet`` is a job that never finished (Ctrl-C, a killed process):
   :mod:`activeslam.experiments.collect` lists it as ``missing``;
3. a folder that already holds a finished job is never overwritten by a different config (the
   hash differs); with ``resume=true`` a finished ``ok`` job of the same config is skipped.

:class:`SweepCallback` (registered in ``conf/config.yaml`` under ``hydra.callbacks``) pins the
jobs' threads before the launcher starts its workers and, when every job has returned, writes the
sweep's table and prints one line per job that did not end ``ok``. Jobs never raise (the app turns
every exception into a failed row), so Hydra always reaches ``on_multirun_end``; should it not
(Ctrl-C), :func:`activeslam.experiments.app.main` collects the table itself, and ``python -m
activeslam.collect DIR`` rebuilds it at any time.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from activeslam.experiments.collect import collect

#: thread variables the BLAS / OpenMP / numba runtimes read when they load
THREAD_ENV = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMEXPR_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
    "NUMBA_NUM_THREADS",
)
#: longest readable part of a job folder name; 255 bytes is the usual file-name limit and a
#: sweep over many keys gets long, so longer names are cut and keep a hash of the full string
MAX_NAME = 200
_SAFE = re.compile(r"[^A-Za-z0-9._=,+\-]")


def job_dir_name(override_dirname: str) -> str:
    """Filesystem-safe, readable folder name of a job from Hydra's ``override_dirname``.

    ``optimizer=cem,seed=3`` stays as it is. Characters outside ``[A-Za-z0-9._=,+-]`` become
    ``_``; when that changed anything, or the name is longer than :data:`MAX_NAME`, an 8-hex
    hash of the full override string is appended, so two different jobs never share a name.
    """
    text = str(override_dirname)
    if not text:
        return "default"
    safe = _SAFE.sub("_", text)
    if safe == text and len(safe) <= MAX_NAME:
        return safe
    digest = hashlib.sha1(text.encode()).hexdigest()[:8]
    return f"{safe[:MAX_NAME]}-{digest}"


if not OmegaConf.has_resolver("activeslam_job_dir"):
    OmegaConf.register_new_resolver("activeslam_job_dir", job_dir_name)


def config_hash(plain_cfg: dict) -> str:
    """Hash of a resolved config: what makes a job this job (``hydra``, ``resume`` and ``threads``
    left out: none of them changes a result).
    """
    cfg = {k: v for k, v in plain_cfg.items() if k not in ("hydra", "resume", "threads")}
    text = json.dumps(cfg, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def pin_threads(n: int) -> None:
    """Limit BLAS / OpenMP / numba to ``n`` threads in this process and the ones it starts.

    The environment variables reach every worker a launcher starts afterwards (joblib's loky
    workers, submitit's local processes, and Slurm jobs, which inherit the submitting
    environment); there they are read when numpy and numba load. In a process where numba is
    already loaded its pool is capped with ``numba.set_num_threads``, and torch's (read from
    ``OMP_NUM_THREADS`` when it loads) with ``torch.set_num_threads``: its small per-step tensors
    gain nothing from more threads, and on a busy machine lose several times over to them. An
    already-loaded BLAS keeps its pool: that only matters for the basic launcher, which runs
    jobs one at a time anyway.
    """
    for var in THREAD_ENV:
        os.environ[var] = str(n)
    import sys

    if "numba" in sys.modules:
        import numba

        # numba.config sets its attributes at import time, out of mypy's sight
        limit = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
        numba.set_num_threads(max(1, min(n, limit)))
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(n)


class SweepState:
    """What the parent process learns about the multirun in progress (read by ``app.main``)."""

    sweep_dir: Path | None = None
    exit_code: int = 0


def conflicts_path(sweep_dir: Path) -> Path:
    """The sweep's ``refused.log``: one line per job refused before it ran (its folder holds a
    different config, or ``resume`` / ``threads`` is invalid).
    """
    return Path(sweep_dir) / "refused.log"


def _threads(config: DictConfig) -> int:
    """``threads`` for the workers; a bad value is left to each job to report (as a failed row)."""
    value = config.get("threads")
    try:
        return max(1, int(value)) if value is not None else 1
    except (TypeError, ValueError):
        return 1


class SweepCallback(Callback):
    """Hydra callback: pin threads at the start of a multirun; table and failures at its end."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        """Create the sweep folder, clear its ``refused.log`` and pin the threads."""
        sweep_dir = Path(str(config.hydra.sweep.dir))
        SweepState.sweep_dir = sweep_dir
        SweepState.exit_code = 0
        sweep_dir.mkdir(parents=True, exist_ok=True)
        conflicts_path(sweep_dir).unlink(missing_ok=True)
        pin_threads(_threads(config))

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        """Write the sweep's table and report the jobs that did not end ``ok``."""
        finish_sweep(Path(str(config.hydra.sweep.dir)))


def finish_sweep(sweep_dir: Path, interrupted: bool = False) -> int:
    """Write the sweep's table, print one line per job not ``ok``; returns the exit status."""
    table = collect(sweep_dir)
    bad = table[table["status"] != "ok"]
    refused = []
    if conflicts_path(sweep_dir).exists():
        refused = [line for line in conflicts_path(sweep_dir).read_text().splitlines() if line]
    print(
        f"\nsweep {sweep_dir}: {len(table)} jobs, {int((table['status'] == 'ok').sum())} ok, "
        f"{int((table['status'] == 'failed').sum())} failed, "
        f"{int((table['status'] == 'interrupted').sum())} interrupted, "
        f"{int((table['status'] == 'missing').sum())} missing"
        + (f", {len(refused)} refused" if refused else "")
        + f"; table: {Path(sweep_dir) / 'results.parquet'}",
        flush=True,
    )
    for _, row in bad.iterrows():
        print(f"error: job {row['job']}: {row['status']}: {row['error']}", file=sys.stderr)
    for line in refused:
        print(f"error: {line}", file=sys.stderr)
    code = 130 if interrupted else (1 if len(bad) or refused else 0)
    SweepState.exit_code = code
    return code
