"""Result rows: the documented, stable schema of one run (``docs/results.md``).

A row is a flat mapping: the four group choices, ``seed``, the job's identity (``experiment``,
``job``, ``overrides``, ``run_dir``, ``started_at``, ``config_hash``, ``activeslam_version``,
``git_commit``), every other config value flattened to ``cfg.<dotted.key>`` (lists and mappings
inside a value are stored as JSON text so that every column is a scalar), ``status`` /
``error_type`` / ``error``, and the metrics of :mod:`activeslam.planning.evaluation` plus the
optimizer's compute (``rollouts``, ``iterations``, ``wall_time_s``). A failed run still writes its
row, with ``status = "failed"`` and the error, and NaN metrics: it never looks like a success.

Rows of different runs go into one table (:func:`write_table`). A config value can change type
between runs (``cfg.optimizer.sharpness`` is null for one optimizer, a number or a list for
others; an integer can exceed 64 bits); :func:`normalize` stores such a column in one stable form,
the JSON text of every value, so that any mix of rows saves.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

GROUPS = ("scenario", "estimator", "cost", "optimizer")

#: metric columns every row has (NaN when the run failed); the cost columns are means over the
#: collision-free evaluation runs, ``collision_rate`` the share that entered a safety circle
METRIC_COLUMNS = (
    "cost_total",
    "cost_goal",
    "cost_uncertainty",
    "cost_control",
    "collision_rate",
    "infeasible_fraction",
    "final_goal_error",
    "final_trace",
    "final_position_rmse",
    "ate",
    "nees",
    "nees_dof",
    "landmark_sightings",
    "robot_sightings",
    "mutual_visibility_fraction",
    "min_obstacle_clearance",
    "evaluation_runs",
    "plan_cost",
    "rollouts",
    "iterations",
    "wall_time_s",
    "optimizer_status",
    "replans",
    "rollouts_total",
    "compute_s",
)

#: identity columns every row has (set by the app; empty outside it)
IDENTITY_COLUMNS = (
    "experiment",
    "job",
    "overrides",
    "run_dir",
    "started_at",
    "config_hash",
    "activeslam_version",
    "git_commit",
)

#: row states: ``ok``, ``failed`` and ``interrupted`` (Ctrl-C) are written by the job;
#: ``missing`` only by the collector
STATUSES = ("ok", "failed", "interrupted", "missing")

_INT64 = (-(2**63), 2**63 - 1)


def flatten(mapping: Mapping[str, Any], prefix: str = "") -> dict:
    """``{"a": {"b": 1}, "c": [1, 2]}`` -> ``{"a.b": 1, "c": "[1, 2]"}``."""
    out = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, f"{name}."))
        elif isinstance(value, (list, tuple)):
            out[name] = json.dumps(value)
        else:
            out[name] = value
    return out


def _seed(value: object) -> int | None:
    """The seed column holds int64 seeds only; anything else (a bad seed) is left out as None."""
    if (
        isinstance(value, (int, np.integer))
        and not isinstance(value, bool)
        and _INT64[0] <= int(value) <= _INT64[1]
    ):
        return int(value)
    return None


def base_row(cfg: dict, choices: dict, identity: dict | None = None) -> dict:
    """The config part of a row. ``cfg``: the resolved config as plain containers."""
    row = {group: choices.get(group) for group in GROUPS}
    row["seed"] = _seed(cfg.get("seed"))
    identity = identity or {}
    for col in IDENTITY_COLUMNS:
        row[col] = identity.get(col, "")
    skip = ("seed", "hydra", "resume", "threads")
    for key, value in flatten({k: v for k, v in cfg.items() if k not in skip}).items():
        row[f"cfg.{key}"] = value
    return row


def make_row(
    cfg: dict,
    choices: dict,
    metrics: dict | None = None,
    error: str | None = None,
    error_type: str | None = None,
    identity: dict | None = None,
) -> dict:
    """A complete row: identity and config columns, status, and metrics (NaN where absent)."""
    row = base_row(cfg, choices, identity)
    row["status"] = "ok" if error is None else "failed"
    row["error_type"] = "" if error is None else (error_type or "ValueError")
    row["error"] = "" if error is None else error
    metrics = metrics or {}
    for col in METRIC_COLUMNS:
        row[col] = metrics.get(col, "" if col == "optimizer_status" else np.nan)
    for key, value in metrics.items():
        row.setdefault(key, value)
    return row


def _kind(value: object) -> str | None:
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return None
    if isinstance(value, (bool, np.bool_)):
        return "bool"
    if isinstance(value, (int, np.integer)):
        return "int" if _INT64[0] <= int(value) <= _INT64[1] else "text"
    if isinstance(value, (float, np.floating)):
        return "float"
    if isinstance(value, str):
        return "str"
    return "text"


def _json_text(value: object) -> str | None:
    if _kind(value) is None:
        return None
    if isinstance(value, np.generic):
        value = value.item()
    return value if isinstance(value, str) else json.dumps(value)


def normalize(table: pd.DataFrame) -> pd.DataFrame:
    """One stable type per column, so that any mix of rows saves to parquet.

    A column whose non-null values are all booleans, all numbers (ints and floats mix as
    numbers) or all strings keeps its type. Any other mix -- null / float / list text for
    ``cfg.optimizer.sharpness``, a bool beside a number, an integer beyond int64 -- is stored as
    text: strings as they are, every other value as its JSON text (``10.0``, ``[5.0, 20.0]``,
    ``true``), nulls as null.
    """
    table = table.copy()
    for col in table.columns:
        if table[col].dtype != object:
            continue
        kinds = {_kind(v) for v in table[col]} - {None}
        if kinds <= {"int", "float"} and kinds:
            table[col] = pd.to_numeric(table[col])
        elif len(kinds) > 1 or "text" in kinds:
            table[col] = pd.Series(
                [_json_text(v) for v in table[col]], index=table.index, dtype=object
            )
    return table


def _atomic_parquet(table: pd.DataFrame, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    normalize(table).to_parquet(tmp, index=False)
    os.replace(tmp, path)
    return path


def write_row(row: dict, path: Path) -> Path:
    """Write one row to ``path`` (parquet) atomically: a reader never sees half a file."""
    return _atomic_parquet(pd.DataFrame([row]), path)


def write_table(rows: pd.DataFrame | Iterable[Mapping[str, Any]], path: Path) -> Path:
    """Write many rows (dicts or a DataFrame) to ``path`` (parquet) and a ``.csv`` beside it."""
    table = normalize(rows if isinstance(rows, pd.DataFrame) else pd.DataFrame(list(rows)))
    path = _atomic_parquet(table, path)
    csv = path.with_suffix(".csv")
    tmp = csv.with_suffix(".csv.tmp")
    table.to_csv(tmp, index=False)
    os.replace(tmp, csv)
    return path
