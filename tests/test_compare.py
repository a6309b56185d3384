"""Per-problem paired comparisons against a reference (``activeslam.reporting.compare``), on
synthetic sweeps whose truth is known: a problem is a stratum (two optimizers that each win on
one problem both show, with no pooled winner), the unit is the seed, Holm keeps the family-wise
false-positive rate of a null sweep near 5%, a difference of known size is found, and a bad
``--reference`` is one error line, exit 2, nothing written.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from activeslam.reporting import compare, profiles, report

SEEDS = range(10)


def _sweep(effects: dict[tuple[str, str], float], seeds=SEEDS, noise=0.05, rng=None, **extra):
    """Rows ``status, seed, scenario, optimizer, cost_total``: the cost of (scenario, optimizer)
    is a per-problem scale (the problems' costs differ fivefold), a per-seed offset shared by
    every optimizer of that seed, the effect, and noise.
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    scale = {"fig1": 0.1, "fig11": 0.5, "fig2": 0.2}
    rows = []
    for seed in seeds:
        offset = {s: rng.normal(0, 0.02) for s in scale}
        for (scen, opt), effect in effects.items():
            cost = scale[scen] + offset[scen] + effect + rng.normal(0, noise)
            rows.append(
                {"status": "ok", "seed": seed, "scenario": scen, "optimizer": opt}
                | {"cost_total": cost}
                | extra
            )
    return pd.DataFrame(rows)


def test_each_problem_is_its_own_stratum_and_no_winner_is_pooled(tmp_path):
    effects = {
        ("fig1", "random"): 0.0,
        ("fig1", "a"): -0.05,  # a wins on fig1 ...
        ("fig1", "b"): 0.05,
        ("fig11", "random"): 0.0,
        ("fig11", "a"): 0.2,  # ... and b on fig11
        ("fig11", "b"): -0.2,
    }
    _sweep(effects, noise=0.01).to_parquet(tmp_path / "results.parquet")
    assert report.main([str(tmp_path)]) == 0
    table = pd.read_csv(tmp_path / "comparisons.csv")
    assert list(table.columns) == ["scenario", *compare.COLUMNS]  # exactly issue 18's list
    assert set(table["reference"]) == {"random"}  # the default for the optimizer factor
    assert (table["n"] == len(SEEDS)).all()  # the seed is the unit, never seeds x problems
    by = table.set_index(["scenario", "level"])["mean_diff"]
    assert by["fig1", "a"] < 0 < by["fig11", "a"] and by["fig11", "b"] < 0 < by["fig1", "b"]
    assert (table["p_holm"] < 0.05).all()
    text = (tmp_path / "report.md").read_text()
    assert "### optimizer, scenario = fig1" in text and "### optimizer, scenario = fig11" in text
    assert "| fig1 | a - random |" in text and "| fig11 | b - random |" in text
    assert "fig11 - fig1" not in text  # problems are never compared with each other
    assert "### scenario:" not in text


@pytest.mark.slow
def test_a_null_sweep_has_about_five_percent_false_positives_after_holm():
    """Two optimizers identical to the reference, on three problems, 200 repetitions: the
    share of repetitions with any Holm-adjusted p below 0.05 (the family-wise rate, 4.7% by a
    20000-repetition simulation of this design) stays within the binomial 99.9% range of 5%
    over 200 (at most 20), while uncorrected p-values flag far more (about 1 in 5).
    """
    rng = np.random.default_rng(2024)
    reps, problems, opts = 200, ("fig1", "fig2", "fig11"), ("random", "a", "b")
    grid = pd.MultiIndex.from_product(
        [range(reps), problems, SEEDS, opts], names=["rep", "scenario", "seed", "optimizer"]
    ).to_frame(index=False)
    grid["cost_total"] = 0.1 + rng.normal(0, 0.05, len(grid))
    grid["status"] = "ok"
    table = compare.compare(grid, "optimizer", ["optimizer", "rep"], "cost_total", "random")
    assert (table["n"] == len(SEEDS)).all() and len(table) == reps * 6
    # the family of one report is one repetition's six comparisons
    families = table.groupby("rep")["p_t"]
    corrected = families.apply(lambda p: (compare.holm(p) < 0.05).any()).mean()
    uncorrected = families.apply(lambda p: (p < 0.05).any()).mean()
    assert corrected <= 20 / reps, f"family-wise false-positive rate {corrected:.3f}"
    assert uncorrected >= 2 * corrected and uncorrected > 0.12


def test_a_difference_of_known_size_is_found_with_the_seeds_as_n():
    effects = {("fig1", "random"): 0.0, ("fig1", "a"): -0.03}
    table = compare.compare(
        _sweep(effects, noise=0.01), "optimizer", ["optimizer"], "cost_total", "random"
    )
    (row,) = table.itertuples()
    assert row.n == len(SEEDS) and row.level == "a" and row.reference == "random"
    assert row.ci_low < -0.03 < row.ci_high and row.p_holm < 0.01
    assert (row.wins, row.ties, row.losses) == (10, 0, 0)


def test_the_reference_can_be_chosen(tmp_path):
    effects = {(s, o): 0.0 for s in ("fig1", "fig11") for o in ("random", "cem", "pi2")}
    _sweep(effects).to_parquet(tmp_path / "results.parquet")
    assert report.main([str(tmp_path), "--reference", "optimizer=cem"]) == 0
    table = pd.read_csv(tmp_path / "comparisons.csv")
    assert set(table["reference"]) == {"cem"} and set(table["level"]) == {"pi2", "random"}
    assert (
        "Reference `optimizer = cem` (chosen with --reference)"
        in (tmp_path / "report.md").read_text()
    )


@pytest.mark.parametrize(
    ("value", "says"),
    [
        ("optimizer=nope", "optimizer has no level 'nope'"),
        ("scenario=fig1", "'scenario' is not a compared factor"),
        ("cem", "expected FACTOR=LEVEL"),
    ],
)
def test_a_bad_reference_is_one_error_line_and_writes_nothing(tmp_path, capsys, value, says):
    effects = {(s, o): 0.0 for s in ("fig1", "fig11") for o in ("random", "cem")}
    _sweep(effects).to_parquet(tmp_path / "results.parquet")
    assert report.main([str(tmp_path), "--reference", value]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --reference: ") and says in err[0]
    assert not (tmp_path / "report.md").exists() and not (tmp_path / "comparisons.csv").exists()


def test_a_curve_is_the_recorded_best_at_every_history_row_and_never_after_the_last():
    """A gradient run's history (IPOPT rows evaluate no plan, so ``batch_best`` is NaN there):
    its curve at each row's rollouts is that row's ``best``, and after the last row it holds.
    """
    rollouts = np.array([1.0, 13.0, 19.0, 40.0, 77.0])
    best = np.array([0.9, 0.9, 0.5, 0.5, 0.31])
    np.testing.assert_array_equal(compare.best_so_far(rollouts, best, rollouts), best)
    np.testing.assert_array_equal(compare.best_so_far(rollouts, best, np.array([100.0])), [0.31])
    assert np.isnan(compare.best_so_far(rollouts, best, np.array([0.5]))[0])
    runs = [(rollouts, best), (rollouts + 1, best * 2)]
    curve = compare.budget_curves(runs)
    assert curve["rollouts"].is_monotonic_increasing and curve["rollouts"].iloc[-1] == 78.0
    last = curve.iloc[-1]
    assert last["n"] == 2 and last["mean_best"] == pytest.approx((0.31 + 0.62) / 2)
    assert last["ci_low"] < last["mean_best"] < last["ci_high"]


def test_the_report_writes_the_curves_per_problem(tmp_path):
    """Job folders with histories: ``curves.csv`` has one curve per (problem, optimizer)."""
    rows = []
    for scen in ("fig1", "fig11"):
        for opt in ("random", "cem"):
            for seed in range(3):
                job = tmp_path / f"{scen}-{opt}-{seed}"
                job.mkdir()
                final = 0.5 if opt == "random" else 0.3
                pd.DataFrame(
                    {"rollouts": [1.0, 50.0, 100.0], "best": [1.0, 0.7, final + 0.01 * seed]}
                ).to_parquet(job / "history.parquet")
                rows.append(
                    {"status": "ok", "seed": seed, "scenario": scen, "optimizer": opt}
                    | {"cost_total": final + 0.01 * seed, "run_dir": str(job)}
                )
    pd.DataFrame(rows).to_parquet(tmp_path / "results.parquet")
    assert report.main([str(tmp_path)]) == 0
    curves = pd.read_csv(tmp_path / "curves.csv")
    assert list(curves.columns) == ["scenario", *compare.CURVE_COLUMNS]
    assert set(zip(curves["scenario"], curves["optimizer"], strict=True)) == {
        (s, o) for s in ("fig1", "fig11") for o in ("random", "cem")
    }
    end = curves[curves["rollouts"] == 100.0].set_index(["scenario", "optimizer"])
    assert end.loc[("fig1", "cem"), "mean_best"] == pytest.approx(0.31)
    assert (end["n"] == 3).all()
    # rollouts-to-target and the profiles from the same histories: floor 1.0 (every first
    # row), best known 0.3 (cem, seed 0): the 50% target 0.65 is reached at 100 rollouts by
    # every run (0.7 at 50 is above it), the 90% target 0.37 by cem's runs only
    targets = pd.read_csv(tmp_path / "targets.csv")
    assert list(targets.columns) == ["scenario", "optimizer", *profiles.TARGET_COLUMNS]
    by = targets.set_index(["scenario", "optimizer", "target"])
    assert by.loc[("fig1", "random", 0.5), "ert"] == 100.0
    assert by.loc[("fig1", "cem", 0.9), "reached"] == 3
    assert by.loc[("fig1", "random", 0.9), "reached"] == 0
    assert by.loc[("fig1", "random", 0.9), "ert"] == np.inf
    prof = pd.read_csv(tmp_path / "profiles.csv")
    assert list(prof.columns) == ["optimizer", *profiles.PROFILE_COLUMNS]
    data = prof[(prof["profile"] == "data") & (prof["target"] == 0.9)]
    assert data.groupby("optimizer")["fraction"].max().to_dict() == {"cem": 1.0, "random": 0.0}
    assert (out := tmp_path / "report_figures" / "profiles.png").stat().st_size > 1000, out
