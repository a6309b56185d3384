"""Result rows: the documented, stable schema of one run (DESIGN.md, "Results").

A row is a flat mapping: the four group choices, ``seed``, every other config value flattened to
``cfg.<dotted.key>`` (lists and mappings inside a value are stored as JSON text so that every
column is a scalar), ``status`` / ``error``, and the metrics of
:mod:`activeslam.evaluation` plus the optimizer's compute (``rollouts``, ``iterations``,
``wall_time_s``). A failed run still writes its row, with ``status = "failed"`` and the error, and
NaN metrics: it never looks like a success.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

GROUPS = ("scenario", "estimator", "cost", "optimizer")

#: metric columns every row has (NaN when the run failed)
METRIC_COLUMNS = (
    "cost_total", "cost_goal", "cost_uncertainty", "cost_control", "infeasible_fraction",
    "final_goal_error", "final_trace", "final_position_rmse", "nees", "nees_dof",
    "landmark_sightings", "robot_sightings", "mutual_visibility_fraction",
    "min_obstacle_clearance", "evaluation_runs", "plan_cost", "rollouts", "iterations",
    "wall_time_s", "optimizer_status",
)


def flatten(mapping, prefix: str = "") -> dict:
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


def base_row(cfg: dict, choices: dict) -> dict:
    """The config part of a row. ``cfg``: the resolved config as plain containers."""
    row = {group: choices.get(group) for group in GROUPS}
    row["seed"] = cfg.get("seed")
    for key, value in flatten({k: v for k, v in cfg.items() if k not in ("seed", "hydra")}).items():
        row[f"cfg.{key}"] = value
    return row


def make_row(cfg: dict, choices: dict, metrics: dict | None = None,
             error: str | None = None) -> dict:
    """A complete row: config columns, status, and metrics (NaN where absent)."""
    row = base_row(cfg, choices)
    row["status"] = "ok" if error is None else "failed"
    row["error"] = "" if error is None else error
    metrics = metrics or {}
    for col in METRIC_COLUMNS:
        row[col] = metrics.get(col, "" if col == "optimizer_status" else np.nan)
    for key, value in metrics.items():
        row.setdefault(key, value)
    return row


def write_row(row: dict, path: Path) -> Path:
    """Write one row to ``path`` (parquet) atomically: a reader never sees half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    pd.DataFrame([row]).to_parquet(tmp, index=False)
    os.replace(tmp, path)
    return path
