"""Collect the study's sweeps, evaluate the claims, draw the figures, write ``REPORT.md``.

Layout of a study folder (``run.py`` writes it)::

    OUT/<experiment>/<preset>[/<variant>]/sweep.json   # what the sweep ran (seeds, overrides)
    OUT/<experiment>/<preset>[/<variant>]/<job>/       # Hydra's job folders: result.parquet,
                                                       #   trajectory.npz, history.parquet
    OUT/REPORT.md, OUT/claims.csv, OUT/comparisons.csv, OUT/results.csv, OUT/figures/*.png

A sweep's rows come from its ``results.parquet`` when ``python -m activeslam.collect`` wrote one,
else from the job folders' ``result.parquet``. A seed the sweep asked for that left no row is a
``status = missing`` row, so a gap is never read as a result.
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from activeslam.reporting import compare as cmp
from activeslam.reporting import plotting
from activeslam.reporting.results import GROUPS, METRIC_COLUMNS
from studies.paper import claims as C
from studies.paper.experiments import EXPERIMENTS

STUDY_COLUMNS = (
    "study_experiment",
    "preset",
    "variant",
    "budget",
    "budget_factor",
    "seed",
    "status",
    "error",
    "run_dir",
)
KEEP = (
    STUDY_COLUMNS
    + GROUPS
    + METRIC_COLUMNS
    + (
        "cfg.scenario.sensing_range",
        "cfg.scenario.dt",
        "cfg.scenario.horizon_steps",
        "cfg.scenario.duration_s",
        "cfg.scenario.wheel_noise_density",
        "optimizer_discarded",
    )
)
PAPER_DT = 0.05  # s, the paper's time step (Sec. VI)


def _sweep_rows(sweep_dir: Path) -> pd.DataFrame:
    table = sweep_dir / "results.parquet"
    if table.exists():
        df = pd.read_parquet(table)
        if "run_dir" not in df:
            df["run_dir"] = ""
        df["run_dir"] = [str(_resolve(sweep_dir, d)) for d in df["run_dir"].fillna("")]
        return df
    frames = []
    for path in sorted(sweep_dir.rglob("result.parquet")):
        row = pd.read_parquet(path)
        row["run_dir"] = str(path.parent)
        frames.append(row)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def _resolve(sweep_dir: Path, run_dir: str) -> Path:
    """A job's folder: ``run_dir`` as recorded, else (a study folder moved or copied since) the
    folder of that name inside ``sweep_dir``.
    """
    p = Path(run_dir)
    if not run_dir or p.exists():
        return p
    moved = sweep_dir / (p.name if p.is_absolute() else p)
    return moved if moved.exists() else p


def _log_error(sweep_dir: Path) -> str:
    """Why a sweep's job left no row, as far as its ``sweep.log`` tells (the last error line)."""
    log = sweep_dir / "sweep.log"
    lines = log.read_text(errors="replace").splitlines() if log.exists() else []
    for line in reversed(lines):
        text = line.strip()
        hint = text.startswith("error:") or any(
            w in text for w in ("Error", "Exception", "not in struct")
        )
        if hint and not text.startswith("Set the environment variable"):
            return f"the job left no row; sweep.log: {text[:200]}"
    return "the job left no row"


def load_results(out: Path) -> pd.DataFrame:
    """One row per (sweep, seed) over every ``sweep.json`` under ``out``."""
    frames = []
    for spec_path in sorted(Path(out).rglob("sweep.json")):
        spec = json.loads(spec_path.read_text())
        df = _sweep_rows(spec_path.parent)
        if not df.empty and "seed" in df:
            df = df[df["seed"].notna()].copy()
            df["seed"] = df["seed"].astype(int)
            df = df.drop_duplicates("seed", keep="last")
        present = set(df["seed"]) if not df.empty and "seed" in df else set()
        missing = [s for s in spec["seeds"] if s not in present]
        if missing:
            df = pd.concat(
                [
                    df,
                    pd.DataFrame(
                        {
                            "seed": missing,
                            "status": "missing",
                            "error": _log_error(spec_path.parent),
                        }
                    ),
                ],
                ignore_index=True,
            )
        df["study_experiment"] = spec["experiment"]
        df["preset"] = spec["preset"]
        df["variant"] = spec["variant"]
        df["budget"] = spec.get("budget")
        df["budget_factor"] = spec.get("budget_factor")
        df["sweep_dir"] = str(spec_path.parent)
        frames.append(df[[c for c in (*KEEP, "sweep_dir") if c in df]])
    if not frames:
        return pd.DataFrame(columns=[*KEEP, "sweep_dir"])
    out_df = pd.concat(frames, ignore_index=True)
    out_df["status"] = out_df["status"].fillna("missing")
    return out_df


def load_artifact(run_dir) -> dict | None:
    path = Path(str(run_dir)) / "trajectory.npz"
    if not run_dir or not path.exists():
        return None
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def artifacts_of(df: pd.DataFrame, preset: str, variant: str = "") -> dict:
    rows = C.ok_rows(C.select(df, preset, variant))
    out = {}
    for seed, run_dir in zip(rows["seed"].astype(int), rows["run_dir"], strict=True):
        art = load_artifact(run_dir)
        if art is not None:
            out[seed] = art
    return out


def _job_problem(run_dir):
    """The job's planning problem and config, rebuilt from its ``.hydra/config.yaml``, or
    ``None`` when the folder has none (built once per job and config file: the drift and the
    Monte Carlo claims both read it).
    """
    config = Path(str(run_dir)) / ".hydra" / "config.yaml"
    if not config.is_file():
        return None
    return _built(str(config), config.stat().st_mtime_ns)


@functools.cache
def _built(config: str, _mtime_ns: int):
    from omegaconf import OmegaConf

    from activeslam.experiments.app import build

    cfg = OmegaConf.load(config)
    return build(cfg)[1], cfg  # type: ignore[arg-type]


def drift_of(df: pd.DataFrame, preset: str, variant: str = "") -> dict:
    """seed -> the goal error's parts (:func:`studies.paper.claims.goal_error_explained`): the
    noise-free plan's, the drift covariance predicted along it (the job's estimator predicting
    from the true start with no measurement, ``P_0 = 0``), and the row's measured one.
    """
    from activeslam.core.types import Belief

    rows = C.ok_rows(C.select(df, preset, variant))
    out = {}
    for seed, run_dir, measured in zip(
        rows["seed"].astype(int), rows["run_dir"], rows["final_goal_error"], strict=True
    ):
        art, built = load_artifact(run_dir), _job_problem(run_dir)
        if art is None or built is None or not np.isfinite(measured):
            continue
        problem, _ = built
        sc = problem.scenario
        x0 = sc.true_initial_state()
        belief = Belief(x0[None], np.zeros((1, x0.size, x0.size)))
        controls = problem.controls_map.controls(np.asarray(art["theta"], float)[None])
        for k in range(controls.shape[1]):
            belief = problem.estimator.predict(belief, sc.system, controls[:, k])
        R = sc.n_robots
        cov = np.stack([belief.cov[0][3 * r : 3 * r + 2, 3 * r : 3 * r + 2] for r in range(R)])
        offset = art["nominal_poses"][-1, :, :2] - art["targets"]
        out[seed] = {
            "plan": float(np.linalg.norm(offset, axis=1).mean()),
            "noise": C.drift_distance(np.zeros_like(offset), cov),
            "predicted": C.drift_distance(offset, cov),
            "measured": float(measured),
        }
    return out


def monte_carlo_of(df: pd.DataFrame, preset: str, variant: str = "") -> dict:
    """seed -> the Monte Carlo executions of the seed's plan (``visible``, ``pose_var``,
    ``pairs``), rerun from the job folder: its config (``.hydra/config.yaml``), its plan
    (``trajectory.npz``) and the app's evaluation noise, so they are the executions the row's
    metrics came from.
    """
    from activeslam.planning.evaluation import evaluate_plan, evaluation_seed

    rows = C.ok_rows(C.select(df, preset, variant))
    out = {}
    for seed, run_dir in zip(rows["seed"].astype(int), rows["run_dir"], strict=True):
        art, built = load_artifact(run_dir), _job_problem(run_dir)
        if art is None or built is None:
            continue
        problem, cfg = built
        noise = evaluation_seed(int(cfg.evaluation.seed), int(cfg.seed))
        scale = float(cfg.evaluation.get("wheel_noise_scale", 1.0))
        _, batch = evaluate_plan(problem, art["theta"], int(cfg.evaluation.runs), noise, scale)
        rec = batch.recording
        out[seed] = {
            "visible": rec.visible,
            "pose_var": rec.pose_var,
            "true_poses": rec.true_poses,
            "est_poses": rec.est_poses,
            "pose_cov": getattr(rec, "pose_cov", None),
            "pairs": art["pairs"],
            "sensing_range": float(problem.scenario.sensing_range),
        }
    return out


def gain_parts(problem, theta) -> dict:
    """The noise-free rollout of plan ``theta (m,)`` under ``problem``'s estimator, step by step
    (``trace(Sigma_T) = trace(Sigma_0) + growth + gain``): ``growth (N,)`` each prediction's
    trace increase, ``reduction (N,)`` each update's trace change (<= 0; their sum is the
    information gain the cost weighs), ``in_view (N,)`` the landmarks seen at the step (by any
    robot), ``sightings (N,)`` the landmark sightings, ``trace_T``.
    """
    from activeslam.core.types import Belief, Measurements

    sc = problem.scenario
    system, estimator = sc.system, problem.estimator
    x = sc.true_initial_state()[None]
    belief = Belief(x.copy(), sc.prior_cov()[None])
    controls = problem.controls_map.controls(np.asarray(theta, float)[None])
    sense = system.sensing_steps(controls.shape[1])
    landmark = system.pairs[:, 1] >= sc.n_robots
    target = system.pairs[:, 1]
    growth, reduction, in_view, sightings = [], [], [], []

    def trace(b) -> float:
        return float(np.trace(b.cov[0]))

    for k in range(controls.shape[1]):
        u = controls[:, k]
        x = system.motion(x, u)
        predicted = estimator.predict(belief, system, u)
        growth.append(trace(predicted) - trace(belief))
        belief, seen = predicted, np.zeros(len(landmark), bool)
        if sense[k]:
            seen = np.asarray(system.visible(x), bool)[0]
            meas = Measurements(z=system.measure_all(x), visible=seen[None])
            belief = estimator.update(predicted, system, meas)
        reduction.append(trace(belief) - trace(predicted))
        in_view.append(len(set(target[seen & landmark].tolist())))
        sightings.append(int((seen & landmark).sum()))
    return {
        "growth": np.array(growth),
        "reduction": np.array(reduction),
        "in_view": np.array(in_view),
        "sightings": np.array(sightings),
        "trace_T": trace(belief),
    }


def cost_pairs_of(df: pd.DataFrame, preset: str) -> dict:
    """seed -> ``{"tt": ..., "ig": ...}`` for the cost comparison's two plans of the seed: each
    plan's :func:`gain_parts` and its noise-free cost under both objectives (``cost_tt``,
    ``cost_ig``: the two jobs' problems scoring it).
    """
    jobs = {}
    for variant, key in (("terminal_trace", "tt"), ("information_gain", "ig")):
        rows = C.ok_rows(C.select(df, preset, variant))
        for seed, run_dir in zip(rows["seed"].astype(int), rows["run_dir"], strict=True):
            art, built = load_artifact(run_dir), _job_problem(run_dir)
            if art is not None and built is not None:
                jobs.setdefault(seed, {})[key] = (np.asarray(art["theta"], float), built[0])
    out = {}
    for seed, both in sorted(jobs.items()):
        if set(both) != {"tt", "ig"}:
            continue
        out[seed] = {}
        for key, (theta, problem) in both.items():
            scores = {
                f"cost_{k}": float(p.evaluate(theta[None]).total[0]) for k, (_, p) in both.items()
            }
            out[seed][key] = {**gain_parts(problem, theta), **scores}
    return out


# ---------------------------------------------------------------------------------------------
# claims


def optimizer_comparisons(df: pd.DataFrame) -> pd.DataFrame:
    """Every method against ``random`` at equal budget, per preset, by the sweep report's
    :func:`activeslam.reporting.compare.compare` (one implementation): n = seeds, the mean
    difference with its t interval, paired t and Wilcoxon p-values, wins / ties / losses, and
    Holm's correction over the comparisons of one experiment. Columns: ``study_experiment``,
    ``preset``, then :data:`~activeslam.reporting.compare.COLUMNS`.
    """
    frames = []
    for name, exp in EXPERIMENTS.items():
        rows = C.ok_rows(df[df["study_experiment"] == name])
        if exp.kind != "optimizers" or rows.empty:
            continue
        rows = rows[pd.to_numeric(rows["budget_factor"], errors="coerce").fillna(1) == 1]
        if "random" not in set(rows["variant"]):
            continue
        # the preset is the problem (a stratum, never pooled); the variant is the optimizer
        frame = rows.assign(experiment=rows["preset"], optimizer=rows["variant"])
        table = cmp.compare(frame, "optimizer", ["optimizer"], "cost_total", "random")
        if "experiment" not in table:
            table.insert(0, "experiment", frame["preset"].iloc[0])
        table = table.rename(columns={"experiment": "preset"})
        frames.append(table.assign(study_experiment=name))
    columns = ["study_experiment", "preset", *cmp.COLUMNS]
    if not frames:
        return pd.DataFrame(columns=columns)
    return pd.concat(frames, ignore_index=True)[columns]


def _with_holm(claim: C.Claim, comparisons: pd.DataFrame, preset: str, method: str) -> C.Claim:
    """The claim's detail with its paired test and Holm-adjusted p-value, where compared."""
    hit = comparisons[(comparisons["preset"] == preset) & (comparisons["level"] == method)]
    if hit.empty:
        return claim
    row = hit.iloc[0]
    family = int((comparisons["study_experiment"] == row["study_experiment"]).sum())
    claim.detail += (
        f"; paired t p = {C._fmt(row['p_t'])}, Holm-adjusted over {family} comparisons "
        f"{C._fmt(row['p_holm'])}; wins/ties/losses {row['wins']}/{row['ties']}/{row['losses']}"
    )
    return claim


def evaluate_claims(df: pd.DataFrame, comparisons: pd.DataFrame | None = None) -> list[C.Claim]:
    """Every claim whose experiment is in ``df``; ``comparisons``
    (:func:`optimizer_comparisons`, computed when not given) add their Holm-adjusted p-values
    to the optimizer claims.
    """
    comparisons = optimizer_comparisons(df) if comparisons is None else comparisons
    out = []
    for name, exp in EXPERIMENTS.items():
        sub = df[df["study_experiment"] == name]
        if sub.empty:
            continue
        if exp.kind == "figure":
            everything = sub  # with the reference runs (variant cem_x10)
            sub = sub[sub["variant"].fillna("") == ""]
            for preset in exp.presets:
                out.append(C.goal_reached(sub, name, preset))
                out.extend(C.goal_error_explained(name, preset, drift_of(sub, preset)))
            if name in ("fig1", "fig1_left"):
                b, t = exp.base, exp.treat
                out.append(C.line_landmarks_seen(name, t, artifacts_of(sub, t)))
                if not C.select(everything, t, "cem_x10").empty:
                    out.append(C.sightings_of_best(everything, name, t, "cem_x10"))
                out.append(
                    C.ratio_at_least(
                        sub,
                        name,
                        b,
                        t,
                        "landmark_sightings",
                        C.SIGHTINGS_FACTOR,
                        "landmark sightings",
                    )
                )
                out.append(
                    C.reduction_at_least(
                        sub, name, b, t, "final_trace", C.TRACE_REDUCTION, "final trace"
                    )
                )
                out.append(C.lower(sub, name, b, t, "final_position_rmse", "position RMSE"))
            if name in ("fig4_7", "fig8_10"):
                b, t = exp.base, exp.treat
                out.append(
                    C.higher(
                        sub, name, b, t, "mutual_visibility_fraction", "mutual visibility fraction"
                    )
                )
                out.append(
                    C.lower(sub, name, b, t, "final_trace", "final trace (tighter final bounds)")
                )
            if name in ("fig2_3", "fig4_7", "fig8_10", "fig11"):  # the two-robot experiments
                executions = {p: monte_carlo_of(sub, p) for p in exp.presets}
                for preset, runs in executions.items():
                    out.append(C.consistent_through_trajectory(name, preset, runs))
                    out.append(C.nees_through_trajectory(name, preset, runs))
            if name == "fig8_10":
                arts, reach = artifacts_of(sub, exp.treat), _sensing_range(sub, exp.treat)
                out.append(C.sighting_drop(name, exp.treat, arts, sensing_range=reach))
                out.append(C.sighting_drop_any(name, exp.treat, arts, reach))
                out.extend(C.fig10_per_robot(name, exp.treat, executions[exp.treat]))
            if name == "fig2_3":
                out.append(C.nees_consistent(sub, name, exp.presets[0]))
            if name == "fig11":
                out.append(C.obstacle_safe(sub, name, exp.presets[0]))
        elif exp.kind == "costs":
            for preset in exp.presets:
                if not C.select(sub, preset).empty:
                    out.extend(C.cost_comparison(sub, name, preset))
                    out.extend(
                        C.information_gain_pathology(name, preset, cost_pairs_of(sub, preset))
                    )
        else:
            for preset in exp.presets:
                rows = C.select(sub, preset)
                if rows.empty:
                    continue
                equal = rows[rows["budget_factor"] == 1]
                methods = [v for v in dict.fromkeys(equal["variant"]) if v != "random"]
                for variant in dict.fromkeys(rows["variant"]):
                    vrows = C.select(rows, preset, variant)
                    budget = vrows["budget"].dropna()
                    n, mean, lo, hi = C.t_interval(C.per_seed(vrows, "cost_total"))
                    out.append(
                        C.Claim(
                            name,
                            f"`{preset}`: {variant} at "
                            f"{int(budget.iloc[0]) if len(budget) else '?'} rollouts "
                            "(reported)",
                            "cost_total (Monte Carlo)",
                            n,
                            mean,
                            lo,
                            hi,
                            None,
                            f"{int((vrows['status'] != 'ok').sum())} of {len(vrows)} runs not ok",
                            kind="reported",
                        )
                    )
                if "random" not in set(equal["variant"]):
                    out.append(
                        C.Claim(
                            name,
                            f"`{preset}`: optimizers against random at equal budget",
                            "cost_total",
                            0,
                            math.nan,
                            math.nan,
                            math.nan,
                            None,
                            "no `random` runs (conf/optimizer/random.yaml is not on this checkout)",
                        )
                    )
                    continue
                for method in methods:
                    beats, gap = C.optimizer_vs_random(rows, name, preset, method)
                    out += [_with_holm(beats, comparisons, preset, method), gap]
    return out


# ---------------------------------------------------------------------------------------------
# figures


def _common_seed(df: pd.DataFrame, presets, variants=("",)) -> int | None:
    seeds = None
    for preset in presets:
        for variant in variants:
            s = set(C.ok_rows(C.select(df, preset, variant))["seed"].astype(int))
            seeds = s if seeds is None else seeds & s
    return min(seeds) if seeds else None


def _sensing_range(df, preset) -> float:
    rows = C.ok_rows(C.select(df, preset))
    if "cfg.scenario.sensing_range" not in rows or rows.empty:
        return math.nan
    return float(pd.to_numeric(rows["cfg.scenario.sensing_range"], errors="coerce").iloc[0])


def _mutual(art) -> np.ndarray:
    return plotting.robot_sightings_mask(
        art["nominal_visible"], art["pairs"], art["nominal_poses"].shape[1]
    )


def _faint(arts: dict, seed: int, art: dict) -> list:
    if "sample_poses" in art:  # the optimizer's own samples, when the run saved them
        return list(art["sample_poses"])
    return [a["nominal_poses"] for s, a in sorted(arts.items()) if s != seed]


def _plan(fig_dir, name, df, arts, preset, seed, title, colors=None, label=""):
    art = arts[seed]
    R = art["nominal_poses"].shape[1]
    colors = colors or [plotting._color(plotting.BEST_COLORS, r) for r in range(R)]
    plan = {
        "poses": art["nominal_poses"],
        "color": colors,
        "label": label or preset,
        "faint": _faint(arts, seed, art),
        "mutual": _mutual(art) if R > 1 else None,
    }
    return plotting.plot_plan_overlay(
        fig_dir / name,
        [plan],
        art["landmarks"],
        _sensing_range(df, preset),
        art["starts"],
        art["targets"],
        art["obstacles"],
        title,
    )


def _errors(fig_dir, name, art, title):
    return plotting.plot_errors(
        fig_dir / name, art["times"], art["true_poses"], art["est_poses"], art["pose_var"], title
    )


def make_figures(df: pd.DataFrame, fig_dir: Path) -> dict:
    """Figures per experiment from the job folders' ``trajectory.npz``: ``{experiment: [paths]}``.

    The bold plan is that of the smallest seed every compared condition finished; the faint
    lines are the optimizer's sampled plans when the artifact has ``sample_poses``, else the
    best plans of the other seeds (the spread of the planner over seeds).
    """
    fig_dir = Path(fig_dir)
    figs: dict[str, list[Path]] = {}
    for name, exp in EXPERIMENTS.items():
        sub = df[df["study_experiment"] == name]
        if sub.empty:
            continue
        paths = figs.setdefault(name, [])
        if exp.kind == "figure":
            seed = _common_seed(sub, exp.presets)
            if seed is None:
                continue
            arts = {p: artifacts_of(sub, p) for p in exp.presets}
            if any(seed not in a for a in arts.values()):
                continue
            if exp.base:  # Fig. 1 style overlay of both conditions on one map
                b, t = arts[exp.base][seed], arts[exp.treat][seed]
                R = b["nominal_poses"].shape[1]
                plans = []
                for preset, art, color in ((exp.base, b, "tab:blue"), (exp.treat, t, "tab:red")):
                    colors = (
                        [color] * R
                        if R == 1
                        else (
                            [color, {"tab:blue": "tab:cyan", "tab:red": "tab:orange"}[color]] * R
                        )[:R]
                    )
                    plans.append(
                        {
                            "poses": art["nominal_poses"],
                            "color": colors,
                            "label": preset,
                            "faint": _faint(arts[preset], seed, art),
                            "mutual": _mutual(art) if R > 1 else None,
                        }
                    )
                paths.append(
                    plotting.plot_plan_overlay(
                        fig_dir / f"{name}_overlay.png",
                        plans,
                        b["landmarks"],
                        _sensing_range(sub, exp.base),
                        b["starts"],
                        b["targets"],
                        b["obstacles"],
                        f"{exp.title} (seed {seed}; faint: other seeds)",
                    )
                )
            for preset in exp.presets:
                art = arts[preset][seed]
                if art["nominal_poses"].shape[1] > 1 or not exp.base:
                    paths.append(
                        _plan(
                            fig_dir,
                            f"{name}_{preset}_plan.png",
                            sub,
                            arts[preset],
                            preset,
                            seed,
                            f"{preset} (seed {seed}; wide: robots see each other)",
                        )
                    )
                paths.append(
                    _errors(
                        fig_dir,
                        f"{name}_{preset}_errors.png",
                        art,
                        f"{preset}: estimation error and 3-sigma bounds (seed "
                        f"{seed}, one noisy execution)",
                    )
                )
            if name == "fig8_10":
                art = arts[exp.treat][seed]
                got = C.first_mutual_drop(art)
                mutual = np.flatnonzero(_mutual(art))
                mark = float(art["times"][mutual[0]]) if mutual.size else None
                extra = (
                    f", drop {got['drop']:.0%} (robot {[r + 1 for r in got['robot']]})"
                    if got
                    else ""
                )
                paths.append(
                    plotting.plot_bounds(
                        fig_dir / f"{name}_{exp.treat}_bounds.png",
                        art["times"],
                        art["nominal_pose_var"],
                        mark,
                        title=f"{exp.treat}: 3-sigma bounds of the plan (seed {seed}){extra}",
                    )
                )
        elif exp.kind == "costs":
            for preset in exp.presets:
                variants = ("terminal_trace", "information_gain")
                seed = _common_seed(sub, [preset], variants)
                if seed is None:
                    continue
                arts = {v: artifacts_of(sub, preset, v) for v in variants}
                if any(seed not in a for a in arts.values()):
                    continue
                plans = []
                for v, color in zip(variants, ("tab:red", "tab:green"), strict=True):
                    art = arts[v][seed]
                    R = art["nominal_poses"].shape[1]
                    plans.append(
                        {
                            "poses": art["nominal_poses"],
                            "color": [color] * R,
                            "label": v,
                            "faint": _faint(arts[v], seed, art),
                            "mutual": _mutual(art) if R > 1 else None,
                        }
                    )
                a0 = arts[variants[0]][seed]
                paths.append(
                    plotting.plot_plan_overlay(
                        fig_dir / f"costs_{preset}_overlay.png",
                        plans,
                        a0["landmarks"],
                        _sensing_range(sub, preset),
                        a0["starts"],
                        a0["targets"],
                        a0["obstacles"],
                        f"{preset}: terminal trace (red) vs information gain (green), seed {seed}",
                    )
                )
        else:
            paths.extend(_optimizer_figures(sub, fig_dir))
    return figs


def _optimizer_figures(sub: pd.DataFrame, fig_dir: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    out = []
    for preset in dict.fromkeys(sub["preset"]):
        rows = C.ok_rows(C.select(sub, preset))
        if rows.empty:
            continue
        variants = list(dict.fromkeys(rows["variant"]))
        stats_ = [
            C.t_interval(pd.to_numeric(rows[rows["variant"] == v]["cost_total"], errors="coerce"))
            for v in variants
        ]
        fig, ax = plt.subplots(figsize=(1.0 + 0.8 * len(variants), 3.8))
        means = np.array([s[1] for s in stats_])
        err = np.array([[s[1] - s[2], s[3] - s[1]] for s in stats_]).T
        ax.bar(range(len(variants)), means, color="0.7")
        ax.errorbar(
            range(len(variants)), means, yerr=np.nan_to_num(err), fmt="none", ecolor="k", capsize=3
        )
        ax.set_xticks(range(len(variants)), variants, rotation=45, ha="right", fontsize=8)
        ax.set_ylabel("Monte Carlo cost (mean, 95% CI)")
        ax.set_title(preset, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
        out.append(plotting._save(fig, fig_dir / f"optimizers_{preset}_cost.png"))
    return out


# ---------------------------------------------------------------------------------------------
# REPORT.md


def _cell(x) -> str:
    return "" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.4g}"


def _verdict(c) -> str:
    if c.kind == "reported":
        return "(reported)"
    return "undetermined" if c.holds is None else ("**yes**" if c.holds else "**no**")


PER_STEP_WARNING = (
    "**Warning:** these runs use a coarser step than the paper's 0.05 s on a checkout whose "
    "wheel noise is given per step (no `scenario.wheel_noise_density`), so their noise per "
    "second is larger than at paper scale: read them as a check of the machinery, not of the "
    "paper's numbers (issue 8, item 1)."
)

SWEEPS_NOTE = (
    "Each sweep is `python -m activeslam -m <overrides> seed=<seeds>`; its command "
    "and output are in its folder's `sweep.log`."
)

CAPTIONS = {
    "_overlay": "the compared conditions' plans on one map (as Fig. 1); faint: the other seeds' "
    "plans, or the optimizer's samples when the run saved them",
    "_plan": "the plan; the line is wider where the robots see each other (Figs. 6, 7, 9, 11)",
    "_errors": "estimation error of one noisy execution against its 3-sigma bounds, per robot "
    "state (Figs. 2-5)",
    "_bounds": "3-sigma bound of each robot state of the plan over time; dashed: the first "
    "robot-robot sighting (Fig. 10)",
    "_cost": "Monte Carlo cost per method, mean and 95% interval over seeds",
}

RULES = """\
Intervals are 95% Student-t intervals over seeds. A claim that compares two conditions is paired:
its quantity is computed per seed on the seeds both conditions finished, and it holds when the
mean meets the paper's threshold *and* the interval excludes "no effect"; with fewer than 2
paired seeds it is undetermined. A claim about every run (goal reached, no collision) holds when
every seed meets it (one failing seed decides it; a seed left out leaves it undetermined). Rows
that failed, are missing or are NaN are left out of every statistic and listed at the end. The
rules are in `studies/paper/claims.py`.
"""


def _write_lines(path: Path, lines: list[str]) -> Path:
    """``path`` with ``lines``, written whole or not at all (a temporary file, then renamed)."""
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text("\n".join(lines))
    tmp.replace(path)
    return path


def _commit() -> str:
    import subprocess

    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).parent,
            timeout=10,
            check=False,
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).parent,
            timeout=10,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return "git commit unknown"
    if rev.returncode:
        return "git commit unknown"
    return f"git commit {rev.stdout.strip()}" + (
        " (with uncommitted changes)" if dirty.stdout.strip() else ""
    )


def write_report(out: Path) -> Path:
    """Rebuild ``OUT/REPORT.md``, ``claims.csv``, ``comparisons.csv`` (the optimizers against
    ``random``, :func:`optimizer_comparisons`), ``results.csv`` and ``figures/``.
    """
    out = Path(out)
    df = load_results(out)
    if df.empty:
        raise ValueError(f"--out: no sweeps (sweep.json) under {out}")
    comparisons = optimizer_comparisons(df)
    comparisons.to_csv(out / "comparisons.csv", index=False)
    claims = evaluate_claims(df, comparisons)
    table = C.claims_table(claims)
    table.to_csv(out / "claims.csv", index=False)
    df.to_csv(out / "results.csv", index=False)
    figs = make_figures(df, out / "figures")
    built = f"Report built at {_commit()}; the commit each sweep ran on is in the Sweeps table."
    lines = ["# The paper study: claims report", "", built, ""]
    dts = sorted(set(pd.to_numeric(df.get("cfg.scenario.dt"), errors="coerce").dropna()))
    counts = {k: int((df["status"] == k).sum()) for k in ("ok", "failed", "missing")}
    steps = ", ".join(f"{d:g} s" for d in dts) or "n/a"
    summary = (
        f"Folder `{out}`. Jobs: {len(df)} ({counts['ok']} ok, {counts['failed']} failed, "
        f"{counts['missing']} missing). Time steps: {steps}."
    )
    lines += [summary, ""]
    if any(d > PAPER_DT + 1e-12 for d in dts) and "cfg.scenario.wheel_noise_density" not in df:
        lines += [PER_STEP_WARNING, ""]
    lines += [RULES]
    n_hold = sum(c.holds is True for c in claims)
    n_fail = sum(c.holds is False for c in claims)
    n_rep = sum(c.kind == "reported" for c in claims)
    n_open = len(claims) - n_hold - n_fail - n_rep
    verdicts = (
        f"**{n_hold} claims hold, {n_fail} do not, {n_open} undetermined; {n_rep} rows "
        "are measurements reported without a verdict.**"
    )
    lines += [verdicts, ""]
    for name, exp in EXPERIMENTS.items():
        rows = [c for c in claims if c.experiment == name]
        if not rows:
            continue
        seeds = sorted(set(df[df["study_experiment"] == name]["seed"].dropna().astype(int)))
        lines += [
            f"## {exp.title}",
            "",
            f"Seeds: {len(seeds)} ({seeds[0]}-{seeds[-1]}).",
            "",
            "| claim | measured quantity | n | mean | 95% CI | holds | detail |",
            "| --- | --- | --- | --- | --- | --- | --- |",
        ]
        for c in rows:
            ci = f"[{_cell(c.lo)}, {_cell(c.hi)}]" if np.isfinite(c.lo) else ""
            lines.append(
                f"| {c.claim} | {c.quantity} | {c.n} | {_cell(c.mean)} | {ci} | "
                f"{_verdict(c)} | {c.detail} |"
            )
        lines.append("")
        for path in figs.get(name, []):
            stem = Path(path).stem
            caption = next((c for k, c in CAPTIONS.items() if stem.endswith(k)), "")
            lines += [f"![{stem}](figures/{Path(path).name})", "", f"*{stem}: {caption}*", ""]
        lines.append("")
    lines += [
        "## Sweeps",
        "",
        SWEEPS_NOTE,
        "",
        "| folder | seeds | overrides | code |",
        "| --- | --- | --- | --- |",
    ]
    for spec_path in sorted(out.rglob("sweep.json")):
        spec = json.loads(spec_path.read_text())
        seeds = spec["seeds"]
        lines.append(
            f"| `{spec_path.parent.relative_to(out)}` | {len(seeds)} ({seeds[0]}-"
            f"{seeds[-1]}) | `{' '.join(spec['overrides'])}` | "
            f"{spec.get('code', 'not recorded')} |"
        )
    lines.append("")
    bad = df[df["status"] != "ok"]
    if not bad.empty:
        lines += [
            "## Failed and missing jobs",
            "",
            "| experiment | preset | variant | seed | status | error |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for _, r in bad.iterrows():
            err = str(r.get("error", "")).replace("|", "/").replace("\n", " ")[:200]
            lines.append(
                f"| {r['study_experiment']} | {r['preset']} | {r['variant']} | "
                f"{r['seed']} | {r['status']} | {err} |"
            )
        lines.append("")
    return _write_lines(out / "REPORT.md", lines)


# ---------------------------------------------------------------------------------------------
# negative controls


def _holds(value) -> bool | None:
    """A ``claims.csv`` verdict read back: ``True``, ``False`` or ``None`` (undetermined)."""
    if isinstance(value, str):
        return {"true": True, "false": False}.get(value.strip().lower())
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return None
    return bool(value)


def control_verdicts(main: pd.DataFrame, controls: dict) -> pd.DataFrame:
    """One row per (claim of ``main``, control that targets it): the claim's verdict in the main
    study and under the control, and whether the control breaks it.

    ``main``: the main study's ``claims.csv`` rows (``reported`` rows are left out);
    ``controls``: control name -> (:class:`~studies.paper.experiments.Control`, its
    ``claims.csv`` rows). A claim no control targets gets one row with ``control`` empty: it
    cannot discriminate. ``breaks``: ``True`` when the claim does not hold under the control.
    """
    rows = []
    for _, claim in main[main["kind"] != "reported"].iterrows():
        matched = False
        for name, (control, table) in controls.items():
            if claim["experiment"] not in control.experiments or not any(
                t in claim["claim"] for t in control.targets
            ):
                continue
            hit = table[
                (table["experiment"] == claim["experiment"]) & (table["claim"] == claim["claim"])
            ]
            if hit.empty:
                continue
            matched = True
            under = _holds(hit.iloc[0]["holds"])
            rows.append(
                {
                    "experiment": claim["experiment"],
                    "claim": claim["claim"],
                    "holds": _holds(claim["holds"]),
                    "mean": claim["mean"],
                    "control": name,
                    "control_mean": hit.iloc[0]["mean"],
                    "control_holds": under,
                    "breaks": None if under is None else not under,
                }
            )
        if not matched:
            rows.append(
                {
                    "experiment": claim["experiment"],
                    "claim": claim["claim"],
                    "holds": _holds(claim["holds"]),
                    "mean": claim["mean"],
                    "control": "",
                    "control_mean": math.nan,
                    "control_holds": None,
                    "breaks": None,
                }
            )
    return pd.DataFrame(rows)


def discrimination(verdicts: pd.DataFrame) -> pd.Series:
    """Per claim (experiment, claim): ``discriminates`` when some control breaks it,
    ``cannot discriminate`` when none targets it or every one that does leaves it holding,
    ``undetermined`` otherwise.
    """

    def one(group: pd.DataFrame) -> str:
        if (group["breaks"] == True).any():  # noqa: E712  (object column: True/False/None)
            return "discriminates"
        if (group["control"] == "").all() or (group["breaks"] == False).all():  # noqa: E712
            return "cannot discriminate"
        return "undetermined"

    return verdicts.groupby(["experiment", "claim"], sort=False).apply(one)


def _shown(path) -> str:
    """``path`` relative to the repository when it lies inside it."""
    path, repo = Path(path).resolve(), Path(__file__).resolve().parents[2]
    return str(path.relative_to(repo)) if path.is_relative_to(repo) else str(path)


def write_controls_report(out: Path, main: list[Path]) -> Path:
    """``OUT/REPORT.md`` and ``OUT/controls.csv`` of the negative controls: every claim of the
    main study folders ``main`` (their ``claims.csv``; the first folder that has a claim gives
    it), its verdict there, and under each control of ``OUT/<control>/`` (a study folder built
    by :func:`write_report`, the main report's machinery) that targets it.
    """
    from studies.paper.experiments import CONTROLS, hydra_value

    out = Path(out)
    tables = []
    for folder in main:
        path = Path(folder) / "claims.csv"
        if not path.is_file():
            raise ValueError(f"--main: no claims.csv in {folder} (run the main study first)")
        tables.append(pd.read_csv(path).assign(folder=Path(folder).name))
    claims = pd.concat(tables).drop_duplicates(["experiment", "claim"], keep="first")
    controls = {}
    for name, control in CONTROLS.items():
        path = out / name / "claims.csv"
        if path.is_file():
            controls[name] = (control, pd.read_csv(path))
    if not controls:
        raise ValueError(f"--out: no control folder with a claims.csv under {out}")
    verdicts = control_verdicts(claims, controls)
    verdicts.to_csv(out / "controls.csv", index=False)
    summary = discrimination(verdicts)
    counts = summary.value_counts()
    lines = [
        "# The paper study: negative controls",
        "",
        f"Report built at {_commit()}. Each control reruns the experiments it names under a "
        "condition that should break the claims it targets; its folder holds the study report "
        "of those runs (the same machinery as the main report). A claim **discriminates** when "
        "some control makes it not hold; it **cannot discriminate** when no control targets it "
        "or it still holds under every one that does.",
        "",
        f"Main study: {', '.join(f'`{_shown(m)}`' for m in main)}.",
        "",
        f"**{int(counts.get('discriminates', 0))} claims discriminate, "
        f"{int(counts.get('cannot discriminate', 0))} cannot, "
        f"{int(counts.get('undetermined', 0))} undetermined.**",
        "",
        "## Controls",
        "",
        "| control | condition | experiments | overrides |",
        "| --- | --- | --- | --- |",
    ]
    for name, (control, _) in controls.items():
        overrides = " ".join(f"{k}={hydra_value(v)}" for k, v in control.overrides.items())
        swaps = ", ".join(f"{a} runs {b}'s overrides" for a, b in control.placebo.items())
        what = " ".join(x for x in (f"`{overrides}`" if overrides else "", swaps) if x)
        lines.append(
            f"| [{name}]({name}/REPORT.md) | {control.condition} | "
            f"{', '.join(control.experiments)} | {what} |"
        )
    lines += [
        "",
        "## Claims",
        "",
        "| experiment | the paper says | claim (check and threshold) | why this threshold "
        "| holds | mean | control | mean under it | holds under it | verdict |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]

    def yes(v) -> str:
        return "undetermined" if v is None else ("yes" if v else "no")

    for _, r in verdicts.iterrows():
        verdict = summary[(r["experiment"], r["claim"])]
        said = C.paper_statement(r["experiment"], r["claim"])
        paper = f'"{said[0]}" ({said[1]})' if said else "(this project's check)"
        lines.append(
            f"| {r['experiment']} | {paper} | {r['claim']} | {C.threshold_reason(r['claim'])} | "
            f"{yes(r['holds'])} | "
            f"{_cell(r['mean'])} | "
            f"{r['control'] or '(none)'} | {_cell(r['control_mean'])} | "
            f"{yes(r['control_holds']) if r['control'] else ''} | {verdict} |"
        )
    lines.append("")
    return _write_lines(out / "REPORT.md", lines)
