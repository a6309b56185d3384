"""The job marker ``job.json``: a job's status, written atomically, read by the app and collect.

``status`` is ``running`` from the job's start until one of :data:`FINAL_STATES` replaces it; a
folder whose marker is not final and that holds no ``result.parquet`` is a job that never
finished, which :mod:`activeslam.experiments.collect` lists as ``missing``.
"""

from __future__ import annotations

import json
import os
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

__all__ = ["FINAL_STATES", "MARKER", "TRACEBACK", "now_iso", "read_marker", "write_marker"]

MARKER = "job.json"
TRACEBACK = "traceback.txt"
#: final marker states; any other state (``running``) means the job never finished
FINAL_STATES = ("ok", "failed", "interrupted")


def now_iso() -> str:
    """The current UTC time, ISO 8601 with microseconds."""
    return datetime.now(UTC).isoformat(timespec="microseconds")


def read_marker(job_dir: Path) -> dict | None:
    """The marker of ``job_dir``, or ``None`` when it has none or it cannot be read."""
    try:
        return json.loads((Path(job_dir) / MARKER).read_text())
    except (OSError, ValueError):
        return None


def write_marker(job_dir: Path, **fields: Any) -> None:
    """Write ``job.json`` atomically (a reader sees the old or the new marker, never half)."""
    path = Path(job_dir) / MARKER
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(fields, indent=1, default=str))
    os.replace(tmp, path)
