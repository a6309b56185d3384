"""The command-line app: ``python -m activeslam`` / ``activeslam`` (Hydra).

One run: build the scenario, estimator, cost and optimizer from the config groups; optimise;
score the best plan by the Monte Carlo evaluation (noise from evaluation.seed and seed, identical
for every optimizer at one seed); write in the run's output folder (the files and columns:
``docs/results.md``):

* ``result.parquet`` -- the result row (:mod:`activeslam.reporting.results`);
* ``history.parquet`` -- the optimizer's per-iteration history;
* ``trajectory.npz`` -- the best plan: theta, controls, the noise-free poses and covariance
  record, and one noisy execution (true and estimated poses, 3-sigma record, sightings);
* ``plan.png``, ``errors.png``, ``trace.png`` -- figures in the paper's style;
* ``job.json`` -- the job marker (:mod:`activeslam.experiments.markers`), ``traceback.txt`` when
  it failed.

``run(cfg, out_dir)`` is the plain function tests call; :func:`main` is the command. A job never
lets an exception escape: any exception (a ``ValueError`` naming the key, or anything else) gives a
``status = failed`` row with ``error_type`` and a one-line ``error``, and the traceback goes to
``traceback.txt``. A single run then prints one ``error: ...`` line and exits 1; in a multirun
every job runs, the sweep's table is written at the end, one line is printed per job that did
not end ``ok``, and the command exits 1 if there was one. Ctrl-C (while planning, or during a
closed loop's replan) leaves a ``status = interrupted`` row, the best initial plan so far
(``interrupted_plan.npz``) and the history, then stops the job and the multirun (exit 130).
"""

from __future__ import annotations

import dataclasses
import functools
import subprocess
import sys
import time
import traceback
from pathlib import Path
from typing import Any, cast

import hydra
import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from activeslam import __version__
from activeslam.core.params import Boolean, Constraint, Integer, Real, validate_params
from activeslam.experiments import markers, sweep
from activeslam.experiments.registry import CONF_DIR, instantiate_option
from activeslam.model.scenario import Scenario
from activeslam.optimizers.runner import minimize
from activeslam.planning.closed_loop import (
    Execution,
    ExecutionInterrupted,
    Replanner,
    execute,
)
from activeslam.planning.evaluation import evaluate_plan, evaluation_metrics, evaluation_seed
from activeslam.planning.problem import PlanningProblem
from activeslam.reporting.results import GROUPS, make_row, write_row
from activeslam.rollout.simulate import nominal_poses

#: largest seed: the result tables store seeds as int64
SEED_MAX = 2**63 - 1


def _instantiate(cfg: DictConfig, group: str):
    node = cfg.get(group)
    if node is None or "_target_" not in node:
        raise ValueError(
            f"{group}: expected a config with a _target_ (choose one of "
            f"conf/{group}/*.yaml or add your own)"
        )
    return instantiate_option(group, node)


def _choices(cfg: DictConfig, built: dict) -> dict:
    """Option names of the four groups: Hydra's choices when running under Hydra."""
    try:
        from hydra.core.hydra_config import HydraConfig

        choices = dict(HydraConfig.get().runtime.choices)
    except ValueError:
        choices = {}
    out = {}
    for group in GROUPS:
        if choices.get(group):
            out[group] = choices[group]
        elif group == "scenario":
            out[group] = cfg.scenario.get("name", "scenario")
        else:
            obj = built.get(group)
            out[group] = getattr(obj, "name", type(obj).__name__) if obj is not None else None
    return out


#: the app's own config keys and their constraints (the groups' classes declare theirs, and
#: :func:`~activeslam.experiments.registry.instantiate_option` prefixes the group to their names)
APP_CONSTRAINTS: dict[str, list[Constraint]] = {
    "seed": [Integer(0, SEED_MAX)],
    "planning.rollout_noise": [Boolean()],
    "planning.obstacles": [Boolean()],
    "evaluation.runs": [Integer(1)],
    "evaluation.seed": [Integer(0)],
    "evaluation.wheel_noise_scale": [Real(0, closed="neither")],
    "output.figures": [Boolean()],
    "output.sampled_trajectories": [Integer(0)],
    "resume": [Boolean()],
    "threads": [Integer(1), None],
}
_ABSENT = object()


def check_keys(cfg: DictConfig, *keys: str) -> dict[str, Any]:
    """The values of the app's config ``keys`` (dotted) that ``cfg`` sets, checked against
    :data:`APP_CONSTRAINTS`; :class:`~activeslam.core.params.ParameterError` naming the key.
    """
    values = {key: OmegaConf.select(cfg, key, default=_ABSENT) for key in keys}
    present = {key: value for key, value in values.items() if value is not _ABSENT}
    return validate_params({key: APP_CONSTRAINTS[key] for key in keys}, present)


def build(cfg: DictConfig) -> tuple[Scenario, PlanningProblem, Any, dict[str, Any]]:
    """Config -> ``(scenario, problem, optimizer, built)``; raises ``ValueError`` on bad values.

    ``problem`` is the planner's: on the scenario without its obstacles when
    ``planning.obstacles`` is false (:func:`judge` gives the one the executions are scored by).
    """
    checked = check_keys(cfg, "seed", "planning.rollout_noise", "planning.obstacles")
    scenario = Scenario.from_dict(
        cast(dict[str, Any], OmegaConf.to_container(cfg.scenario, resolve=True))
    )
    built = {group: _instantiate(cfg, group) for group in ("estimator", "cost", "optimizer")}
    rollout_noise = checked.get("planning.rollout_noise", False)
    planned = scenario if checked.get("planning.obstacles", True) else scenario.without_obstacles()
    problem = PlanningProblem(
        planned,
        built["estimator"],
        built["cost"],
        rollout_noise=rollout_noise,
        backend=cfg.get("backend", PlanningProblem.backend),
        device=cfg.get("device", PlanningProblem.device),
    )
    return scenario, problem, built["optimizer"], built


def judge(problem: PlanningProblem, scenario: Scenario) -> PlanningProblem:
    """The problem the executions are scored by: ``problem`` on the full ``scenario`` (the
    planner's own unless ``planning.obstacles`` is false).
    """
    return (
        problem if problem.scenario is scenario else dataclasses.replace(problem, scenario=scenario)
    )


def _progress(name: str):
    def show(row: dict):
        # the common history columns only (activeslam.optimizers.base.HISTORY_COLUMNS): the
        # others differ
        print(
            f"[{name}] iter {row['iteration']:3d}  best {row['best']:.6g}  rollouts "
            f"{row['rollouts']}  {row['wall_time_s']:.1f}s",
            flush=True,
        )

    return show


def run(
    cfg: DictConfig, out_dir: Path | str, verbose: bool = True, identity: dict | None = None
) -> dict:
    """Optimise, evaluate, write the artifacts in ``out_dir``; returns the result row.

    Raises ``ValueError`` for invalid config values (nothing is written in that case; the Hydra
    entry point writes the failed row). ``identity``: the row's job columns
    (:data:`activeslam.reporting.results.IDENTITY_COLUMNS`), filled by the app.
    """
    out_dir = Path(out_dir)
    # the app's own keys first: a bad one fails before any compute is spent
    checked = check_keys(
        cfg,
        "evaluation.runs",
        "evaluation.seed",
        "evaluation.wheel_noise_scale",
        "output.figures",
        "output.sampled_trajectories",
    )
    execution = Execution.from_config(
        cast(dict[str, Any] | None, OmegaConf.to_container(cfg.execution, resolve=True))
        if cfg.get("execution") is not None
        else None
    )
    scenario, problem, optimizer, built = build(cfg)
    replan_steps = execution.replan_steps(scenario)  # a bad replan_every_s fails before compute
    if execution.closed and problem.scenario is not scenario:
        raise ValueError(
            "planning.obstacles: false is a control of the open loop (the replans would plan "
            "without the obstacles the executions meet); use execution=open_loop"
        )
    runs, eval_seed = checked["evaluation.runs"], checked["evaluation.seed"]
    noise_scale = float(checked.get("evaluation.wheel_noise_scale", 1.0))
    choices = _choices(cfg, built)
    plain_cfg = cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=True))

    rng = np.random.default_rng(int(cfg.seed))
    t0 = time.perf_counter()
    callback = _progress(choices["optimizer"]) if verbose else None
    shared = cfg.get("budget")  # the shared budget keys: they override the optimizer's own
    budget = (
        None
        if shared is None
        else cast(dict[str, Any], OmegaConf.to_container(shared, resolve=True))
    )
    result = minimize(optimizer, problem, rng, budget=budget, callback=callback)
    if result.status == "interrupted":  # Ctrl-C: keep the best plan so far, then stop the job
        _write_interrupted(
            out_dir, plain_cfg, choices, identity, result, "interrupted (Ctrl-C) while planning"
        )
        raise KeyboardInterrupt
    noise_seed = evaluation_seed(eval_seed, int(cfg.seed))
    if execution.closed:
        assert execution.replan_rollouts is not None  # Execution checks it in closed loop
        replanner = Replanner(problem, _replan_planner(cfg), execution.replan_rollouts)
        try:
            loop = execute(
                problem,
                result.theta,
                runs,
                noise_seed,
                replanner,
                replan_steps,
                int(cfg.seed),
                noise_scale,
            )
        except ExecutionInterrupted as stop:  # Ctrl-C in a replan: the same, with the replans
            _write_interrupted(
                out_dir,
                plain_cfg,
                choices,
                identity,
                result,
                f"interrupted (Ctrl-C) while executing, at t = {stop.step * scenario.dt:g} s "
                f"after {stop.replans} replans",
                replans=stop.replans,
                replan_rollouts=stop.rollouts,
                replan_s=stop.seconds,
            )
            raise KeyboardInterrupt from stop
        batch = loop.batch
        metrics = evaluation_metrics(problem, batch)
        closed_loop_run = loop
        replans, replan_rollouts, replan_s = loop.replans, loop.rollouts, loop.seconds
    else:
        metrics, batch = evaluate_plan(
            judge(problem, scenario), result.theta, runs, noise_seed, noise_scale
        )
        replans, replan_rollouts, replan_s = 0, 0, 0.0
        closed_loop_run = None
    row_metrics: dict[str, Any] = dict(metrics)
    row_metrics.update(_compute_columns(result, replans, replan_rollouts, replan_s))
    row = make_row(plain_cfg, choices, row_metrics, identity=identity)

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = _write_artifacts(out_dir, cfg, scenario, problem, result, batch, choices)
    if closed_loop_run is not None and cfg.get("output", {}).get("figures", True):
        paths |= _closed_loop_figures(
            out_dir, problem, result.theta, closed_loop_run, runs, noise_seed, choices, noise_scale
        )
    result.history.to_parquet(out_dir / "history.parquet", index=False)
    paths["history"] = out_dir / "history.parquet"
    paths["result"] = write_row(row, out_dir / "result.parquet")
    if verbose:
        _print_summary(row, paths, time.perf_counter() - t0)
    return row


def _compute_columns(result, replans: int, replan_rollouts: int, replan_s: float) -> dict:
    """The row's planner columns: the initial plan's compute, then the replans'."""
    out: dict[str, Any] = {
        "replans": replans,
        "rollouts_total": result.rollouts + replan_rollouts,
        "compute_s": result.wall_time_s + replan_s,
        "plan_cost": result.cost,
        "rollouts": result.rollouts,
        "iterations": result.iterations,
        "wall_time_s": result.wall_time_s,
        "optimizer_status": result.status,
    }
    out.update({f"optimizer_{k}": v for k, v in result.info.items()})
    return out


def _write_interrupted(
    out_dir: Path,
    plain_cfg: dict,
    choices: dict,
    identity: dict | None,
    result,
    why: str,
    replans: int = 0,
    replan_rollouts: int = 0,
    replan_s: float = 0.0,
) -> None:
    """After Ctrl-C: the optimizer's history, the initial plan (``interrupted_plan.npz``) and a
    ``status = interrupted`` row (the planner's columns so far; the evaluation's NaN).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    result.history.to_parquet(out_dir / "history.parquet", index=False)
    np.savez_compressed(
        out_dir / "interrupted_plan.npz",
        theta=result.theta,
        plan_cost=result.cost,
        rollouts=result.rollouts,
    )
    row = make_row(
        plain_cfg,
        choices,
        _compute_columns(result, replans, replan_rollouts, replan_s),
        identity=identity,
    )
    row.update(status="interrupted", error_type="KeyboardInterrupt", error=why)
    write_row(row, out_dir / "result.parquet")


def _replan_planner(cfg: DictConfig):
    """One replan: a fresh optimizer of the run's config, through the one runner, on
    ``max_rollouts`` (the optimizer's own limits still apply); Ctrl-C stops the run.
    """

    def plan(problem: PlanningProblem, rng: np.random.Generator, max_rollouts: int):
        optimizer = _instantiate(cfg, "optimizer")
        result = minimize(optimizer, problem, rng, budget={"max_rollouts": max_rollouts})
        if result.status == "interrupted":
            raise KeyboardInterrupt
        return result.theta, result.rollouts

    return plan


def _write_artifacts(out_dir, cfg, scenario, problem, result, batch, choices) -> dict:
    system = scenario.system
    controls = problem.controls_map.controls(result.theta[None])
    nominal = problem.simulate(result.theta[None], None, record=True).recording
    rec = batch.recording
    is_robot = system.pairs[:, 1] < system.n_robots
    mutual = nominal.visible[0][:, is_robot].any(axis=1)
    times = np.arange(scenario.horizon_steps + 1) * scenario.dt
    np.savez_compressed(
        out_dir / "trajectory.npz",
        theta=result.theta,
        controls=controls[0],
        times=times,
        nominal_poses=nominal.true_poses[0],
        nominal_pose_var=nominal.pose_var[0],
        nominal_trace=nominal.trace[0],
        nominal_visible=nominal.visible[0],
        true_poses=rec.true_poses[0],
        est_poses=rec.est_poses[0],
        pose_var=rec.pose_var[0],
        trace=rec.trace[0],
        visible=rec.visible[0],
        est_landmarks=rec.est_landmarks[0],
        landmarks=scenario.landmarks,
        targets=scenario.targets,
        starts=scenario.starts,
        pairs=system.pairs,
        obstacles=np.array([[*o.center, o.radius] for o in scenario.obstacle_list]).reshape(-1, 3),
    )
    paths = {"trajectory": out_dir / "trajectory.npz"}
    out = cfg.get("output", {})
    if out.get("figures", True):
        from activeslam.reporting import plotting  # matplotlib is imported only by a run that draws

        n_samples = int(out.get("sampled_trajectories", 30))
        samples = None
        if result.population is not None and n_samples > 0:
            pop = result.population[:n_samples]
            samples = nominal_poses(
                system, scenario.true_initial_state(), problem.controls_map.controls(pop)
            )
        label = (
            f"{choices['scenario']} | {choices['optimizer']} | {choices['cost']} | "
            f"{choices['estimator']}"
        )
        paths["plan_figure"] = plotting.plot_plan(
            out_dir / "plan.png", scenario, nominal.true_poses[0], samples, mutual, label
        )
        paths["errors_figure"] = plotting.plot_errors(
            out_dir / "errors.png",
            times,
            rec.true_poses[0],
            rec.est_poses[0],
            rec.pose_var[0],
            f"estimation error and 3-sigma bounds (one noisy execution) | {label}",
        )
        paths["trace_figure"] = plotting.plot_trace(
            out_dir / "trace.png", times, nominal.trace[0], f"trace | {label}"
        )
    return paths


def _closed_loop_figures(
    out_dir, problem, theta, loop, runs, noise_seed, choices, noise_scale=1.0
) -> dict:
    """``replans.png`` (the first execution: its path, its plans, its beliefs at the replans)
    and ``over_time.png`` (goal distance and trace over time, this closed loop against the open
    loop of the same initial plan on the same noise, ``evaluation.wheel_noise_scale`` included).
    """
    from activeslam.reporting import plotting

    scenario, rec = problem.scenario, loop.batch.recording
    x0 = scenario.true_initial_state()
    planned, beliefs = [], []
    for plan in loop.plans[0]:  # each from where it was made: the start, then the belief mean
        start = x0 if plan.first_step == 0 else rec.est_poses[0, plan.first_step].reshape(-1)
        controls = plan.controls()[None, : scenario.horizon_steps - plan.first_step]
        planned.append(nominal_poses(scenario.system, start, controls)[0])
        if plan.first_step > 0:
            step = plan.first_step
            beliefs.append((rec.est_poses[0, step], rec.pose_var[0, step]))
    label = f"{choices['scenario']} | {choices['optimizer']} | closed loop"
    paths = {
        "replans_figure": plotting.plot_replans(
            out_dir / "replans.png",
            scenario,
            rec.true_poses[0],
            planned,
            beliefs,
            f"one execution, {len(planned) - 1} replans | {label}",
        )
    }
    _, opened = evaluate_plan(problem, theta, runs, noise_seed, noise_scale)
    times = np.arange(scenario.horizon_steps + 1) * scenario.dt

    def series(batch):
        poses = batch.recording.true_poses[..., :2]  # (M, N+1, R, 2)
        goal = np.linalg.norm(poses - scenario.targets[None, None], axis=-1).mean(axis=-1)
        return goal, batch.recording.trace

    paths["over_time_figure"] = plotting.plot_over_time(
        out_dir / "over_time.png",
        times,
        {"open loop": series(opened), "closed loop": series(loop.batch)},
        f"mean over {runs} executions (band: 10-90%) | {label}",
    )
    return paths


def collision_warning(row: dict) -> str | None:
    """``warning: ...`` when some evaluation runs of ``row`` entered a safety circle, else
    ``None`` (the row keeps the rate; its cost columns are over the collision-free runs).
    """
    rate, runs = row.get("collision_rate"), row.get("evaluation_runs")
    if rate is None or not np.isfinite(rate) or rate <= 0:
        return None
    hit = int(round(rate * runs)) if runs else None
    count = f"{hit} of {runs}" if hit is not None else f"{rate:.1%} of the"
    what = (
        "the cost columns are means over the collision-free runs"
        if rate < 1
        else "no run was collision-free: the cost columns are NaN"
    )
    return (
        f"warning: {count} evaluation runs entered an obstacle's safety circle "
        f"(collision_rate = {rate:.3g}); {what}"
    )


def _print_summary(row: dict, paths: dict, elapsed: float):
    keys = [
        "scenario",
        "estimator",
        "cost",
        "optimizer",
        "seed",
        "plan_cost",
        "cost_total",
        "cost_goal",
        "cost_uncertainty",
        "final_goal_error",
        "final_trace",
        "final_position_rmse",
        "ate",
        "nees",
        "landmark_sightings",
        "robot_sightings",
        "mutual_visibility_fraction",
        "min_obstacle_clearance",
        "collision_rate",
        "rollouts",
        "iterations",
        "wall_time_s",
        "optimizer_status",
        "replans",
        "rollouts_total",
        "compute_s",
    ]
    table = pd.Series({k: row.get(k) for k in keys}, name="value").to_frame()
    print(f"\nResult (Monte Carlo evaluation of the best plan, {row.get('evaluation_runs')} runs):")
    print(table.to_string())
    print(
        "  plan_cost: the best plan's cost as the optimizer saw it (the 'best' of the progress "
        "lines; noise-free belief rollout unless planning.rollout_noise)\n"
        "  cost_total: the mean cost of the same plan over the Monte Carlo evaluation's noisy "
        "executions (the number to compare across runs), the collision-free ones only"
    )
    warning = collision_warning(row)
    if warning:
        print(f"\n{warning}", flush=True)
    print(f"\nwrote ({elapsed:.1f}s):")
    for name, path in paths.items():
        print(f"  {name:14s} {Path(path).resolve()}")


def _add_user_config_dirs_to_path():
    """Let a user's ``--config-dir`` hold the Python modules its ``_target_``s name."""
    from hydra.core.hydra_config import HydraConfig

    # typed as ConfigSourceInfo records; at run time each is a DictConfig node
    sources: Any = HydraConfig.get().runtime.config_sources
    for source in sources:
        if source.get("schema") == "file" and source.get("provider") in (
            "command-line",
            "main",
            "hydra.searchpath",
        ):
            path = str(Path(source["path"]).resolve())
            if Path(path) != CONF_DIR and path not in sys.path:
                sys.path.insert(0, path)


@functools.lru_cache(maxsize=1)
def git_commit() -> str:
    """The checkout's commit (``+dirty`` when modified), or "" outside a git checkout."""
    repo = CONF_DIR.parent
    if not (repo / ".git").exists():
        return ""
    try:
        commit = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""
    return f"{commit}+dirty" if commit and dirty else commit


def _identity(hc, out_dir: Path, config_hash: str) -> dict:
    from hydra.types import RunMode

    multirun = hc.mode == RunMode.MULTIRUN
    job = (
        str(out_dir.relative_to(Path(hc.sweep.dir).resolve()))
        if multirun and out_dir.is_relative_to(Path(hc.sweep.dir).resolve())
        else out_dir.name
    )
    choices = hc.runtime.choices
    experiment = choices.get("experiment") or choices.get("study") or ""
    return {
        "experiment": str(experiment),
        "job": job,
        "overrides": " ".join(hc.overrides.task),
        "run_dir": str(out_dir),
        "started_at": markers.now_iso(),
        "config_hash": config_hash,
        "activeslam_version": __version__,
        "git_commit": git_commit(),
    }


class Refused(ValueError):
    """The job's folder holds another job's finished result: nothing may be written there."""


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    if isinstance(exc, ValueError):
        return text or "ValueError"
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _guard_folder(out_dir: Path, config_hash: str, resume: bool) -> str | None:
    """Decide what may happen in ``out_dir``: ``"skip"``, ``None`` (run), or raise Refused."""
    marker = markers.read_marker(out_dir)
    has_result = (out_dir / "result.parquet").exists()
    if marker is None and not has_result:
        return None
    stored = (marker or {}).get("config_hash")
    status = (marker or {}).get("status")
    if stored != config_hash and (has_result or status in markers.FINAL_STATES):
        raise Refused(
            f"{out_dir} already holds a finished job with a different config "
            f"(config hash {stored} here, {config_hash} now); choose another "
            f"hydra.sweep.dir / hydra.run.dir"
        )
    if status == "ok" and has_result:
        if resume:
            return "skip"
        raise Refused(
            f"resume: {out_dir} already holds this job's ok result; pass resume=true "
            f"to skip finished jobs, or choose another hydra.sweep.dir / hydra.run.dir"
        )
    return None


def _job(cfg: DictConfig):
    """One job (a single run, or one job of a multirun); never raises except on Ctrl-C."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    hc = HydraConfig.get()
    out_dir = Path(hc.runtime.output_dir).resolve()
    multirun = hc.mode == RunMode.MULTIRUN
    try:
        plain = cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=True))
    except Exception:  # noqa: BLE001 -- an unresolvable config still gets a failed row
        plain = {}
    config_hash = sweep.config_hash(plain) if plain else ""
    identity = _identity(hc, out_dir, config_hash)
    choices = {g: str(hc.runtime.choices.get(g)) for g in GROUPS}
    try:
        checked = check_keys(cfg, "resume", "threads")
        resume = checked.get("resume", False)
        threads = checked.get("threads")
        if threads is not None or multirun:
            sweep.pin_threads(1 if threads is None else threads)
        if _guard_folder(out_dir, config_hash, resume) == "skip":
            print(f"[{identity['job']}] skipped: finished ok before (resume=true)", flush=True)
            return "skipped"
    except (Refused, ValueError) as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr, flush=True)
        if multirun:
            with open(sweep.conflicts_path(Path(hc.sweep.dir)), "a") as log:
                log.write(f"job {identity['job']}: {_one_line(exc)}\n")
            return "refused"
        sys.exit(1)

    for stale in ("result.parquet", markers.TRACEBACK):
        (out_dir / stale).unlink(missing_ok=True)
    marker = {
        "status": "running",
        "config_hash": config_hash,
        "overrides": identity["overrides"],
        "started_at": identity["started_at"],
    }
    markers.write_marker(out_dir, **marker)
    _add_user_config_dirs_to_path()
    try:
        run(cfg, out_dir, identity=identity)
    except KeyboardInterrupt:
        if not (out_dir / "result.parquet").exists():  # Ctrl-C before the planner began
            row = make_row(
                plain,
                choices,
                error="interrupted (Ctrl-C) before planning began",
                error_type="KeyboardInterrupt",
                identity=identity,
            )
            row["status"] = "interrupted"
            write_row(row, out_dir / "result.parquet")
        markers.write_marker(
            out_dir, **{**marker, "status": "interrupted", "finished_at": markers.now_iso()}
        )
        raise
    except Exception as exc:  # noqa: BLE001 -- any failure of a job is that job's failed row
        message = _one_line(exc)
        (out_dir / markers.TRACEBACK).write_text(traceback.format_exc())
        write_row(
            make_row(
                plain, choices, error=message, error_type=type(exc).__name__, identity=identity
            ),
            out_dir / "result.parquet",
        )
        markers.write_marker(
            out_dir, **{**marker, "status": "failed", "finished_at": markers.now_iso()}
        )
        where = f" (traceback: {out_dir / markers.TRACEBACK})"
        if multirun:
            print(f"[{identity['job']}] failed: {message}{where}", file=sys.stderr, flush=True)
            return "failed"
        print(f"error: {message}{where}", file=sys.stderr, flush=True)
        sys.exit(1)
    markers.write_marker(out_dir, **{**marker, "status": "ok", "finished_at": markers.now_iso()})
    return "ok"


_hydra_main = hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")(_job)


def _yaml_error_line(exc: BaseException | None) -> str | None:
    """``<file>, line L, column C: invalid YAML: ...`` for a YAML syntax error anywhere in
    ``exc``'s chain (a plug-in folder's config that does not parse), else ``None``.
    """
    import yaml

    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, yaml.MarkedYAMLError) and exc.problem_mark is not None:
            mark = exc.problem_mark
            text = f"{mark.name}, line {mark.line + 1}, column {mark.column + 1}: invalid YAML"
            if exc.problem:
                text += f": {exc.problem}"
            if exc.context:
                text += f" ({exc.context}"
                if exc.context_mark is not None:
                    ctx = exc.context_mark
                    text += f" started at line {ctx.line + 1}, column {ctx.column + 1}"
                text += ")"
            return " ".join(text.split())
        exc = exc.__cause__ or exc.__context__
    return None


def _output_dir_error_line(exc: BaseException) -> str | None:
    """``hydra.run.dir: cannot create ...`` (``hydra.sweep.dir`` in a multirun) when Hydra
    could not make or write the output folder, else ``None``.

    Hydra has reset its config by the time the error arrives here, so the folder is read from
    the frame that was making it: ``hydra.core.utils.run_job`` (a job's folder, ``output_dir``)
    or a sweeper's ``sweep`` / launcher's ``launch`` (the sweep folder, ``sweep_dir``); the error
    counts only when the path that failed is that folder, inside it or one of its parents.
    """
    from hydra.types import RunMode

    if not isinstance(exc, OSError) or not exc.filename:
        return None
    key = folder = None
    tb = exc.__traceback__
    while tb is not None and folder is None:
        frame, tb = tb.tb_frame, tb.tb_next
        module, name = frame.f_globals.get("__name__", ""), frame.f_code.co_name
        if module == "hydra.core.utils" and name == "run_job":
            folder, config = frame.f_locals.get("output_dir"), frame.f_locals.get("config")
            mode = OmegaConf.select(config, "hydra.mode") if config is not None else None
            key = "hydra.sweep.dir" if mode == RunMode.MULTIRUN else "hydra.run.dir"
        elif ("sweeper" in module and name == "sweep") or (
            "launcher" in module and name == "launch"
        ):
            folder, key = frame.f_locals.get("sweep_dir"), "hydra.sweep.dir"
    if folder is None or key is None:
        return None
    folder, failed = Path(str(folder)).absolute(), Path(str(exc.filename)).absolute()
    if not (folder.is_relative_to(failed) or failed.is_relative_to(folder)):
        return None
    reason = exc.strerror or type(exc).__name__
    return f"{key}: cannot create or write the output folder {folder} ({reason}: {failed})"


def _run_hydra() -> None:
    """Hydra's run, with the errors it meets before any job (a YAML that does not parse, an
    output folder it cannot make) as one ``error:`` line and exit 1; Hydra reports the others
    itself, as it always does (all of them in full with ``HYDRA_FULL_ERROR=1``).
    """
    import os

    full = os.environ.get("HYDRA_FULL_ERROR")
    os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra raises instead of printing a traceback
    try:
        _hydra_main()
    except Exception as exc:  # noqa: BLE001 -- reported here, or re-raised to Hydra's report
        line = _yaml_error_line(exc) or _output_dir_error_line(exc)
        if line is None or full == "1":
            if full is None:
                del os.environ["HYDRA_FULL_ERROR"]
            from hydra._internal.utils import run_and_report

            error = exc

            def _raise() -> None:
                raise error

            run_and_report(_raise)  # prints Hydra's short report and exits 1
            raise
        print(f"error: {line}", file=sys.stderr, flush=True)
        sys.exit(1)
    finally:
        if full is None:
            os.environ.pop("HYDRA_FULL_ERROR", None)
        else:
            os.environ["HYDRA_FULL_ERROR"] = full


def main() -> None:
    """The command: Hydra runs the job(s); a multirun then exits 1 if any job was not ok."""
    sweep.SweepState.sweep_dir = None
    sweep.SweepState.exit_code = 0
    try:
        _run_hydra()
    except KeyboardInterrupt:
        if sweep.SweepState.sweep_dir is not None and sweep.SweepState.sweep_dir.is_dir():
            sweep.finish_sweep(sweep.SweepState.sweep_dir, interrupted=True)
        print(
            "interrupted: rerun the same command with resume=true to run what is missing",
            file=sys.stderr,
        )
        sys.exit(130)
    if sweep.SweepState.exit_code:
        sys.exit(sweep.SweepState.exit_code)
