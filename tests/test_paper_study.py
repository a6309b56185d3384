"""The paper study's machinery (studies/paper): claims on synthetic tables with known answers,
the sweep plans built from conf/, and one end-to-end run of an experiment at a tiny size.

These check the machinery, not the paper's numbers.
"""

import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from studies.paper import claims as C
from studies.paper import experiments as E
from studies.paper import run as study_run


def table(rows):
    base = {"study_experiment": "x", "variant": "", "status": "ok", "error": ""}
    return pd.DataFrame([{**base, **r} for r in rows])


def test_t_interval_known_answer_nan_and_n1():
    n, mean, lo, hi = C.t_interval([1.0, 2.0, 3.0, np.nan])
    half = stats.t.ppf(0.975, 2) * 1.0 / math.sqrt(3)
    assert n == 3 and mean == pytest.approx(2.0)
    assert (lo, hi) == pytest.approx((2 - half, 2 + half))
    n, mean, lo, hi = C.t_interval([4.0])
    assert n == 1 and mean == 4.0 and math.isnan(lo) and math.isnan(hi)
    assert C.t_interval([])[0] == 0


def test_goal_reached_holds_fails_and_skips_nan_and_failed_rows():
    good = table([{"preset": "p", "seed": s, "final_goal_error": 0.1 + 0.01 * s} for s in range(4)])
    assert C.goal_reached(good, "x", "p").holds is True
    bad = table(
        [{"preset": "p", "seed": s, "final_goal_error": e} for s, e in enumerate([0.1, 0.2, 0.7])]
    )
    c = C.goal_reached(bad, "x", "p")
    assert c.holds is False and c.n == 3
    mixed = table(
        [
            {"preset": "p", "seed": 0, "final_goal_error": 0.1},
            {"preset": "p", "seed": 1, "final_goal_error": np.nan},
            {"preset": "p", "seed": 2, "final_goal_error": 9.0, "status": "failed"},
        ]
    )
    c = C.goal_reached(mixed, "x", "p")
    assert c.n == 1 and c.mean == pytest.approx(0.1)
    assert c.holds is None and "left out" in c.detail  # the failed seed might be the bad one
    mixed.loc[0, "final_goal_error"] = 0.9  # a measured failure decides it
    assert C.goal_reached(mixed, "x", "p").holds is False
    one = table([{"preset": "p", "seed": 0, "final_goal_error": 0.2}])
    assert C.goal_reached(one, "x", "p").holds is True  # n = 1 decides a claim about every run
    assert C.goal_reached(mixed, "x", "absent").holds is None


def _pair(column, base_values, treat_values):
    rows = [{"preset": "b", "seed": s, column: v} for s, v in enumerate(base_values)]
    rows += [{"preset": "t", "seed": s, column: v} for s, v in enumerate(treat_values)]
    return table(rows)


def test_reduction_claim_holds_fails_and_n1_is_undetermined():
    df = _pair("final_trace", [1.0, 1.0, 1.0, 1.0], [0.70, 0.72, 0.68, 0.70])
    c = C.reduction_at_least(df, "x", "b", "t", "final_trace", 0.2, "trace")
    assert c.holds is True and c.mean == pytest.approx(0.3) and c.n == 4
    df = _pair("final_trace", [1.0, 1.0, 1.0], [0.90, 0.88, 0.92])
    assert C.reduction_at_least(df, "x", "b", "t", "final_trace", 0.2, "trace").holds is False
    df = _pair("final_trace", [1.0], [0.5])
    c = C.reduction_at_least(df, "x", "b", "t", "final_trace", 0.2, "trace")
    assert c.holds is None and c.n == 1 and c.mean == pytest.approx(0.5)
    # a seed only one condition finished is not paired
    df = _pair("final_trace", [1.0, 1.0, 1.0], [0.7, 0.7, np.nan])
    assert C.reduction_at_least(df, "x", "b", "t", "final_trace", 0.2, "trace").n == 2


def test_ratio_claim_with_zero_base_and_a_large_spread():
    df = _pair("landmark_sightings", [0, 0, 0], [10, 12, 11])
    c = C.ratio_at_least(df, "x", "b", "t", "landmark_sightings", 1.3, "sightings")
    assert c.holds is True and "inf" in c.detail
    df = _pair("landmark_sightings", [100, 100, 100], [120, 125, 118])
    assert C.ratio_at_least(df, "x", "b", "t", "landmark_sightings", 1.3, "s").holds is False
    # mean ratio reached but the spread leaves "no effect" inside the interval
    df = _pair("landmark_sightings", [100, 100, 100], [10, 300, 100])
    assert C.ratio_at_least(df, "x", "b", "t", "landmark_sightings", 1.3, "s").holds is False


def test_lower_and_higher():
    df = _pair("final_position_rmse", [0.5, 0.6, 0.55], [0.3, 0.35, 0.32])
    assert C.lower(df, "x", "b", "t", "final_position_rmse", "rmse").holds is True
    assert C.higher(df, "x", "b", "t", "final_position_rmse", "rmse").holds is False


def test_obstacle_claim():
    ok = table(
        [
            {"preset": "o", "seed": s, "min_obstacle_clearance": 0.3, "infeasible_fraction": 0.0}
            for s in range(3)
        ]
    )
    assert C.obstacle_safe(ok, "x", "o").holds is True
    hit = ok.copy()
    hit.loc[1, "infeasible_fraction"] = 0.02
    assert C.obstacle_safe(hit, "x", "o").holds is False


def test_nees_band_and_claim():
    lo, hi = C.nees_band(50, 6)
    assert lo < 6 < hi
    assert (lo, hi) == pytest.approx(tuple(stats.chi2.ppf([0.025, 0.975], 300) / 50))
    rows = [
        {
            "preset": "m",
            "seed": s,
            "nees": 6.0 + 0.1 * (s - 1),
            "nees_dof": 6,
            "evaluation_runs": 50,
        }
        for s in range(3)
    ]
    assert C.nees_consistent(table(rows), "x", "m").holds is True
    for r in rows:
        r["nees"] = 18.0
    assert C.nees_consistent(table(rows), "x", "m").holds is False


def test_nees_band_counts_each_noise_draw_once():
    """A job's evaluation noise comes from (evaluation seed, seed): rows of distinct seeds are
    independent (ten seeds of 20 runs are 200 draws, and NEES 19.36 lies outside that band), while
    rows that share both seeds ran on the same 20 draws and count once (inside the 20-run band).
    """
    rows = [
        {"preset": "m", "seed": s, "nees": 19.36, "nees_dof": 18, "evaluation_runs": 20}
        for s in range(10)
    ]
    assert C.independent_runs(table(rows)) == 200
    assert C.nees_consistent(table(rows), "x", "m").holds is False
    same = table([{**r, "seed": 0} for r in rows])
    assert C.independent_runs(same) == 20
    shared = C.nees_consistent(same, "x", "m")
    assert shared.holds is True and "20 independent" in shared.detail
    distinct = table(
        [{**r, "seed": 0, C.EVALUATION_SEED_COLUMN: 100 + i} for i, r in enumerate(rows)]
    )
    assert C.independent_runs(distinct) == 200


def _artifact(blind_robot_saw_landmark=False):
    """Two robots, one landmark: pairs (0,1), (1,0) robot-robot; (0,2), (1,2) landmark."""
    N = 10
    pairs = np.array([[0, 1], [1, 0], [0, 2], [1, 2]])
    vis = np.zeros((N + 1, 4), bool)
    vis[2:4, 2] = True  # robot 0 sees the landmark at steps 2-3
    if blind_robot_saw_landmark:
        vis[3, 3] = True
    vis[6:8, 0] = True  # first robot-robot sighting at step 6 (robot 0 sees robot 1)
    var = np.ones((N + 1, 2, 3))
    var[:, 1, :2] = np.linspace(1.0, 2.0, N + 1)[:, None]
    var[6:, 1, :2] *= 0.3  # robot 1's position variance drops by 70% at step 6
    return {"nominal_visible": vis, "pairs": pairs, "nominal_pose_var": var}


def test_first_mutual_drop_picks_the_landmark_blind_robot():
    got = C.first_mutual_drop(_artifact())
    assert got["robot"] == [1] and got["step"] == 6
    assert got["drop"] == pytest.approx(
        1 - 0.3 * 1.6 / 1.5
    )  # the sighting, net of one step of growth
    assert C.first_mutual_drop(_artifact(blind_robot_saw_landmark=True)) is None
    anyway = C.first_mutual_drop(_artifact(blind_robot_saw_landmark=True), require_blind=False)
    assert anyway["robot"] == [1] and anyway["drop"] == pytest.approx(1 - 0.3 * 1.6 / 1.5)
    claim = C.sighting_drop("x", "p", {0: _artifact(), 1: _artifact(), 2: _artifact(True)})
    assert claim.n == 2 and claim.mean == pytest.approx(0.68)
    # zero spread: the interval collapses to the mean, which is above the threshold
    assert claim.holds is True and "1 of 3" in claim.detail
    assert C.sighting_drop("x", "p", {0: _artifact()}).holds is None


def test_gap_closed_and_optimizer_claims():
    assert C.gap_closed([10.0], [7.0], [4.0]) == pytest.approx([0.5])
    assert np.isnan(C.gap_closed([4.0], [4.0], [4.0])[0])
    rows = []
    for s in range(4):
        rows.append(
            {
                "preset": "p",
                "variant": "random",
                "budget_factor": 1,
                "seed": s,
                "cost_total": 10.0 + s,
            }
        )
        rows.append(
            {
                "preset": "p",
                "variant": "good",
                "budget_factor": 1,
                "seed": s,
                "cost_total": 5.0 + s + 0.1 * (s % 2),
            }
        )
        rows.append(
            {
                "preset": "p",
                "variant": "weak",
                "budget_factor": 1,
                "seed": s,
                "cost_total": 9.5 + s - 0.05 * (s % 2),
            }
        )
        rows.append(
            {
                "preset": "p",
                "variant": "good_x10",
                "budget_factor": 10,
                "seed": s,
                "cost_total": 4.0 + s,
            }
        )
    df = table(rows)
    beats, gap = C.optimizer_vs_random(df, "x", "p", "good")
    assert beats.holds is True and beats.mean < 0
    assert gap.holds is True and 0.8 < gap.mean < 0.85
    beats, gap = C.optimizer_vs_random(df, "x", "p", "weak")
    assert beats.holds is True and gap.holds is False

    # the claims report's paired comparisons are the sweep report's (one implementation):
    # per preset, n = seeds, Holm over the experiment's comparisons, the 10x reference left out
    from activeslam.reporting import compare
    from studies.paper import report as study_report

    df["study_experiment"] = "optimizers"
    table_ = study_report.optimizer_comparisons(df)
    assert list(table_.columns) == ["study_experiment", "preset", *compare.COLUMNS]
    assert sorted(table_["level"]) == ["good", "weak"] and (table_["n"] == 4).all()
    frame = df.assign(optimizer=df["variant"])[df["budget_factor"] == 1]
    same = compare.compare(frame, "optimizer", ["optimizer"], "cost_total", "random")
    pd.testing.assert_frame_equal(
        table_[list(compare.COLUMNS)].reset_index(drop=True), same[list(compare.COLUMNS)]
    )
    beats, _ = C.optimizer_vs_random(df, "optimizers", "p", "good")
    beats = study_report._with_holm(beats, table_, "p", "good")
    assert "Holm-adjusted over 2 comparisons" in beats.detail
    assert "wins/ties/losses 4/0/0" in beats.detail


def test_sweep_plans_from_conf():
    fig1 = E.plan_sweeps("fig1", "reduced", range(3))
    assert [(s.preset, s.variant) for s in fig1] == [
        ("fig1_no_trace", ""),
        ("fig1_trace", ""),
        ("fig1_trace", "cem_x10"),  # the best plan found, that Fig. 1's strength is judged by
    ]
    assert fig1[2].budget == 10 * 30 * 100 and fig1[2].overrides["budget.max_rollouts"] == 30000
    assert E.plan_sweeps("fig1", "paper", range(3))[0].overrides == {"experiment": "fig1_no_trace"}
    costs = E.plan_sweeps("costs", "paper", range(2))
    ig = [s for s in costs if s.variant == "information_gain"]
    assert len(ig) == len(E.SCENARIO_PRESETS)
    for sweep in ig:  # each builds: the preset's terminal-trace-only keys are deleted
        cfg = E.compose_config(sweep.override_list())
        assert set(cfg.cost) <= set(E.compose_config(["cost=information_gain"]).cost)
    opt = E.plan_sweeps(
        "optimizers",
        "paper",
        range(2),
        budget=500,
        optimizers=["cem", "pi2"],
        reference_optimizers=["cem"],
        presets=["fig1_trace"],
    )
    assert {s.preset for s in opt} == {"fig1_trace"}
    assert {(s.variant, s.budget) for s in opt if s.preset == "fig1_trace"} == {
        ("cem", 500),
        ("pi2", 500),
        ("cem_x10", 5000),
    }
    for sweep in opt[:3]:
        cfg = E.compose_config(sweep.override_list())
        budget = cfg.budget.max_rollouts if "budget" in cfg else cfg.optimizer.max_rollouts
        assert budget == sweep.budget
    with pytest.raises(ValueError, match="experiment"):
        E.plan_sweeps("fig99")


def test_information_gain_runs_at_the_weight_rule_of_every_preset():
    """The rule (studies/paper/weights.py) sets w_info = w_trace of the preset's scenario: the
    cost comparison's information-gain runs must not keep the YAML's single-robot value.
    """
    traced = {}
    for path in sorted((E.CONF_DIR / "experiment").glob("*.yaml")):
        cfg = E.compose_config([f"experiment={path.stem}"])
        if cfg.cost.w_trace > 0:
            traced.setdefault(cfg.scenario.name, set()).add(float(cfg.cost.w_trace))
    assert all(len(v) == 1 for v in traced.values()), traced  # one rule value per scenario
    for path in sorted((E.CONF_DIR / "experiment").glob("*.yaml")):
        overrides = E.retarget(path.stem, "cost", "information_gain")
        cfg = E.compose_config(
            [
                f"experiment={path.stem}",
                *(f"{k}={v}" for k, v in overrides.items() if v is not None),
            ]
            + [k for k, v in overrides.items() if v is None]
        )
        (want,) = traced[cfg.scenario.name]
        assert cfg.cost.w_info == want, f"{path.stem}: w_info {cfg.cost.w_info}, rule {want}"
    # and the study's own sweeps compose to it
    for sweep in E.plan_sweeps("costs", "reduced", range(1)):
        cfg = E.compose_config(sweep.override_list())
        if sweep.variant == "information_gain":
            assert {float(cfg.cost.w_info)} == traced[cfg.scenario.name], sweep.preset


def _horizon_s(scenario) -> float:
    if scenario.get("horizon_steps") is not None:
        return float(scenario.horizon_steps) * float(scenario.dt)
    return float(scenario.duration_s)


@pytest.mark.parametrize("name", ["fig1", "fig2_3", "fig4_7", "fig8_10", "fig11"])
def test_reduced_profile_composes_to_the_reduced_scale(name):
    """Each reduced sweep builds a config at dt = 0.25 s with the paper sweep's horizon in
    seconds and fewer evaluation runs; the paper sweep keeps the paper's dt = 0.05 s.
    """
    paper = E.plan_sweeps(name, "paper", range(2))
    reduced = E.plan_sweeps(name, "reduced", range(2))
    assert [(s.preset, s.variant) for s in reduced] == [(s.preset, s.variant) for s in paper]
    for p, r in zip(paper, reduced, strict=True):
        cp, cr = E.compose_config(p.override_list()), E.compose_config(r.override_list())
        assert cp.scenario.dt == pytest.approx(0.05)
        assert cr.scenario.dt == pytest.approx(E.REDUCED_DT)
        assert _horizon_s(cr.scenario) == pytest.approx(_horizon_s(cp.scenario))
        assert cr.evaluation.runs < cp.evaluation.runs
        # the rest of the job is the paper's: same cost and optimizer
        assert cr.cost == cp.cost and cr.optimizer == cp.optimizer


def test_reduced_profile_without_the_profile_group_sets_dt_and_steps(monkeypatch):
    """A checkout without ``conf/profile/reduced.yaml``: the study sets ``scenario.dt`` itself and
    divides a preset's ``horizon_steps`` by 5 (the same horizon in seconds).
    """
    from types import SimpleNamespace

    from omegaconf import OmegaConf

    monkeypatch.setattr(E, "_has_profile_group", lambda: False)
    # fig1 gives its horizon in seconds: only dt changes
    assert E.profile_overrides("fig1_trace", "reduced") == {"scenario.dt": E.REDUCED_DT}
    sweep = E.plan_sweeps("fig1", "reduced", range(1))[1]
    assert sweep.overrides == {"experiment": "fig1_trace", "scenario.dt": E.REDUCED_DT}
    cfg = E.compose_config(sweep.override_list())
    assert cfg.scenario.dt == pytest.approx(E.REDUCED_DT)
    fig1 = E.compose_config(["experiment=fig1_trace"])
    assert cfg.scenario.duration_s == fig1.scenario.duration_s
    # a preset given in steps: 100 paper steps -> 20 reduced steps
    steps = {"horizon_steps": 100}
    monkeypatch.setattr(
        E,
        "compose_config",
        lambda overrides: SimpleNamespace(scenario=OmegaConf.create(steps)),
    )
    assert E.profile_overrides("any", "reduced") == {
        "scenario.dt": E.REDUCED_DT,
        "scenario.horizon_steps": 20,
    }
    steps["horizon_steps"] = 101
    with pytest.raises(ValueError, match="multiple of 5"):
        E.profile_overrides("any", "reduced")
    assert E.profile_overrides("any", "paper") == {}
    with pytest.raises(ValueError, match="--profile"):
        E.profile_overrides("any", "tiny")


def test_bad_input_exits_1(tmp_path, capsys):
    assert study_run.main(["fig99", "--out", str(tmp_path)]) == 1
    assert "experiment" in capsys.readouterr().err
    assert study_run.main(["fig1", "--seeds", "0", "--out", str(tmp_path)]) == 1
    assert "--seeds" in capsys.readouterr().err
    assert study_run.main(["fig1", "--set", "novalue", "--out", str(tmp_path)]) == 1
    assert "--set" in capsys.readouterr().err
    assert not (tmp_path / "REPORT.md").exists()


def test_end_to_end_tiny_fig8_10(tmp_path, capsys, monkeypatch):
    """Two seeds, a 10 s horizon, 120 rollouts: sweeps, rows, claims, figures, REPORT.md."""
    monkeypatch.setattr(study_run, "code_version", lambda: "commit-a")
    tiny = (
        "scenario.duration_s=10 optimizer.max_rollouts=120 optimizer.population=20 "
        "evaluation.runs=4 output.figures=false"
    )
    args = [
        "fig8_10",
        "--profile",
        "reduced",
        "--seeds",
        "2",
        "--out",
        str(tmp_path),
        "--set",
        tiny,
    ]
    assert study_run.main(args) == 0
    report = (tmp_path / "REPORT.md").read_text()
    for text in (
        "fig8_landmarks_no_trace",
        "fig9_10_landmarks_trace",
        "mutual visibility fraction",
        "first mutual sighting",
    ):
        assert text in report
    results = pd.read_csv(tmp_path / "results.csv")
    assert len(results) == 4 and (results["status"] == "ok").all()
    assert sorted(results["seed"]) == [0, 0, 1, 1]
    claims = pd.read_csv(tmp_path / "claims.csv")
    # per preset: goal reached, the plan's miss against the drift, the drift ratio, consistency
    # through the trajectory (3 sigma, NEES); then visibility, trace, the two sighting drops and
    # Fig. 10 per robot
    assert len(claims) == 2 * 5 + 2 + 2 + 3 and (claims["n"] <= 2).all()
    for text in ("the drift the noise model predicts", "inside 3 sigma", "not drastically"):
        assert claims["claim"].str.contains(text).any(), text
    for name in (
        "fig8_10_overlay.png",
        "fig8_10_fig9_10_landmarks_trace_plan.png",
        "fig8_10_fig9_10_landmarks_trace_errors.png",
        "fig8_10_fig9_10_landmarks_trace_bounds.png",
    ):
        assert (tmp_path / "figures" / name).stat().st_size > 0
    # a finished sweep is reused, not rerun; a different spec in the same folder is refused
    capsys.readouterr()
    assert study_run.main(args) == 0
    assert capsys.readouterr().out.count("reused") == 2
    assert study_run.main(args[:-1] + [args[-1].replace("runs=4", "runs=3")]) == 1
    assert "--force" in capsys.readouterr().err
    # the same spec on other code (e.g. new weights in the presets) is not silently reused
    monkeypatch.setattr(study_run, "code_version", lambda: "commit-b")
    assert study_run.main(args) == 1
    assert "other code" in capsys.readouterr().err


def test_tuned_values_run_beside_the_defaults(tmp_path):
    """``--tuned``: each compared option named in a tuned.yaml gets a ``<option>_tuned`` sweep
    at the same budget with its values, and the config it composes carries them.
    """
    path = tmp_path / "tuned.yaml"
    path.write_text("cem:\n  population: 20\n  rho: 0.2\nnot_compared:\n  x: 1\n")
    tuned = E.read_tuned(path)
    opt = E.plan_sweeps(
        "optimizers",
        "reduced",
        range(2),
        budget=300,
        optimizers=["cem", "random"],
        reference_optimizers=[],
        presets=["fig1_trace"],
        tuned=tuned,
    )
    assert {s.variant for s in opt} == {"cem", "random", "cem_tuned"}
    sweep = next(s for s in opt if s.variant == "cem_tuned")
    cfg = E.compose_config(sweep.override_list())
    assert (cfg.optimizer.population, cfg.optimizer.rho, sweep.budget) == (20, 0.2, 300)
    with pytest.raises(ValueError, match="--tuned"):
        E.read_tuned(tmp_path / "missing.yaml")


def test_a_claim_discriminates_only_when_a_control_that_targets_it_breaks_it():
    from studies.paper.report import control_verdicts, discrimination

    def claims(*rows):
        return pd.DataFrame(
            [
                {"experiment": e, "claim": c, "holds": h, "mean": m, "kind": "claim"}
                for e, c, h, m in rows
            ]
        )

    main = claims(
        ("fig1", "with the trace term >= 1.3x the landmark sightings", True, 30.0),
        ("fig1", "`fig1_trace`: every robot reaches its target", True, 0.1),
        ("fig11", "`fig11_obstacle`: no run enters the safety circle", True, 1.0),
        ("fig8_10", "`p`: a robot-robot sighting sharply reduces the bound", True, 0.9),
    )
    controls = {
        "no_trace": (
            E.CONTROLS["no_trace"],
            claims(("fig1", "with the trace term >= 1.3x the landmark sightings", False, 1.0)),
        ),
        "obstacle_ignored": (
            E.CONTROLS["obstacle_ignored"],
            claims(("fig11", "`fig11_obstacle`: no run enters the safety circle", True, 0.8)),
        ),
        "no_robot_sensing": (
            E.CONTROLS["no_robot_sensing"],
            claims(
                ("fig8_10", "`p`: a robot-robot sighting sharply reduces the bound", math.nan, 0.0)
            ),
        ),
    }
    verdicts = control_verdicts(main, controls)
    assert list(verdicts["control"]) == ["no_trace", "", "obstacle_ignored", "no_robot_sensing"]
    assert list(discrimination(verdicts)) == [
        "discriminates",  # the control breaks it
        "cannot discriminate",  # no control targets it
        "cannot discriminate",  # it still holds under its control
        "undetermined",  # the control left it undetermined
    ]


@pytest.mark.slow
def test_end_to_end_tiny_negative_control(tmp_path, monkeypatch):
    """The main fig1 study and its no_trace control at a tiny size: the control's own study
    report, and the controls report built from both.
    """
    monkeypatch.setattr(study_run, "code_version", lambda: "commit-a")
    tiny = [
        "--set",
        "budget.max_rollouts=60 optimizer.population=20 evaluation.runs=3 output.figures=false",
    ]
    common = ["--profile", "reduced", "--seeds", "2", *tiny]
    main = tmp_path / "main"
    assert study_run.main(["fig1", "--out", str(main), *common]) == 0
    out = tmp_path / "controls"
    assert study_run.main(["controls", "--controls", "no_trace", "--out", str(out), *common]) == 1
    args = ["controls", "--controls", "no_trace", "--main", str(main), "--out", str(out), *common]
    assert study_run.main(args) == 0
    assert (out / "no_trace" / "REPORT.md").is_file()  # the control's own study report
    verdicts = pd.read_csv(out / "controls.csv").fillna({"control": ""})
    targeted = verdicts["claim"].str.contains("with the trace term|line landmarks|best plan found")
    assert targeted.sum() == 5 and set(verdicts[targeted]["control"]) == {"no_trace"}
    assert set(verdicts[~targeted]["control"]) == {""}
    assert "negative controls" in (out / "REPORT.md").read_text()
    spec = json.loads((out / "no_trace" / "fig1" / "fig1_trace" / "sweep.json").read_text())
    assert "cost.w_trace=0.0" in spec["overrides"]  # the control's condition, last


def test_a_claim_names_the_papers_sentence_or_is_marked_the_projects_own():
    blind = "`p`, first mutual sighting: the robot that has seen no landmark loses >= 50%"
    assert "drastic reduction" in C.paper_statement("fig8_10", blind)[0]
    assert C.paper_statement("fig11", "`fig11_obstacle`: no run enters the safety circle") == (
        "while avoiding the obstacle that is in their way",
        "Sec. VI-B, Fig. 11",
    )
    # the paper states consistency for Figs. 2-5 only; the optimizer claims are ours
    assert C.paper_statement("fig2_3", "`fig2_meet`: the estimate is consistent") is not None
    assert C.paper_statement("fig8_10", "`p`: the estimate is consistent through it") is None
    assert C.paper_statement("optimizers", "`fig1_trace`: cem beats random") is None
    assert (
        C.paper_statement("fig1", "`fig1_trace`: the noise-free plan ends closer to its targets")
        is None
    )


def test_a_placebo_control_runs_one_condition_under_both_labels_and_references_run_plain():
    same = E.control_sweeps(E.CONTROLS["same_cost"], "reduced", range(2))
    by = {(s.preset, s.variant): s for s in same}
    assert (
        by["fig2_meet", "information_gain"].overrides == by["fig2_meet", "terminal_trace"].overrides
    )
    methods = E.control_sweeps(E.CONTROLS["random_as_method"], "reduced", range(2))
    by = {(s.preset, s.variant): s for s in methods}
    assert by["fig1_trace", "cem"].overrides == by["fig1_trace", "random"].overrides
    assert {s.variant for s in methods if (s.budget_factor or 1) > 1} == {"cem_x10"}
    no_trace = E.control_sweeps(E.CONTROLS["no_trace"], "reduced", range(2))
    reference = next(s for s in no_trace if s.variant == "cem_x10")
    assert "cost.w_trace" not in reference.overrides  # the yardstick keeps its own objective
    assert all(s.overrides.get("cost.w_trace") == 0.0 for s in no_trace if s.variant == "")


def test_a_moved_study_folder_still_finds_its_jobs(tmp_path):
    from studies.paper.report import _resolve

    sweep = tmp_path / "moved" / "fig1" / "fig1_trace"
    (sweep / "seed=0").mkdir(parents=True)
    recorded = str(tmp_path / "original" / "fig1" / "fig1_trace" / "seed=0")  # where it ran
    assert _resolve(sweep, recorded) == sweep / "seed=0"
    assert _resolve(sweep, "seed=0") == sweep / "seed=0"
    assert _resolve(sweep, str(tmp_path / "gone")) == tmp_path / "gone"  # nothing to find
