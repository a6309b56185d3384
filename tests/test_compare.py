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

from activeslam.reporting import compare, report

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
    assert list(table.columns) == ["scenario", *compare.COLUMNS]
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
