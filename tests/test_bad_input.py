"""Bad input, declared once: the constraint tables, and the inputs that used to get through.

Each class declares its constructor's constraints (``_parameter_constraints``,
:mod:`activeslam.core.params`); its error names the argument, and the app prefixes the config
group. The five inputs of issue 15 item 8 each get a test: ``output.figures=maybe``,
``output.sampled_trajectories=-1``, an evaluation run that touches an obstacle, an unwritable
``hydra.run.dir``, and a plug-in YAML that does not parse.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from compose_helpers import compose_cfg

from activeslam.core.params import (
    Boolean,
    Integer,
    Options,
    ParameterError,
    Real,
    check,
    validate_params,
)
from activeslam.experiments.app import run
from activeslam.experiments.registry import make

REPO = Path(__file__).resolve().parents[1]


def _cli(args, cwd):
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    )
    env.pop("HYDRA_FULL_ERROR", None)
    return subprocess.run(
        [sys.executable, "-m", "activeslam", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def _error_lines(proc) -> list[str]:
    return [line for line in proc.stderr.splitlines() if line.startswith("error:")]


# ------------------------------------------------------------------ the mechanism
@pytest.mark.parametrize(
    "rules, value, message",
    [
        ([Integer(2)], 1, "x: expected an integer >= 2, got 1"),
        ([Integer(2)], 2.5, "x: expected an integer >= 2, got 2.5"),
        ([Integer(2)], True, "x: expected an integer >= 2, got True"),
        ([Real(0, closed="neither")], 0.0, "x: expected a number > 0, got 0.0"),
        ([Real(0)], math.inf, "x: expected a number >= 0, got inf"),
        ([Real(0, 1, closed="right")], 1.5, "x: expected a number in (0, 1], got 1.5"),
        ([Integer(0), None], -1, "x: expected an integer >= 0 or null, got -1"),
        ([Options(("a", "b"))], "c", "x: expected one of ['a', 'b'], got 'c'"),
        ([Boolean()], "false", "x: expected a boolean (true or false, unquoted), got 'false'"),
        ([Boolean()], 0, "x: expected a boolean (true or false, unquoted), got 0"),
    ],
)
def test_a_violation_names_the_argument_and_what_was_expected(rules, value, message):
    with pytest.raises(ParameterError) as err:
        check("x", value, rules)
    assert str(err.value) == message
    assert err.value.name == "x" and isinstance(err.value, ValueError)
    assert str(err.value.prefixed("group")) == f"group.{message}"


def test_checked_values_come_back_converted():
    out = validate_params(
        {"n": [Integer(1)], "w": [Real(0)], "b": [Boolean()], "s": [Real(0), None]},
        {"n": 30.0, "w": 1, "b": np.bool_(True), "s": None, "other": "left alone"},
    )
    assert out == {"n": 30, "w": 1.0, "b": True, "s": None}
    assert type(out["n"]) is int and type(out["w"]) is float and type(out["b"]) is bool


def test_the_class_names_the_argument_and_the_registry_the_config_key():
    from activeslam.optimizers.cem import CrossEntropy

    with pytest.raises(ParameterError, match=r"^population: expected an integer >= 2, got 1$"):
        CrossEntropy(population=1)
    with pytest.raises(
        ValueError, match=r"^optimizer\.population: expected an integer >= 2, got 1$"
    ):
        make("optimizer", "cem", population=1)
    with pytest.raises(ValueError, match=r"^optimizer\.restarts\.starts: expected an integer"):
        make("optimizer", "cem", restarts={"starts": 0})
    with pytest.raises(ValueError, match=r"^cost\.w_trace: expected a number >= 0, got -1"):
        make("cost", "terminal_trace", w_trace=-1)
    with pytest.raises(ValueError, match=r"^estimator\.alpha: expected a number > 0, got 0"):
        make("estimator", "ukf", alpha=0)


#: the modules whose classes declare constraints (a new one belongs here)
DECLARING_MODULES = (
    "activeslam.estimators.ekf",
    "activeslam.estimators.ukf",
    "activeslam.model.controls",
    "activeslam.model.scenario",
    "activeslam.model.system",
    "activeslam.optimizers.budget",
    "activeslam.optimizers.casadi_opt",
    "activeslam.optimizers.cem",
    "activeslam.optimizers.pi2",
    "activeslam.optimizers.random_draws",
    "activeslam.optimizers.restart_policy",
    "activeslam.optimizers.scp",
    "activeslam.optimizers.torch_adam",
    "activeslam.planning.costs",
    "activeslam.planning.symbolic",
)


def _declaring_classes():
    modules = [importlib.import_module(name) for name in DECLARING_MODULES]
    found = {}
    for module in modules:
        for obj in vars(module).values():
            if inspect.isclass(obj) and "_parameter_constraints" in vars(obj):
                found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return sorted(found.items())


@pytest.mark.parametrize("name, cls", _declaring_classes(), ids=lambda x: str(x).split(".")[-1])
def test_every_declared_constraint_names_a_constructor_argument(name, cls):
    if dataclasses.is_dataclass(cls):
        arguments = {f.name for f in dataclasses.fields(cls)}
    else:
        arguments = set()
        for klass in cls.__mro__:
            if "__init__" in vars(klass):
                arguments |= set(inspect.signature(vars(klass)["__init__"]).parameters)
    missing = set(cls._parameter_constraints) - arguments
    assert not missing, f"{name}: constraints for no argument: {sorted(missing)}"


# ------------------------------------------------------------ the five inputs
@pytest.mark.parametrize(
    "override, message",
    [
        ("output.figures=maybe", r"^output\.figures: expected a boolean .*got 'maybe'$"),
        ("output.figures='true'", r"^output\.figures: expected a boolean .*got 'true'$"),
        ("output.sampled_trajectories=-1", r"^output\.sampled_trajectories: .*>= 0, got -1$"),
    ],
)
def test_output_keys_are_checked_before_any_compute(tmp_path, override, message):
    with pytest.raises(ParameterError, match=message):
        run(compose_cfg([override]), tmp_path, verbose=False)
    assert not list(tmp_path.iterdir())  # nothing written, nothing optimised


def _obstacle_beside_the_start_plan(gap: float) -> tuple[list[str], np.ndarray]:
    """Overrides that put a unit obstacle ``gap`` m beside the middle of the start plan's
    noise-free path (no planning margin), and that plan: feasible as planned, while noisy
    executions of it can touch the circle. Independent of any optimizer.
    """
    from activeslam.experiments.app import build

    base = ["profile=reduced", "scenario.safety_margin=0"]
    _, problem, _, _ = build(compose_cfg(base, fast=False))
    theta = np.asarray(problem.init_mean, float)
    path = problem.simulate(theta[None], None, record=True).recording.true_poses[0, :, 0]
    x, y, phi = path[len(path) // 2]
    center = np.array([x, y]) + np.array([-np.sin(phi), np.cos(phi)]) * (1.0 + gap)
    obstacle = f"scenario.obstacles=[{{center:[{center[0]:.4f},{center[1]:.4f}],radius:1.0}}]"
    return [*base, obstacle], theta


def test_a_colliding_evaluation_run_is_counted_and_keeps_the_costs_finite():
    from activeslam.experiments.app import build
    from activeslam.planning.evaluation import evaluate_plan

    overrides, theta = _obstacle_beside_the_start_plan(gap=0.05)
    _, problem, _, _ = build(compose_cfg(overrides, fast=False))
    assert problem.score(problem.simulate(theta[None], None), margin=0.0).feasible[0]
    runs, seed = 20, (1, 0)
    metrics, batch = evaluate_plan(problem, theta, runs, seed)
    # the same noisy runs, scored independently: which entered the circle, and their costs
    collided = batch.min_clearance <= 0
    assert 0 < collided.sum() < runs  # the case of the issue: some runs touch, some do not
    terms = problem.score(batch, margin=0.0)
    assert np.all(np.isinf(terms.total[collided]))  # what used to poison the mean
    assert metrics["collision_rate"] == pytest.approx(collided.mean())
    assert metrics["min_obstacle_clearance"] < 0
    free = ~collided
    assert metrics["cost_total"] == pytest.approx(terms.total[free].mean(), rel=1e-12)
    for term in ("goal", "uncertainty", "control"):
        assert metrics[f"cost_{term}"] == pytest.approx(terms.terms[term][free].mean(), rel=1e-12)
    # the other metrics stay over all runs
    assert metrics["landmark_sightings"] == pytest.approx(batch.landmark_sightings.mean())


def test_no_collision_free_run_gives_nan_costs_and_says_so(capsys):
    from activeslam.experiments.app import _print_summary, collision_warning

    row = {"collision_rate": 0.25, "evaluation_runs": 8, "cost_total": 1.0}
    assert collision_warning(row).startswith(
        "warning: 2 of 8 evaluation runs entered an obstacle's safety circle"
    )
    assert "no run was collision-free" in collision_warning({**row, "collision_rate": 1.0})
    assert collision_warning({**row, "collision_rate": 0.0}) is None
    assert collision_warning({**row, "collision_rate": float("nan")}) is None
    _print_summary(row, {}, 0.0)
    assert "warning: 2 of 8 evaluation runs" in capsys.readouterr().out


def test_a_run_beside_an_obstacle_writes_the_collision_rate_and_finite_costs(tmp_path, capsys):
    # a small fast run: whatever plan the optimizer keeps, the row has the rate, its costs are
    # finite unless every run collided, and the summary warns exactly when one did
    overrides, _ = _obstacle_beside_the_start_plan(gap=0.02)
    budget = ["budget.max_rollouts=60", "evaluation.runs=10", "output.figures=false"]
    row = run(compose_cfg([*overrides, *budget], fast=False), tmp_path)
    out = capsys.readouterr().out
    rate = row["collision_rate"]
    assert row["status"] == "ok" and 0 <= rate <= 1
    for col in ("cost_total", "cost_goal", "cost_uncertainty", "cost_control"):
        assert np.isfinite(row[col]) == (rate < 1), col
    assert ("warning: " in out) == (rate > 0)
    table = pd.read_parquet(tmp_path / "result.parquet")
    assert table["collision_rate"].iloc[0] == rate


@pytest.mark.slow
@pytest.mark.parametrize("override, key", [("output.figures=maybe", "output.figures")])
def test_cli_names_a_bad_output_key_exits_1_and_writes_a_failed_row(tmp_path, override, key):
    out = tmp_path / "run"
    proc = _cli([override, "profile=reduced", f"hydra.run.dir={out}"], cwd=tmp_path)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    errors = _error_lines(proc)
    assert len(errors) == 1 and errors[0].startswith(f"error: {key}: expected"), proc.stderr
    row = pd.read_parquet(out / "result.parquet").iloc[0]
    assert row["status"] == "failed" and row["error"].startswith(f"{key}: ")
    assert np.isnan(row["cost_total"]) and not (out / "trajectory.npz").exists()


@pytest.mark.slow
def test_cli_unwritable_run_dir_is_one_error_line(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    proc = _cli(["profile=reduced", f"hydra.run.dir={blocker / 'run'}"], cwd=tmp_path)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    errors = _error_lines(proc)
    assert len(errors) == 1 and errors[0].startswith("error: hydra.run.dir: "), proc.stderr
    assert str(blocker / "run") in errors[0]
    assert "Traceback" not in proc.stderr


@pytest.mark.slow
def test_cli_plugin_yaml_syntax_error_names_file_and_line(tmp_path):
    plugin = tmp_path / "myconf"
    (plugin / "cost").mkdir(parents=True)
    mine = plugin / "cost" / "mine.yaml"
    mine.write_text(
        "_target_: activeslam.planning.costs.TerminalTrace\n"
        "w_trace: [1, 2\n"
        "control_weight: 10.0\n"
        "goal_weight: 1.0\n"
    )
    out = tmp_path / "run"
    proc = _cli(["--config-dir", str(plugin), "cost=mine", f"hydra.run.dir={out}"], cwd=tmp_path)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    errors = _error_lines(proc)
    assert len(errors) == 1, proc.stderr
    assert errors[0].startswith(f"error: {mine}, line 3, column 15: invalid YAML: ")
    assert "line 2" in errors[0]  # where the unclosed list started
    assert "Traceback" not in proc.stderr
    assert not out.exists()  # Hydra fails while composing: no run folder, so no row
