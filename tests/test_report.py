"""The sweep report (``python -m activeslam.report``) on a real, tiny sweep.

The sweep is built by running actual jobs (``activeslam.experiments.app.run`` on configs composed from
``conf/``): optimizer cem / pi2 x seeds 0, 1, plus one job that fails on a bad value (its failed
row written as the app's entry point writes it) and one job that left only its ``.hydra/``
record (missing). The report is built from the job folders (no table) and from a sweep table.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from compose_helpers import compose_cfg
from omegaconf import OmegaConf
from scipy import stats

from activeslam.experiments.app import run
from activeslam.reporting.results import GROUPS, make_row, write_row
from activeslam.reporting import report

TINY = [
    "scenario.dt=0.25",
    "scenario.duration_s=25",
    "optimizer.population=4",
    "optimizer.max_iterations=2",
    "evaluation.runs=2",
    "output.figures=false",
]
JOBS = [
    ["optimizer=cem", "seed=0"],
    ["optimizer=cem", "seed=1"],
    ["optimizer=pi2", "seed=0"],
    ["optimizer=pi2", "seed=1"],
]
FAILING = ["optimizer=cem", "seed=2", "cost.w_trace=-1"]
MISSING = ["optimizer=pi2", "seed=2"]


def _record_overrides(job_dir: Path, overrides):
    hydra = job_dir / ".hydra"
    hydra.mkdir(parents=True, exist_ok=True)
    (hydra / "overrides.yaml").write_text("".join(f"- {o}\n" for o in overrides))


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("sweep")
    for i, overrides in enumerate(JOBS):
        job_dir = root / str(i)
        _record_overrides(job_dir, overrides)
        run(compose_cfg(TINY + overrides, fast=False), job_dir, verbose=False)
    # a failed job: the row the app's entry point writes for a ValueError
    job_dir = root / str(len(JOBS))
    _record_overrides(job_dir, FAILING)
    cfg = compose_cfg(TINY + FAILING, fast=False)
    with pytest.raises(ValueError, match="w_trace") as err:
        run(cfg, job_dir, verbose=False)
    plain = OmegaConf.to_container(cfg, resolve=True)
    choices = {
        "scenario": "single_robot",
        "estimator": "joseph_ekf",
        "cost": "terminal_trace",
        "optimizer": "cem",
    }
    write_row(make_row(plain, choices, error=str(err.value)), job_dir / "result.parquet")
    # a job that never wrote its row
    _record_overrides(root / str(len(JOBS) + 1), MISSING)
    return root


def test_loader_reads_job_folders_and_marks_the_missing_job(sweep):
    table = report.load_results(sweep)
    assert len(table) == 6
    assert sorted(table["status"]) == ["failed", "missing", "ok", "ok", "ok", "ok"]
    missing = table[table["status"] == "missing"].iloc[0]
    assert missing["overrides"] == "optimizer=pi2 seed=2"
    ok = table[table["status"] == "ok"]
    assert all((Path(d) / "history.parquet").is_file() for d in ok["run_dir"])
    # the factor is the optimizer; its own cfg.optimizer.* columns are not factors
    assert report.detect_factors(ok) == ["optimizer"]


def test_report_from_job_folders(sweep, tmp_path):
    out = tmp_path / "out"
    assert report.main([str(sweep), "--out", str(out)]) == 0
    text = (out / "report.md").read_text()
    for section in (
        "## Factor tables",
        "## NEES against its chi-square expectation",
        "## Paired comparisons",
        "## Convergence",
        "## Plan overlays",
        "## Failures",
    ):
        assert section in text
    assert "Student-t" in text
    # factor table: both levels, intervals over 2 seeds
    assert "| metric | optimizer = cem | optimizer = pi2 |" in text
    cost_line = next(ln for ln in text.splitlines() if ln.startswith("| cost_total |"))
    assert cost_line.count("(n=2)") == 2 and cost_line.count("[") == 2
    for metric in report.TABLE_METRICS:
        assert f"| {metric} |" in text
    # paired comparison on the 2 common seeds
    pair_line = next(ln for ln in text.splitlines() if ln.startswith("| pi2 - cem |"))
    assert pair_line.split("|")[2].strip() == "2"
    # failures: the failed job with its error and overrides, the missing job
    failures = text.split("## Failures")[1]
    assert "failed" in failures and "w_trace" in failures
    assert "missing" in failures and "optimizer=pi2 seed=2" in failures
    assert "6 jobs: 4 ok, 1 failed, 1 missing" in text
    assert (out / "report_figures" / "convergence.png").stat().st_size > 1000
    assert (out / "report_figures" / "overlay_single_robot.png").stat().st_size > 1000
    assert "report_figures/overlay_single_robot.png" in text
    assert not list(out.glob(".report-*"))  # the temporary folder is gone


def test_report_from_a_sweep_table_with_gaps(sweep, tmp_path):
    """A results.parquet (as the collector writes it) with a NaN metric, a job whose history and
    trajectory are gone, and a single seed: noted, never a crash, no fake interval.
    """
    table = report.load_results(sweep)
    table["error_type"] = np.where(table["status"] == "failed", "ValueError", "")
    copy = tmp_path / "gone"
    shutil.copytree(Path(table["run_dir"].iloc[0]), copy)
    (copy / "history.parquet").unlink()
    (copy / "trajectory.npz").unlink()
    table.loc[0, "run_dir"] = str(copy)
    table.loc[1, "final_trace"] = np.nan
    sweep_dir = tmp_path / "table"
    sweep_dir.mkdir()
    table.to_parquet(sweep_dir / "results.parquet")
    assert report.main([str(sweep_dir), "--metric", "cost_total,final_goal_error"]) == 0
    text = (sweep_dir / "report.md").read_text()
    assert "ValueError" in text
    assert "no usable `history.parquet` for 1 ok job(s)" in text
    assert "no usable `trajectory.npz` for 1 ok job(s)" in text
    assert "### optimizer: final_goal_error" in text

    one_seed = tmp_path / "one_seed"
    one_seed.mkdir()
    table[(table["seed"] == 0) | (table["status"] != "ok")].to_parquet(one_seed / "results.parquet")
    assert report.main([str(one_seed), "--factors", "optimizer,scenario"]) == 0
    text = (one_seed / "report.md").read_text()
    cost_line = next(ln for ln in text.splitlines() if ln.startswith("| cost_total |"))
    assert "(n=1)" in cost_line and "[" not in cost_line
    assert "`scenario` has one level" in text
    pair_line = next(ln for ln in text.splitlines() if ln.startswith("| pi2 - cem |"))
    assert pair_line.split("|")[2].strip() == "1" and "n/a" in pair_line


@pytest.mark.parametrize(
    "args, named",
    [
        (["--factors", "no_such_key"], "--factors"),
        (["--factors", "seed"], "--factors"),
        (["--metric", "no_such_metric"], "--metric"),
    ],
)
def test_bad_arguments_exit_2_and_write_nothing(sweep, tmp_path, capsys, args, named):
    out = tmp_path / "out"
    assert report.main([str(sweep), "--out", str(out), *args]) == 2
    assert named in capsys.readouterr().err
    assert not (out / "report.md").exists()


def test_a_folder_without_results_is_an_error_naming_dir(tmp_path, capsys):
    assert report.main([str(tmp_path)]) == 2
    assert "DIR:" in capsys.readouterr().err
    assert not (tmp_path / "report.md").exists()


def test_intervals_and_nees_band_are_the_textbook_ones():
    mean, lo, hi, n = report.t_interval([1.0, 2.0, 3.0, np.inf])
    half = stats.t.ppf(0.975, 2) * 1.0 / np.sqrt(3)
    assert (mean, n) == (2.0, 3) and lo == pytest.approx(2 - half) and hi == pytest.approx(2 + half)
    assert np.isnan(report.t_interval([5.0])[1])
    lo, hi = report.nees_band(3, 10)
    assert lo == pytest.approx(stats.chi2.ppf(0.025, 30) / 10)
    assert hi == pytest.approx(stats.chi2.ppf(0.975, 30) / 10)
    assert lo < 3 < hi


def test_detected_cfg_factor_is_kept_when_it_varies_within_a_group(sweep):
    ok = report.load_results(sweep)
    ok = ok[ok["status"] == "ok"].copy()
    ok["cfg.cost.w_trace"] = [0.0, 1.0, 0.0, 1.0]  # varies within each optimizer
    assert report.detect_factors(ok) == ["optimizer", "cfg.cost.w_trace"]
    assert set(GROUPS) <= set(ok.columns)


def test_a_sweep_where_no_job_succeeded_still_reports_its_failures(sweep, tmp_path):
    table = report.load_results(sweep)
    table[table["status"] != "ok"].to_parquet(tmp_path / "results.parquet")
    assert report.main([str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    assert "2 jobs: 0 ok, 1 failed, 1 missing" in text
    assert "No job finished with status `ok`" in text
    assert "w_trace" in text.split("## Failures")[1]
