"""The sweep report (``python -m activeslam.report``) on a real, tiny sweep.

The sweep is built by running actual jobs (``activeslam.experiments.app.run`` on configs composed
from ``conf/``): optimizer cem / pi2 x seeds 0, 1, plus one job that fails on a bad value (its
failed row written as the app's entry point writes it) and one job that left only its ``.hydra/``
record (missing). The report is built from the job folders (no table) and from a sweep table.

Its numbers are checked on a synthetic table whose values the tests choose: each level's mean and
interval over seed means, the paired differences ``b - a`` with their intervals and p-values, the
infinite rows left out, the NEES band counts, all against values computed in the test.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from compose_helpers import compose_cfg
from omegaconf import OmegaConf
from scipy import stats

from activeslam.experiments.app import run
from activeslam.reporting import compare, report
from activeslam.reporting.results import GROUPS, make_row, write_row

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
    assert pair_line.split("|")[2].strip() == "1" and "n/a (n < 6)" in pair_line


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


# ------------------------------------------------------------- numbers on a synthetic table
#: a synthetic sweep: optimizer cem / pi2 x cost.w_trace 0 / 1 x seeds 0, 1, 2 (12 ok rows);
#: cost_total = 10 seed + 5 [pi2] + 2 [w = 1] + 3 [pi2 and w = 1] + a seeded jitter, so every
#: level has its own mean, pi2 is worse than cem (the paired difference pi2 - cem is positive)
#: and the two levels of w differ by an amount that depends on the optimizer
SYN_SEEDS = (0, 1, 2)


def _synthetic_table() -> pd.DataFrame:
    rng = np.random.default_rng(1234)
    rows = []
    for seed in SYN_SEEDS:
        for opt in ("cem", "pi2"):
            for w in (0.0, 1.0):
                pi2, heavy = opt == "pi2", w == 1.0
                cost = 10 * seed + 5 * pi2 + 2 * heavy + 3 * (pi2 and heavy) + rng.normal(0, 0.5)
                rows.append(
                    {
                        "status": "ok",
                        "seed": seed,
                        "scenario": "single_robot",
                        "optimizer": opt,
                        "cfg.cost.w_trace": w,
                        "cost_total": cost,
                        "final_goal_error": 1.0 + 0.1 * seed + (0.5 if pi2 else 0.0),
                        "nees": 3.0,
                        "nees_dof": 3,
                        "evaluation_runs": 10,
                    }
                )
    return pd.DataFrame(rows)


def _numbers(cell: str) -> tuple[float, float, float, int]:
    """``mean [lo, hi] (n=k)`` -> the four numbers."""
    import re

    m = re.fullmatch(r"(\S+) \[(\S+), (\S+)\] \(n=(\d+)\)", cell.strip())
    assert m, cell
    return float(m[1]), float(m[2]), float(m[3]), int(m[4])


def _t95(x) -> tuple[float, float, float]:
    """Mean and Student-t 95% interval, from the textbook formula."""
    x = np.asarray(x, float)
    half = stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size)
    return x.mean(), x.mean() - half, x.mean() + half


def _cells(lines: list[str], first: str) -> list[str]:
    line = next(ln for ln in lines if ln.startswith(f"| {first} |"))
    return [c.strip() for c in line.strip().strip("|").split("|")][1:]


def _close(got, want):
    # the report prints 4 significant digits
    assert got == pytest.approx(want, rel=1e-3, abs=1e-3)


def test_factor_table_gives_each_level_its_own_seed_mean_interval():
    table = _synthetic_table()
    lines = report.factor_table(table, "optimizer", ["cost_total", "final_goal_error"])
    assert lines[0] == "| metric | optimizer = cem | optimizer = pi2 |"
    assert _cells(lines, "rows (seeds)") == ["6 (3)", "6 (3)"]
    for metric in ("cost_total", "final_goal_error"):
        cells = _cells(lines, metric)
        for cell, level in zip(cells, ("cem", "pi2"), strict=True):
            # per seed: the mean over the level's rows of that seed (both w levels)
            per_seed = [
                np.mean(
                    [r[metric] for _, r in table.iterrows() if r.optimizer == level and r.seed == s]
                )
                for s in SYN_SEEDS
            ]
            mean, lo, hi, n = _numbers(cell)
            assert n == 3
            for got, want in zip((mean, lo, hi), _t95(per_seed), strict=True):
                _close(got, want)
    # the two levels differ (pi2 is 5 + 1.5 worse on average): not one table for all rows
    cem, pi2 = (_numbers(c)[0] for c in _cells(lines, "cost_total"))
    assert pi2 - cem == pytest.approx(6.5, abs=1.0)


def test_factor_table_counts_and_leaves_out_infinite_rows():
    table = _synthetic_table()
    table.loc[
        (table.optimizer == "cem") & (table.seed == 0) & (table["cfg.cost.w_trace"] == 0),
        "cost_total",
    ] = np.inf
    lines = report.factor_table(table, "optimizer", ["cost_total"])
    cem_cell, pi2_cell = _cells(lines, "cost_total")
    assert cem_cell.endswith("; 1 row(s) inf, left out") and "inf" not in pi2_cell
    # seed 0 of cem is now its w = 1 row alone
    per_seed = []
    for s in SYN_SEEDS:
        vals = table[(table.optimizer == "cem") & (table.seed == s)]["cost_total"].to_numpy()
        per_seed.append(vals[np.isfinite(vals)].mean())
    mean, lo, hi, n = _numbers(cem_cell.split(";")[0])
    assert n == 3
    for got, want in zip((mean, lo, hi), _t95(per_seed), strict=True):
        _close(got, want)


def test_paired_difference_is_level_minus_reference_per_stratum_over_seeds():
    table = _synthetic_table()
    factors = ["optimizer", "cfg.cost.w_trace"]
    value = {
        (r.optimizer, r["cfg.cost.w_trace"], r.seed): r.cost_total for _, r in table.iterrows()
    }
    # optimizer: within each w_trace level (a stratum), pairs over the 3 seeds, pi2 - cem
    tab = compare.compare(table, "optimizer", factors, "cost_total", "cem")
    assert list(tab["cfg.cost.w_trace"]) == ["0", "1"] and set(tab["level"]) == {"pi2"}
    for w, row in zip((0.0, 1.0), tab.itertuples(), strict=True):
        diff = np.array([value["pi2", w, s] - value["cem", w, s] for s in SYN_SEEDS])
        assert row.n == len(SYN_SEEDS) and row.wins == 0 and row.losses == 3
        for got, want in zip((row.mean_diff, row.ci_low, row.ci_high), _t95(diff), strict=True):
            _close(got, want)
        a = np.array([value["cem", w, s] for s in SYN_SEEDS])
        _close(row.p_t, stats.ttest_rel(a + diff, a).pvalue)
        assert np.isnan(row.p_wilcoxon)  # 3 pairs: below the Wilcoxon's 6
    # Holm over the table's two comparisons: the smaller p doubled, then the larger one
    p = np.sort(tab["p_t"].to_numpy())
    np.testing.assert_allclose(np.sort(tab["p_holm"]), [min(1, 2 * p[0]), max(2 * p[0], p[1])])
    # w_trace: within each optimizer, w=1 - w=0: 2 for cem, 5 for pi2 (+ jitter)
    tab = compare.compare(table, "cfg.cost.w_trace", factors, "cost_total", "0")
    assert list(tab["optimizer"]) == ["cem", "pi2"]
    assert tab["mean_diff"].to_numpy() == pytest.approx([2.0, 5.0], abs=1.0)


def test_paired_leaves_out_a_seed_with_an_infinite_value():
    table = _synthetic_table()
    sel = (table.optimizer == "pi2") & (table.seed == 2) & (table["cfg.cost.w_trace"] == 1.0)
    table.loc[sel, "cost_total"] = np.inf
    tab = compare.compare(
        table, "optimizer", ["optimizer", "cfg.cost.w_trace"], "cost_total", "cem"
    )
    assert list(tab["n"]) == [3, 2] and list(tab["left_out"]) == [0, 1]


def test_holm_is_the_textbook_step_down():
    p = [0.01, 0.04, 0.03, np.nan, 0.005]
    np.testing.assert_allclose(compare.holm(p), [0.03, 0.06, 0.06, np.nan, 0.02], equal_nan=True)


def test_nees_section_counts_rows_inside_the_chi2_band():
    table = _synthetic_table()
    lo, hi = stats.chi2.ppf([0.025, 0.975], 30) / 10  # M = 10 runs, n = 3
    # cem: 2 of its 6 rows outside the band (one above, one below); pi2: all inside
    nees = np.full(len(table), 3.0)
    cem = np.flatnonzero(table.optimizer == "cem")
    nees[cem[0]], nees[cem[1]] = hi + 0.1, lo - 0.1
    table["nees"] = nees
    lines = report.nees_section(table, ["optimizer"])
    cem_row, pi2_row = (_cells(lines, lv) for lv in ("cem", "pi2"))
    assert cem_row[-1] == "4/6" and pi2_row[-1] == "6/6"
    assert cem_row[1] == "3"
    band = cem_row[2].strip("[]").split(", ")
    _close(float(band[0]), lo)
    _close(float(band[1]), hi)


def test_report_md_carries_the_synthetic_numbers(tmp_path):
    table = _synthetic_table()
    table.to_parquet(tmp_path / "results.parquet")
    assert report.main([str(tmp_path), "--factors", "optimizer"]) == 0
    text = (tmp_path / "report.md").read_text()
    section = text.split("### optimizer\n")[1].split("###")[0].splitlines()
    cem, pi2 = (_numbers(c)[0] for c in _cells(section, "cost_total"))
    _close(cem, table[table.optimizer == "cem"].cost_total.mean())
    _close(pi2, table[table.optimizer == "pi2"].cost_total.mean())
    # only the optimizer is a factor: pairs share the seed, the w levels are averaged first
    pair = next(ln for ln in text.splitlines() if ln.startswith("| pi2 - cem |"))
    per_seed = [
        table[(table.optimizer == "pi2") & (table.seed == s)].cost_total.mean()
        - table[(table.optimizer == "cem") & (table.seed == s)].cost_total.mean()
        for s in SYN_SEEDS
    ]
    cells = [c.strip() for c in pair.strip().strip("|").split("|")]
    assert cells[1] == "3"
    _close(float(cells[2].split()[0]), np.mean(per_seed))
