"""``python -m activeslam.collect DIR``: one table for a sweep, rebuilt from its job folders.

Every folder under ``DIR`` that Hydra made for a job (it holds ``.hydra/overrides.yaml``, or a
``job.json`` marker, or a ``result.parquet``) gives exactly one row:

* its ``result.parquet`` row (``status`` ``ok``, ``failed``, or ``interrupted`` after Ctrl-C)
  when the job wrote one;
* otherwise a ``status = missing`` row with the job's ``overrides`` (from ``.hydra/``), its
  ``run_dir`` and ``job``, and in ``error`` what is known: interrupted before its row, or
  started and never finished (killed, or still running).

The table is written to ``DIR/results.parquet`` and ``DIR/results.csv`` (sorted by ``job``), and
rebuilding it is idempotent: the job folders are the only input, the tables are only output. The
app calls :func:`collect` at the end of every multirun; this module is the standalone way (after
Ctrl-C, a killed cluster job, or while a sweep still runs). Columns: ``docs/results.md``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from activeslam.experiments.markers import FINAL_STATES, read_marker
from activeslam.reporting.results import (
    GROUPS,
    IDENTITY_COLUMNS,
    METRIC_COLUMNS,
    STATUSES,
    write_table,
)

RESULT = "result.parquet"
TABLE = "results.parquet"


def job_dirs(sweep_dir: Path) -> list[Path]:
    """The job folders under ``sweep_dir`` (any depth; ``.submitit`` and ``.hydra`` skipped)."""
    sweep_dir = Path(sweep_dir)
    found = set()
    for pattern in (".hydra/overrides.yaml", "job.json", RESULT):
        for path in sweep_dir.rglob(pattern):
            job = path.parent.parent if pattern.startswith(".hydra") else path.parent
            if ".submitit" in job.relative_to(sweep_dir).parts:
                continue
            found.add(job)
    return sorted(found)


def _overrides(job: Path, marker: dict | None) -> str:
    if marker and marker.get("overrides") is not None:
        return str(marker["overrides"])
    try:
        return " ".join(yaml.safe_load((job / ".hydra" / "overrides.yaml").read_text()) or [])
    except (OSError, yaml.YAMLError):
        return ""


def missing_row(job: Path, sweep_dir: Path) -> dict:
    """The row of a job folder without a result: ``status = missing`` and what is known."""
    marker = read_marker(job)
    state = (marker or {}).get("status")
    if state == "interrupted":
        why = "interrupted (Ctrl-C) before it wrote its row"
    elif marker:
        why = f"started at {marker.get('started_at')} and never finished (killed, or running)"
    else:
        why = "no row and no job marker (the job did not start)"
    row: dict[str, Any] = {group: None for group in GROUPS}
    row["seed"] = None
    row.update({col: "" for col in IDENTITY_COLUMNS})
    row.update(
        job=_job_name(job, sweep_dir),
        run_dir=str(job.resolve()),
        overrides=_overrides(job, marker),
        started_at=(marker or {}).get("started_at", ""),
        config_hash=(marker or {}).get("config_hash", ""),
    )
    row.update(status="missing", error_type="", error=why)
    row.update(
        {col: (None if col == "optimizer_status" else float("nan")) for col in METRIC_COLUMNS}
    )
    return row


def _job_name(job: Path, sweep_dir: Path) -> str:
    rel = job.resolve().relative_to(Path(sweep_dir).resolve())
    return str(rel) if str(rel) != "." else job.name


def collect(sweep_dir: Path | str, write: bool = True) -> pd.DataFrame:
    """One row per job folder of ``sweep_dir``; writes ``results.parquet`` / ``.csv`` there."""
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise ValueError(f"DIR: {sweep_dir} is not a folder")
    rows = []
    for job in job_dirs(sweep_dir):
        marker = read_marker(job)
        result = job / RESULT
        finished = result.exists() and (marker is None or marker.get("status") in FINAL_STATES)
        if finished:
            row = pd.read_parquet(result).iloc[0].to_dict()
            row["job"] = _job_name(job, sweep_dir)  # the folder is the job's identity here
            row["run_dir"] = str(job.resolve())
        else:
            row = missing_row(job, sweep_dir)
        rows.append(row)
    table = pd.DataFrame(rows)
    if table.empty:
        table = pd.DataFrame(
            columns=[
                *GROUPS,
                "seed",
                *IDENTITY_COLUMNS,
                "status",
                "error_type",
                "error",
                *METRIC_COLUMNS,
            ]
        )
    table = table.sort_values("job", kind="stable").reset_index(drop=True)
    if write:
        write_table(table, sweep_dir / TABLE)
    return table


def main(argv: list[str] | None = None) -> int:
    """The command line ``python -m activeslam.collect DIR``; returns the exit status."""
    ap = argparse.ArgumentParser(
        prog="python -m activeslam.collect",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("dir", type=Path, help="the sweep folder (hydra.sweep.dir)")
    args = ap.parse_args(argv)
    try:
        table = collect(args.dir)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    counts = table["status"].value_counts().to_dict()
    print(
        f"{args.dir}: {len(table)} jobs "
        + ", ".join(f"{counts.get(s, 0)} {s}" for s in STATUSES)
        + f"; wrote {args.dir / TABLE} and {args.dir / 'results.csv'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
