"""The command-line app: ``python -m activeslam`` / ``activeslam`` (Hydra).

One run: build the scenario, estimator, cost and optimizer from the config groups; optimise; score
the best plan by the Monte Carlo evaluation (fixed evaluation seed, identical for every
optimizer); write in the run's output folder:

* ``result.parquet`` -- the result row (:mod:`activeslam.results`);
* ``history.parquet`` -- the optimizer's per-iteration history;
* ``trajectory.npz`` -- the best plan: theta, controls, the noise-free poses and covariance
  record, and one noisy execution (true and estimated poses, 3-sigma record, sightings);
* ``plan.png``, ``errors.png``, ``trace.png`` -- figures in the paper's style.

``run(cfg, out_dir)`` is the plain function tests call; :func:`main` is the thin Hydra entry.
Invalid values raise ``ValueError`` naming the key; the app then prints one line ``error: ...``,
writes a ``status = failed`` row and exits with status 1.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import hydra
import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from activeslam import plotting
from activeslam.evaluation import evaluate_plan
from activeslam.problem import PlanningProblem
from activeslam.results import GROUPS, make_row, write_row
from activeslam.rollout import nominal_poses
from activeslam.scenario import Scenario
from activeslam.validation import check_scalar

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


def _instantiate(cfg: DictConfig, group: str):
    node = cfg.get(group)
    if node is None or "_target_" not in node:
        raise ValueError(f"{group}: expected a config with a _target_ (choose one of "
                         f"conf/{group}/*.yaml or add your own)")
    try:
        return hydra.utils.instantiate(node, _convert_="all")
    except hydra.errors.InstantiationException as exc:
        cause = exc.__cause__
        if isinstance(cause, ValueError):
            raise cause from None
        raise ValueError(f"{group}: could not build {node._target_}: {exc}") from None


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


def build(cfg: DictConfig):
    """Config -> ``(scenario, problem, optimizer, built)``; raises ``ValueError`` on bad values."""
    check_scalar("seed", cfg.seed, integer=True, nonnegative=True)
    scenario = Scenario.from_dict(OmegaConf.to_container(cfg.scenario, resolve=True))
    built = {group: _instantiate(cfg, group) for group in ("estimator", "cost", "optimizer")}
    planning = cfg.get("planning", {})
    problem = PlanningProblem(scenario, built["estimator"], built["cost"],
                              rollout_noise=bool(planning.get("rollout_noise", False)))
    return scenario, problem, built["optimizer"], built


def _progress(name: str):
    def show(row: dict):
        print(f"[{name}] iter {row['iteration']:3d}  gamma {row['gamma']:.6g}  best "
              f"{row['best']:.6g}  std {row['std_norm']:.3g}  rollouts {row['rollouts']}  "
              f"{row['wall_time_s']:.1f}s", flush=True)
    return show


def run(cfg: DictConfig, out_dir: Path | str, verbose: bool = True) -> dict:
    """Optimise, evaluate, write the artifacts in ``out_dir``; returns the result row.

    Raises ``ValueError`` for invalid config values (nothing is written in that case; the Hydra
    entry point writes the failed row).
    """
    out_dir = Path(out_dir)
    scenario, problem, optimizer, built = build(cfg)
    eval_cfg = cfg.evaluation
    runs = check_scalar("evaluation.runs", eval_cfg.runs, integer=True, minimum=1)
    eval_seed = check_scalar("evaluation.seed", eval_cfg.seed, integer=True, nonnegative=True)
    choices = _choices(cfg, built)
    plain_cfg = OmegaConf.to_container(cfg, resolve=True)

    rng = np.random.default_rng(int(cfg.seed))
    t0 = time.perf_counter()
    callback = _progress(choices["optimizer"]) if verbose else None
    budget = cfg.get("budget")  # the shared budget keys: they override the optimizer's own
    budget = OmegaConf.to_container(budget, resolve=True) if budget is not None else None
    result = optimizer.run(problem, rng, budget=budget, callback=callback)
    metrics, batch = evaluate_plan(problem, result.theta, runs, eval_seed)
    metrics.update(plan_cost=result.cost, rollouts=result.rollouts,
                   iterations=result.iterations, wall_time_s=result.wall_time_s,
                   optimizer_status=result.status)
    metrics.update({f"optimizer_{k}": v for k, v in result.info.items()})
    row = make_row(plain_cfg, choices, metrics)

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = _write_artifacts(out_dir, cfg, scenario, problem, result, batch, choices)
    result.history.to_parquet(out_dir / "history.parquet", index=False)
    paths["result"] = write_row(row, out_dir / "result.parquet")
    if verbose:
        _print_summary(row, paths, time.perf_counter() - t0)
    return row


def _write_artifacts(out_dir, cfg, scenario, problem, result, batch, choices) -> dict:
    system = scenario.system
    controls = problem.controls_map.controls(result.theta[None])
    nominal = problem.simulate(result.theta[None], None, record=True).recording
    rec = batch.recording
    is_robot = system.pairs[:, 1] < system.n_robots
    mutual = nominal.visible[0][:, is_robot].any(axis=1)
    times = np.arange(scenario.horizon_steps + 1) * scenario.dt
    np.savez_compressed(
        out_dir / "trajectory.npz", theta=result.theta, controls=controls[0], times=times,
        nominal_poses=nominal.true_poses[0], nominal_pose_var=nominal.pose_var[0],
        nominal_trace=nominal.trace[0], nominal_visible=nominal.visible[0],
        true_poses=rec.true_poses[0], est_poses=rec.est_poses[0], pose_var=rec.pose_var[0],
        trace=rec.trace[0], visible=rec.visible[0], est_landmarks=rec.est_landmarks[0],
        landmarks=scenario.landmarks, targets=scenario.targets, starts=scenario.starts,
        pairs=system.pairs,
        obstacles=np.array([[*o.center, o.radius] for o in scenario.obstacle_list]).reshape(-1, 3),
    )
    paths = {"trajectory": out_dir / "trajectory.npz"}
    out = cfg.get("output", {})
    if out.get("figures", True):
        n_samples = int(out.get("sampled_trajectories", 30))
        samples = None
        if result.population is not None and n_samples > 0:
            pop = result.population[:n_samples]
            samples = nominal_poses(system, scenario.true_initial_state(),
                                    problem.controls_map.controls(pop))
        label = f"{choices['scenario']} | {choices['optimizer']} | {choices['cost']} | " \
                f"{choices['estimator']}"
        paths["plan_figure"] = plotting.plot_plan(out_dir / "plan.png", scenario,
                                                  nominal.true_poses[0], samples, mutual, label)
        paths["errors_figure"] = plotting.plot_errors(
            out_dir / "errors.png", times, rec.true_poses[0], rec.est_poses[0], rec.pose_var[0],
            f"estimation error and 3-sigma bounds (one noisy execution) | {label}")
        paths["trace_figure"] = plotting.plot_trace(out_dir / "trace.png", times,
                                                    nominal.trace[0], f"trace | {label}")
    return paths


def _print_summary(row: dict, paths: dict, elapsed: float):
    keys = ["scenario", "estimator", "cost", "optimizer", "seed", "cost_total", "cost_goal",
            "cost_uncertainty", "final_goal_error", "final_trace", "final_position_rmse", "nees",
            "landmark_sightings", "robot_sightings", "mutual_visibility_fraction",
            "min_obstacle_clearance", "rollouts", "iterations", "wall_time_s",
            "optimizer_status"]
    table = pd.Series({k: row.get(k) for k in keys}, name="value").to_frame()
    print("\nResult (Monte Carlo evaluation of the best plan, "
          f"{row.get('evaluation_runs')} runs):")
    print(table.to_string())
    print(f"\nwrote ({elapsed:.1f}s):")
    for name, path in paths.items():
        print(f"  {name:14s} {Path(path).resolve()}")


def _add_user_config_dirs_to_path():
    """Let a user's ``--config-dir`` hold the Python modules its ``_target_``s name."""
    from hydra.core.hydra_config import HydraConfig

    for source in HydraConfig.get().runtime.config_sources:
        if source.get("schema") == "file" and source.get("provider") in ("command-line",
                                                                          "main", "hydra.searchpath"):
            path = str(Path(source["path"]).resolve())
            if Path(path) != CONF_DIR and path not in sys.path:
                sys.path.insert(0, path)


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    out_dir = Path(HydraConfig.get().runtime.output_dir)
    _add_user_config_dirs_to_path()
    try:
        run(cfg, out_dir)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        try:
            plain = OmegaConf.to_container(cfg, resolve=True)
        except Exception:  # an unresolvable config still gets a failed row
            plain = {}
        choices = {g: str(HydraConfig.get().runtime.choices.get(g)) for g in GROUPS}
        write_row(make_row(plain, choices, error=str(exc)), out_dir / "result.parquet")
        sys.exit(1)
