"""The Hydra app end to end: CLI runs, artifacts, bad input, user plug-ins (reduced budgets)."""

import os
import subprocess
import sys
from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from compose_helpers import FAST, compose_cfg

from activeslam.experiments.app import build, run
from activeslam.planning.evaluation import evaluate_plan, evaluation_seed
from activeslam.reporting.results import METRIC_COLUMNS

REPO = Path(__file__).resolve().parents[1]


def cli(args, cwd, check_rc=None):
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    )
    proc = subprocess.run(
        [sys.executable, "-m", "activeslam", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    if check_rc is not None:
        assert proc.returncode == check_rc, proc.stdout + proc.stderr
    return proc


def test_run_writes_row_trajectory_and_figures(tmp_path):
    row = run(compose_cfg(["scenario=two_robot_meet"]), tmp_path, verbose=False)
    assert row["status"] == "ok" and row["scenario"] == "two_robot_meet"
    assert row["estimator"] == "joseph_ekf" and row["optimizer"] == "cem"
    table = pd.read_parquet(tmp_path / "result.parquet")
    assert len(table) == 1
    for col in (
        "scenario",
        "estimator",
        "cost",
        "optimizer",
        "seed",
        "status",
        "error",
        *METRIC_COLUMNS,
        "cfg.scenario.dt",
        "cfg.optimizer.population",
        "cfg.cost.w_trace",
        "cfg.evaluation.runs",
    ):
        assert col in table.columns, col
    assert table["cfg.scenario.duration_s"].iloc[0] == 50  # horizon_steps derived: 200 (below)
    assert 0.0 <= table["mutual_visibility_fraction"].iloc[0] <= 1.0
    traj = np.load(tmp_path / "trajectory.npz")
    assert traj["nominal_poses"].shape == (201, 2, 3)
    assert traj["pose_var"].shape == (201, 2, 3)
    assert not any(f.endswith(".pkl") for f in os.listdir(tmp_path))
    for fig in ("plan.png", "errors.png", "trace.png"):
        assert (tmp_path / fig).stat().st_size > 10_000
    history = pd.read_parquet(tmp_path / "history.parquet")
    assert len(history) == row["iterations"]
    # the row's numbers are the evaluation of the plan it saved, on the run's noise: redo it
    cfg = compose_cfg(["scenario=two_robot_meet"])
    problem = build(cfg)[1]
    theta = traj["theta"]
    assert row["plan_cost"] == pytest.approx(float(problem.evaluate(theta[None]).total[0]))
    want, _ = evaluate_plan(
        problem,
        theta,
        cfg.evaluation.runs,
        evaluation_seed(cfg.evaluation.seed, cfg.seed),
    )
    for key, value in want.items():
        assert table[key].iloc[0] == pytest.approx(value, rel=1e-12, nan_ok=True), key


def test_same_config_and_seed_give_the_same_row(tmp_path):
    # without its initial turn rate the robot's start mean misses the target by metres, so the
    # search leaves it and the seed shows (single_robot's own start mean is the least-turning
    # arc, close to the optimum, which every seed of a 3-iteration search returns)
    off = ["scenario.robots.0.initial_omega=0"]
    a = run(compose_cfg([*off, "seed=3"]), tmp_path / "a", verbose=False)
    b = run(compose_cfg([*off, "seed=3"]), tmp_path / "b", verbose=False)
    c = run(compose_cfg([*off, "seed=4"]), tmp_path / "c", verbose=False)
    keys = [k for k in a if k not in ("wall_time_s", "compute_s")]  # wall clock
    pd.testing.assert_frame_equal(pd.DataFrame([a])[keys], pd.DataFrame([b])[keys])
    assert a["plan_cost"] != c["plan_cost"]


def test_cli_from_another_directory_prints_summary_and_paths(tmp_path):
    out = tmp_path / "run"
    proc = cli([*FAST, f"hydra.run.dir={out}"], cwd=tmp_path, check_rc=0)
    assert "[cem] iter   1" in proc.stdout
    assert "final_goal_error" in proc.stdout and str(out / "result.parquet") in proc.stdout
    assert pd.read_parquet(out / "result.parquet")["status"].iloc[0] == "ok"


def test_unknown_option_gets_hydras_error(tmp_path):
    proc = cli(["scenario=nowhere", f"hydra.run.dir={tmp_path}"], cwd=tmp_path)
    assert proc.returncode != 0
    assert "nowhere" in proc.stderr and "scenario" in proc.stderr


@pytest.mark.parametrize(
    "override, key",
    [
        ("scenario.dt=0", "scenario.dt"),
        ("scenario.horizon_steps=-5", "scenario.horizon_steps"),
        ("scenario.segments=0", "scenario.segments"),
        ("optimizer.rho=1.5", "optimizer.rho"),
        ("optimizer.population=1", "optimizer.population"),
        ("cost.w_trace=-1", "cost.w_trace"),
        ("cost.control_weight=-0.5", "cost.control_weight"),
        ("scenario.sensing_range=0", "scenario.sensing_range"),
        ("scenario.wheel_noise_density=-0.1", "scenario.wheel_noise_density"),
        ("scenario.dt=.nan", "scenario.dt"),
        ("scenario.robots.0.target=[-1.5,10.0]", "scenario.robots[0].target"),
        ("scenario.robots.1.start=[-1.0,9.0,0.0]", "scenario.robots[1].start"),
        ("planning.rollout_noise='false'", "planning.rollout_noise"),
        ("planning.obstacles=maybe", "planning.obstacles"),
        ("evaluation.wheel_noise_scale=0", "evaluation.wheel_noise_scale"),
        ("estimator.structured=maybe", "estimator.structured"),
        ("seed=99999999999999999999999", "seed"),
    ],
)
def test_invalid_value_is_named_exits_nonzero_and_writes_no_success(tmp_path, override, key):
    overrides = [*FAST, override]
    if "robots" in override:
        overrides.insert(0, "scenario=two_robot_obstacle")
    proc = cli([*overrides, f"hydra.run.dir={tmp_path}"], cwd=tmp_path)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and key in errors[0], proc.stderr
    row = pd.read_parquet(tmp_path / "result.parquet").iloc[0]
    assert row["status"] == "failed" and key in row["error"]
    assert np.isnan(row["cost_total"])
    assert not (tmp_path / "trajectory.npz").exists()


def test_user_config_dir_plugin_cost(tmp_path):
    plugin = tmp_path / "myconf"
    (plugin / "cost").mkdir(parents=True)
    (plugin / "my_costs.py").write_text(
        "import numpy as np\n"
        "from activeslam.planning.costs import TerminalTrace\n"
        "class GoalOnly(TerminalTrace):\n"
        "    name = 'goal_only'\n"
        "    def uncertainty(self, batch, scenario):\n"
        "        return np.zeros(batch.K)\n"
    )
    (plugin / "cost" / "goal_only.yaml").write_text(
        "_target_: my_costs.GoalOnly\nw_trace: 0.0\ncontrol_weight: 10.0\ngoal_weight: 1.0\n"
    )
    out = tmp_path / "run"
    cli(
        ["--config-dir", str(plugin), "cost=goal_only", *FAST, f"hydra.run.dir={out}"],
        cwd=REPO.parent,
        check_rc=0,
    )
    row = pd.read_parquet(out / "result.parquet").iloc[0]
    assert row["cost"] == "goal_only" and row["cost_uncertainty"] == 0.0


def test_readme_plugin_optimizer_runs_from_its_config_dir(tmp_path):
    out = tmp_path / "run"
    cli(
        [
            "--config-dir",
            str(REPO / "examples" / "plugins"),
            "optimizer=random_search",
            *FAST,
            "optimizer.max_iterations=2",
            f"hydra.run.dir={out}",
        ],
        cwd=tmp_path,
        check_rc=0,
    )
    row = pd.read_parquet(out / "result.parquet").iloc[0]
    assert row["optimizer"] == "random_search" and row["status"] == "ok"
    assert row["rollouts"] == 1 + 2 * 16  # the start, then two iterations of 16 samples


def test_messages_show_plain_numbers():
    from activeslam.core.validation import check_bool, check_scalar

    with pytest.raises(ValueError, match=r"^x: expected a value > 0, got 0\.0$"):
        check_scalar("x", np.float64(0.0), positive=True)
    with pytest.raises(ValueError, match=r"in \(0, 1\), got 1\.5$"):
        check_scalar("x", 1.5, open_interval=(0.0, 1.000000000001))
    with pytest.raises(ValueError, match="estimator.alpha"):
        compose_and_build(["estimator=ukf", "estimator.alpha=0"])
    assert check_bool("b", np.bool_(True)) is True
    for bad in ("false", "true", 0, 1, None):
        with pytest.raises(ValueError, match="b: expected a boolean"):
            check_bool("b", bad)


def compose_and_build(overrides):
    from activeslam.experiments.app import build

    return build(compose_cfg(overrides))


def plugin_optimizer(folder: Path, module: str, cls: str, source: str) -> Path:
    """A user's config folder with ``optimizer=<module>``: ``<module>.py`` holding ``source``
    and its YAML building ``<module>.<cls>`` with a tiny budget.
    """
    (folder / "optimizer").mkdir(parents=True, exist_ok=True)
    (folder / f"{module}.py").write_text(source)
    (folder / "optimizer" / f"{module}.yaml").write_text(
        f"_target_: {module}.{cls}\npopulation: 4\nmax_iterations: 2\n"
    )
    return folder


def test_single_run_failure_of_any_kind_is_one_line_and_a_row(tmp_path):
    """A non-ValueError (a plug-in optimizer that raises) still gives one error line, exit 1, a
    failed row with its error_type, and the traceback in the run folder, not on the screen.
    """
    plugin = plugin_optimizer(
        tmp_path / "myconf",
        "boom",
        "Boom",
        "from activeslam.optimizers.cem import CrossEntropy\n"
        "class Boom(CrossEntropy):\n"
        "    def ask(self, rng):\n"
        "        raise ZeroDivisionError('boom')\n",
    )
    (plugin / "optimizer" / "wrong.yaml").write_text(
        "_target_: collections.OrderedDict\npopulation: 4\nmax_iterations: 2\n"
    )
    out = tmp_path / "run"
    proc = cli(
        ["--config-dir", str(plugin), "optimizer=boom", *FAST, f"hydra.run.dir={out}"],
        cwd=tmp_path,
        check_rc=1,
    )
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "ZeroDivisionError: boom" in errors[0]
    assert "Traceback" not in proc.stderr
    row = pd.read_parquet(out / "result.parquet").iloc[0]
    assert row["status"] == "failed" and row["error_type"] == "ZeroDivisionError"
    assert "ZeroDivisionError" in (out / "traceback.txt").read_text()
    # a plug-in YAML that builds the wrong kind of object: named, not a crash later
    out = tmp_path / "wrong"
    proc = cli(
        ["--config-dir", str(plugin), "optimizer=wrong", *FAST, f"hydra.run.dir={out}"],
        cwd=tmp_path,
        check_rc=1,
    )
    assert "error: optimizer: _target_ collections.OrderedDict built a" in proc.stderr


def _run_dir_at(instant: datetime, monkeypatch, overrides=()) -> str:
    """``hydra.run.dir`` as Hydra resolves it for a run started at ``instant`` (its ``now``
    resolver reads ``datetime.now`` of ``hydra.core.utils``, frozen here).
    """
    import hydra.core.utils as hydra_utils
    from hydra import compose, initialize_config_dir
    from hydra.core.hydra_config import HydraConfig

    from activeslam.experiments.registry import CONF_DIR

    class Frozen(datetime):
        @classmethod
        def now(cls, tz=None):
            return instant

    monkeypatch.setattr(hydra_utils, "datetime", Frozen)
    previous = HydraConfig.instance().cfg
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose("config", overrides=list(overrides), return_hydra_config=True)
            HydraConfig.instance().set_config(cfg)
            return str(cfg.hydra.run.dir)
    finally:
        HydraConfig.instance().cfg = previous


def test_two_single_runs_in_the_same_second_get_two_folders(monkeypatch):
    # two runs 1 microsecond apart in the same second (and two further apart in it)
    first = _run_dir_at(datetime(2026, 3, 4, 5, 6, 7, 500_000), monkeypatch)
    second = _run_dir_at(datetime(2026, 3, 4, 5, 6, 7, 500_001), monkeypatch)
    last = _run_dir_at(datetime(2026, 3, 4, 5, 6, 7, 999_999), monkeypatch)
    assert len({first, second, last}) == 3, (first, second, last)
    # the name is the clock's: the same instant gives the same folder, under outputs/<date>/
    assert _run_dir_at(datetime(2026, 3, 4, 5, 6, 7, 500_000), monkeypatch) == first
    assert first.startswith("outputs/2026-03-04/05-06-07")
    assert first.endswith("_single_robot_cem")


def test_two_concurrent_single_runs_write_two_rows(tmp_path):
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    )
    args = [
        sys.executable,
        "-m",
        "activeslam",
        *FAST,
        "optimizer.max_iterations=1",
        "output.figures=false",
    ]
    procs = [
        subprocess.Popen(
            args,
            cwd=tmp_path,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(2)
    ]
    for proc in procs:
        assert proc.wait(timeout=300) == 0, proc.stderr.read()
    rows = [pd.read_parquet(p) for p in tmp_path.glob("outputs/*/*/result.parquet")]
    assert len(rows) == 2 and rows[0]["run_dir"].iloc[0] != rows[1]["run_dir"].iloc[0]


def test_readme_override_example_composes_and_builds():
    readme = (REPO / "README.md").read_text()
    start = readme.index("Any value can be overridden (`") + len("Any value can be overridden (`")
    example = readme[start : readme.index("`", start)].split()
    compose_and_build(example)


def test_help_names_the_experimental_options(tmp_path):
    """An option whose YAML begins ``# experimental: why`` is listed, with why, by ``--help``."""
    from activeslam.experiments.registry import experimental_options

    marked = experimental_options()
    assert "optimizer=torch_adam" in marked and "fig2_meet" in marked["optimizer=torch_adam"]
    (tmp_path / "optimizer").mkdir()
    (tmp_path / "optimizer" / "mine.yaml").write_text("# experimental: untested\n_target_: x\n")
    (tmp_path / "optimizer" / "plain.yaml").write_text("# a comment\n_target_: x\n")
    assert experimental_options(tmp_path) == {"optimizer=mine": "untested"}
    res = cli(["--help"], cwd=tmp_path, check_rc=0)
    assert f"optimizer=torch_adam: {marked['optimizer=torch_adam']}" in res.stdout


def test_a_planner_blind_to_the_obstacle_is_still_judged_by_it(tmp_path):
    """planning.obstacles=false (the Fig. 11 negative control): the optimizer's problem has no
    obstacle, the executions are scored against it, and closed loop refuses it.
    """
    cfg = compose_cfg(["scenario=two_robot_obstacle", "planning.obstacles=false"])
    scenario, problem, _, _ = build(cfg)
    assert scenario.obstacle_list and not problem.scenario.obstacle_list
    row = run(cfg, tmp_path, verbose=False)
    assert np.isfinite(row["min_obstacle_clearance"])  # the executions met the obstacle
    closed = compose_cfg(
        ["scenario=two_robot_obstacle", "planning.obstacles=false", "execution=closed_loop"]
    )
    with pytest.raises(ValueError, match="planning.obstacles"):
        run(closed, tmp_path / "closed", verbose=False)
    assert not (tmp_path / "closed").exists()


def test_ctrl_c_before_planning_began_still_leaves_an_interrupted_row(tmp_path):
    """A Ctrl-C while the run is still being built (here: a plug-in optimizer whose constructor
    receives it) is a row, never a gap in the sweep.
    """
    plugin = plugin_optimizer(
        tmp_path / "myconf",
        "ctrlc",
        "CtrlC",
        "class CtrlC:\n    def __init__(self, population, max_iterations):\n"
        "        raise KeyboardInterrupt\n",
    )
    out = tmp_path / "run"
    proc = cli(
        ["--config-dir", str(plugin), "optimizer=ctrlc", *FAST, f"hydra.run.dir={out}"],
        cwd=tmp_path,
    )
    assert proc.returncode == 130, proc.stdout + proc.stderr
    row = pd.read_parquet(out / "result.parquet").iloc[0]
    assert row["status"] == "interrupted" and "Ctrl-C" in row["error"]
    assert np.isnan(row["cost_total"])
