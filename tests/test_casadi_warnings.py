"""A budget-limited CasADi run ends cleanly: no "NaN detected" warning from CasADi.

The casadi optimizer used to stop IPOPT at the rollout budget by refusing an evaluation with a
NaN, which CasADi reports on the console in runs that are otherwise normal and successful. It
now stops from the iteration callback while the budget can still pay for one more iteration
(``optimizers/casadi_opt.py``). The budgets below put the stop inside a line search on the old
rule (measured: 51 warnings at 200 rollouts on the reduced single_robot).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("budget", [200])
def test_budget_stop_prints_no_nan_warning(tmp_path, budget):
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "activeslam",
            "optimizer=casadi",
            "scenario.dt=0.25",
            "scenario.horizon_steps=200",
            f"optimizer.max_rollouts={budget}",
            "optimizer.max_iterations=null",
            "evaluation.runs=2",
            "output.figures=false",
            f"hydra.run.dir={tmp_path}",
        ],
        check=False,
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    output = proc.stdout + proc.stderr
    assert "NaN detected" not in output
    assert "WARNING" not in output
    row = pd.read_parquet(tmp_path / "result.parquet").iloc[0]
    assert row["status"] == "ok"
    assert row["optimizer_status"] == "max_rollouts"
    assert 0.8 * budget <= row["rollouts"] <= budget  # stopped near the budget, never past it
