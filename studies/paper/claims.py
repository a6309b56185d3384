"""The paper's claims as pure functions of the study's results table and trajectory artifacts.

The table has one row per job with at least ``study_experiment``, ``preset``, ``variant``,
``seed``, ``status`` and the metric columns of :mod:`activeslam.reporting.results`. Every claim
returns a :class:`Claim`: the statement, the measured quantity, its mean and 95% interval over
seeds, and whether it holds.

Statistics (decided here; the paper gives none), computed with the sweep report's functions
(:mod:`activeslam.reporting`: one implementation of intervals, NEES bands, gap fractions and
the paired comparisons with Holm's correction that ``studies/paper/report.py`` adds):

* Intervals are Student-t over seeds: ``mean +- t_{0.975, n-1} s / sqrt(n)``. Where a claim
  compares two conditions, the quantity is computed per seed on the seeds both conditions share
  (a paired comparison: the seed fixes the optimizer's random stream, the evaluation noise is the
  same for every job), and the interval is that of the per-seed values.
* Non-finite values and rows whose ``status`` is not ``ok`` are left out; ``n`` counts what is
  left, and ``detail`` says how many were left out.
* A claim that compares conditions holds when its mean meets the paper's threshold **and** its
  interval excludes "no effect". With ``n < 2`` there is no interval: the claim is undetermined
  (``holds = None``), never silently true.
* A claim about every run (goal reached, no collision) holds when every seed meets it; it needs
  no interval, so ``n = 1`` decides it. One seed that fails it decides it too; a seed left out
  (failed, missing, NaN) leaves it undetermined unless another seed already fails it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from activeslam.reporting import profiles
from activeslam.reporting.report import nees_band as report_nees_band
from activeslam.reporting.report import t_interval as report_t_interval

GOAL_TOLERANCE = 0.5  # m, issue 8: Monte Carlo mean final goal error below 0.5 m
SIGHTINGS_FACTOR = 1.3  # Fig. 1: at least 1.3x the landmark sightings with the trace term
TRACE_REDUCTION = 0.2  # Fig. 1: at least 20% lower final trace
#: Fig. 10: a "sharp" reduction. Decided here: at least half of the robot's position variance
#: (its 3-sigma bound shrinks by >= 29%) removed by the one step that takes the first mutual
#: sighting; odometry alone only grows the variance, so any drop comes from the sighting.
SIGHTING_DROP = 0.5
GAP_FRACTION = 0.5  # issue 8: at least half of the gap between random and the best known closed


#: the paper's sentence each claim checks, found by (experiments, a marker in the claim text):
#: ``(quote, where)``; a claim with none is this project's own addition (paper_statement)
PAPER_STATEMENTS = (
    (
        ("fig1", "fig1_left"),
        "landmark sightings",
        "the robot can see more landmarks than in the first case, update more times its state",
        "Sec. VI-A, Fig. 1",
    ),
    (
        ("fig1", "fig1_left"),
        "lower final trace",
        "and further reduce the total uncertainty",
        "Sec. VI-A, Fig. 1",
    ),
    (
        ("fig1", "fig1_left"),
        "position RMSE",
        "the task is to reach the desired target but also minimize the localization error",
        "Sec. VI-A, Fig. 1",
    ),
    (
        ("fig1", "fig1_left"),
        "target",
        "The task for the robot is to reach the target",
        "Sec. VI-A",
    ),
    (
        ("fig1", "fig1_left"),
        "line landmarks",
        "the optimal path is different than the first case as it visits the part of the state "
        "space with maximum landmark visibility",
        "Sec. VI-A, Fig. 1",
    ),
    (
        ("fig1", "fig1_left"),
        "best plan found",
        "it visits the part of the state space with maximum landmark visibility",
        "Sec. VI-A, Fig. 1",
    ),
    (
        ("fig2_3",),
        "target",
        "it can be seen that the robots reach the aforementioned point",
        "Sec. VI-B, Fig. 2",
    ),
    (
        ("fig2_3",),
        "consistent",
        "the EKF remains consistent through the trajectory as it can be deduced by the 3σ bound "
        "plots",
        "Sec. VI-B, Fig. 3",
    ),
    (("fig4_7",), "consistent", "Again, the estimator remains consistent.", "Sec. VI-B, Figs. 4-5"),
    (
        ("fig4_7",),
        "mutual visibility",
        "the planner chooses trajectories that will bring the robots within sensing distance for "
        "a longer period of time",
        "Sec. VI-B, Figs. 6-7",
    ),
    (
        ("fig4_7",),
        "tighter final bounds",
        "the uncertainty bounds for the estimates are tighter when the localization error is "
        "considered in the planning cost",
        "Sec. VI-B, Figs. 4-5",
    ),
    (
        ("fig8_10",),
        "mutual visibility",
        "the resulting trajectories bring the robots within sensing range of each other for a "
        "longer part of the path",
        "Sec. VI-B, Figs. 8-9",
    ),
    (
        ("fig8_10",),
        "seen no landmark",
        "When robot to robot detection occurs this event causes the drastic reduction of the "
        "localization error in robot 2 (on the left) even though robot 2 has not detected any "
        "landmark",
        "Sec. VI-B, Fig. 10",
    ),
    (
        ("fig8_10",),
        "not drastically reduced",
        "The localization error of robot 1 is not drastically reduced from this event due to "
        "continuous landmark detection",
        "Sec. VI-B, Fig. 10",
    ),
    (
        ("fig8_10",),
        "after the contact",
        "detection of a new landmark in later phase of the trajectory results in a simultaneous "
        "reduction of the localization error for both robots",
        "Sec. VI-B, Fig. 10",
    ),
    (("fig4_7",), "target", "In this case the task is to reach", "Sec. VI-B, Figs. 4-7"),
    (
        ("fig8_10",),
        "target",
        "In the third experiment the task is to reach another set of points",
        "Sec. VI-B, Figs. 8-10",
    ),
    (
        ("fig11",),
        "target",
        "show the robots reaching their target",
        "Sec. VI-B, Fig. 11",
    ),
    (
        ("fig11",),
        "safety circle",
        "while avoiding the obstacle that is in their way",
        "Sec. VI-B, Fig. 11",
    ),
    (
        ("costs",),
        "information gain",
        "Maximization of the information gain over state trajectories may result either from the "
        "summation of many uncertainty reductions which are small(=high landmark density "
        "regions), or from the summation of few but rather large reductions [...] To avoid this "
        "ambiguity in this work we use the trace of covariance matrix at the terminal state",
        "Sec. VII",
    ),
)


#: why each claim's threshold is what it is, by a marker in the claim text (first match)
THRESHOLD_REASONS = (
    ("reaches its target", "D_REF = 0.5 m, the weight rule's goal scale"),
    ("noise-free plan ends closer", "the planner's own miss, apart from the open-loop drift"),
    ("drift the noise model predicts", "1 +- 25%, decided before measuring"),
    ("1.3x the landmark", "issue 8's; far below what the layout sets"),
    ("20% lower final trace", "issue 8's; far below what the layout sets"),
    ("line landmarks", "the paper's maximum visibility: the whole line"),
    ("best plan found", "75% of the best plan found at 10x the budget"),
    ("inside 3 sigma", "99.73% if Gaussian; 99% allows tails and correlation"),
    ("NEES averaged", "95% chi2 band of one step's average over the executions"),
    ("NEES inside its chi2", "95% chi2 band of the pooled final NEES"),
    ("has seen no landmark", "drastic: at least half"),
    ("not drastically", "less than a fifth"),
    ("after the contact", "any drop: odometry alone only grows a variance"),
    ("safety circle", "the paper's rule: no run enters"),
    ("pathology shows", "both paired intervals clear of 0"),
    ("prefers its plan", "paired interval below 0"),
    ("closes >=", "half of the gap to the best plan found"),
    ("beats random", "paired interval below 0, Holm-adjusted"),
)


def threshold_reason(claim: str) -> str:
    """Why ``claim``'s threshold is what it is; a direction claim: its paired interval."""
    for marker, why in THRESHOLD_REASONS:
        if marker in claim:
            return why
    return "the direction: a paired 95% interval excluding 0"


def paper_statement(experiment: str, claim: str) -> tuple[str, str] | None:
    """The paper's ``(quote, where)`` that ``claim`` checks, or ``None``: the project's own
    (the optimizer comparison, the goal-error decomposition of a scenario the paper is silent
    on, consistency where the paper does not state it).
    """
    if "noise-free plan" in claim or "drift the noise model" in claim:
        return None  # the goal claims' decomposition: this project's check, outside the objective
    for experiments, marker, quote, where in PAPER_STATEMENTS:
        if experiment in experiments and marker in claim:
            return quote, where
    return None


@dataclass
class Claim:
    experiment: str
    claim: str
    quantity: str
    n: int
    mean: float
    lo: float
    hi: float
    holds: bool | None
    detail: str = ""
    kind: str = "claim"  # "claim": a verdict is due; "reported": a measurement shown, no verdict

    def as_dict(self) -> dict:
        return asdict(self)


def t_interval(values) -> tuple[int, float, float, float]:
    """``(n, mean, lo, hi)`` over the finite values; NaN interval when ``n < 2``: the sweep
    report's :func:`activeslam.reporting.report.t_interval` (one implementation), in the
    order the claims read it.
    """
    mean, lo, hi, n = report_t_interval(np.asarray(values, float).ravel())
    return n, mean, lo, hi


def ok_rows(df: pd.DataFrame) -> pd.DataFrame:
    return df[df["status"] == "ok"] if "status" in df else df


def select(df: pd.DataFrame, preset: str, variant: str | None = None) -> pd.DataFrame:
    out = df[df["preset"] == preset]
    if variant is not None:
        out = out[out["variant"].fillna("") == variant]
    return out


def per_seed(df: pd.DataFrame, column: str) -> pd.Series:
    """Values of ``column`` indexed by seed (ok rows; the first row of a duplicated seed)."""
    rows = ok_rows(df)
    if column not in rows:
        return pd.Series(dtype=float)
    s = pd.to_numeric(rows[column], errors="coerce")
    s.index = rows["seed"].astype(int).to_numpy()
    return s[~s.index.duplicated()]


def paired(a: pd.Series, b: pd.Series) -> tuple[pd.Series, pd.Series]:
    """``a`` and ``b`` on the seeds where both are finite."""
    common = a.index.intersection(b.index)
    a, b = a.loc[common], b.loc[common]
    keep = np.isfinite(a.to_numpy(float)) & np.isfinite(b.to_numpy(float))
    return a[keep], b[keep]


def _left_out(df: pd.DataFrame, n_used: int) -> str:
    total = len(df)
    return "" if total == n_used else f"; {total - n_used} of {total} rows left out (not ok or NaN)"


def _fmt(x) -> str:
    if x is None or np.isnan(x):
        return "nan"
    return f"{x:.4g}"


# ---------------------------------------------------------------------------------------------
# claims about every run


def goal_reached(df, experiment: str, preset: str, tolerance: float = GOAL_TOLERANCE) -> Claim:
    """Every seed's Monte Carlo mean final goal error (over runs and robots) below ``tolerance``."""
    rows = select(df, preset)
    s = per_seed(rows, "final_goal_error")
    n, mean, lo, hi = t_interval(s)
    finite = s[np.isfinite(s.to_numpy(float))]
    holds = _every(bool((finite < tolerance).all()), n, len(rows))
    worst = float(finite.max()) if n else math.nan
    return Claim(
        experiment,
        f"`{preset}`: every robot reaches its target (mean final goal error "
        f"< {tolerance} m in every seed)",
        "final_goal_error [m]",
        n,
        mean,
        lo,
        hi,
        holds,
        f"max over seeds {_fmt(worst)}" + _left_out(rows, n),
    )


#: the Monte Carlo goal error is the drift the noise model predicts when the 95% interval of
#: (measured / predicted) over seeds lies inside this band (decided here: +-20-25%)
DRIFT_RATIO_BAND = (0.8, 1.25)


def drift_distance(offset, cov, draws: int = 20000, seed: int = 0) -> float:
    """``E ||offset_r + e_r||`` averaged over the robots, ``e_r ~ N(0, cov_r)``: the mean final
    goal error that the noise predicts for a plan whose noise-free end misses its target by
    ``offset (R, 2)``, with the drift covariances ``cov (R, 2, 2)`` (Monte Carlo over
    ``draws``, seeded).

    Derivation: the executed truth starts at the true start and moves by the plan's controls
    plus the wheel-speed noise; to first order its deviation from the noise-free path obeys the
    filter's prediction step with no measurement, ``P_{k+1} = F_k P_k F_k^T + G_k Q G_k^T``
    from ``P_0 = 0`` (``F``, ``G``, ``Q``: the motion Jacobian, the noise gain and the wheel
    noise of ``activeslam/model/equations.py``, along the noise-free path), so the end position
    is ``N(p_end, P_N[xy])`` and the goal error ``||p_end - target + e||``.
    """
    offset, cov = np.asarray(offset, float), np.asarray(cov, float)
    rng = np.random.default_rng(seed)
    out = []
    for r in range(offset.shape[0]):
        root = np.linalg.cholesky(cov[r] + 1e-18 * np.eye(2))
        e = rng.standard_normal((draws, 2)) @ root.T
        out.append(np.linalg.norm(offset[r] + e, axis=1).mean())
    return float(np.mean(out))


def goal_error_explained(experiment: str, preset: str, seeds: dict) -> list[Claim]:
    """Checks of the goal that read the plan and the noise model, not the goal term alone.

    ``seeds``: seed -> ``{"plan": the noise-free plan's mean final goal error over the robots,
    "noise": the drift's own mean distance (a plan ending on its targets), "predicted": the
    predicted Monte Carlo goal error (:func:`drift_distance`), "measured": the row's
    ``final_goal_error``}``.

    * the noise-free plan misses its targets by less than the noise moves its end point, every
      seed: the measured goal error is the noise's, not the planner's;
    * the measured goal error is the predicted one: the interval of measured / predicted over
      seeds inside :data:`DRIFT_RATIO_BAND`.
    """
    rows = [seeds[k] for k in sorted(seeds)]
    plan = [r["plan"] for r in rows]
    noise = [r["noise"] for r in rows]
    ratio = [r["measured"] / r["predicted"] for r in rows]
    n, mean, lo, hi = t_interval(np.subtract(plan, noise))
    misses = [p >= q for p, q in zip(plan, noise, strict=True)]
    within = None if n < 1 else not any(misses)
    detail = (
        f"noise-free plan {np.mean(plan):.4f} m against a drift of {np.mean(noise):.4f} m "
        f"(means over {n} seeds)"
        if n
        else "no seed measured"
    )
    first = Claim(
        experiment,
        f"`{preset}`: the noise-free plan ends closer to its targets than the noise moves it "
        "(every seed)",
        "noise-free goal error - drift distance [m]",
        n,
        mean,
        lo,
        hi,
        within,
        detail,
    )
    n2, mean2, lo2, hi2 = t_interval(ratio)
    band = DRIFT_RATIO_BAND
    holds = None if n2 < 2 else bool(band[0] <= lo2 and hi2 <= band[1])
    second = Claim(
        experiment,
        f"`{preset}`: the Monte Carlo goal error is the drift the noise model predicts "
        f"(ratio within [{band[0]:g}, {band[1]:g}])",
        "measured / predicted final goal error",
        n2,
        mean2,
        lo2,
        hi2,
        holds,
        f"measured {np.mean([r['measured'] for r in rows]):.4f} m, predicted "
        f"{np.mean([r['predicted'] for r in rows]):.4f} m"
        if rows
        else "no seed measured",
    )
    return [first, second]


def _every(all_measured_pass: bool, n: int, total: int) -> bool | None:
    """Verdict of a claim about every run: a measured failure decides it; otherwise it holds
    only when no seed is left out (a failed or missing run might be the one that fails).
    """
    if n and not all_measured_pass:
        return False
    if n == 0 or n < total:
        return None
    return True


def obstacle_safe(df, experiment: str, preset: str) -> Claim:
    """No Monte Carlo run enters a safety circle: clearance > 0, no infeasible run, every seed."""
    rows = select(df, preset)
    clear = per_seed(rows, "min_obstacle_clearance")
    infeasible = per_seed(rows, "infeasible_fraction")
    clear, infeasible = paired(clear, infeasible)
    n, mean, lo, hi = t_interval(clear)
    holds = _every(bool((clear > 0).all() and (infeasible == 0).all()), n, len(rows))
    return Claim(
        experiment,
        f"`{preset}`: no run enters the safety circle",
        "min_obstacle_clearance [m] (infeasible_fraction == 0 required)",
        n,
        mean,
        lo,
        hi,
        holds,
        f"min over seeds {_fmt(clear.min() if n else math.nan)}, max "
        f"infeasible_fraction {_fmt(infeasible.max() if n else math.nan)}{_discarded(rows)}"
        + _left_out(rows, n),
    )


def _discarded(rows: pd.DataFrame) -> str:
    """How many sampled plans the feasibility rule discarded (mean per seed), if recorded."""
    if "optimizer_discarded" not in rows or rows["optimizer_discarded"].isna().all():
        return ""
    gone, spent = per_seed(rows, "optimizer_discarded"), per_seed(rows, "rollouts")
    return f"; the planner discarded {gone.mean():.0f} of {spent.mean():.0f} plans (mean per seed)"


#: Fig. 1 at the paper's strength (issue 21 item 3): the five landmarks of the line
#: (conf/scenario/single_robot*.yaml: the first five; the sixth lies past the target), and the
#: share of the best goal-reaching plan's sightings the trace plan must reach
LINE_LANDMARKS = (0, 1, 2, 3, 4)
STRENGTH_FRACTION = 0.75


def line_landmarks_seen(experiment: str, preset: str, artifacts: dict) -> Claim:
    """Every seed's noise-free plan sights each landmark of :data:`LINE_LANDMARKS` at least once
    (``artifacts``: seed -> ``nominal_visible``, ``pairs``).
    """
    seen, total = [], len(LINE_LANDMARKS)
    for _seed, art in sorted(artifacts.items()):
        vis, pairs = np.asarray(art["nominal_visible"], bool), np.asarray(art["pairs"], int)
        R = np.asarray(art["nominal_poses"]).shape[1]
        seen.append(sum(bool(vis[:, pairs[:, 1] == R + j].any()) for j in LINE_LANDMARKS))
    n, mean, lo, hi = t_interval(seen)
    return Claim(
        experiment,
        f"`{preset}`: the plan sees all {total} line landmarks (every seed)",
        "line landmarks the noise-free plan sights at least once",
        n,
        mean,
        lo,
        hi,
        _every(all(v == total for v in seen), n, len(artifacts)),
        f"{n} seeds; fewest {min(seen) if seen else 'n/a'} of {total}",
    )


def sightings_of_best(df, experiment: str, preset: str, reference: str) -> Claim:
    """Every seed's plan makes at least :data:`STRENGTH_FRACTION` of the landmark sightings of
    the best goal-reaching plan found for the same seed (variant ``reference``: cem at 10x the
    budget; a reference that misses the goal by :data:`GOAL_TOLERANCE` is left out).
    """
    ref = select(df, preset, reference)
    reaches = per_seed(ref, "final_goal_error") < GOAL_TOLERANCE
    a, b = paired(
        per_seed(select(df, preset, ""), "landmark_sightings"),
        per_seed(ref, "landmark_sightings")[reaches],
    )
    ratio = (a / b).replace([np.inf, -np.inf], np.nan).dropna()
    n, mean, lo, hi = t_interval(ratio)
    return Claim(
        experiment,
        f"`{preset}`: the plan makes >= {STRENGTH_FRACTION:.0%} of the sightings of the "
        f"best plan found ({reference}, goal reached; every seed)",
        f"landmark_sightings / landmark_sightings({reference}) per seed",
        n,
        mean,
        lo,
        hi,
        _every(bool((ratio >= STRENGTH_FRACTION).all()), n, len(ref)),
        f"{n} seeds; lowest {_fmt(ratio.min() if n else math.nan)}; the reference makes "
        f"{_fmt(b.mean() if len(b) else math.nan)} sightings per run",
    )


# ---------------------------------------------------------------------------------------------
# paired comparisons of two conditions on the same seeds


def _compare(
    df,
    experiment,
    base,
    treat,
    column,
    transform,
    threshold,
    null,
    direction,
    claim,
    quantity,
    base_variant=None,
    treat_variant=None,
) -> Claim:
    """Generic paired claim. ``transform(a, b)`` gives the per-seed quantity; it must reach
    ``threshold`` in ``direction`` (+1: at least, -1: at most) with the interval beyond ``null``.
    """
    a_rows, b_rows = select(df, base, base_variant), select(df, treat, treat_variant)
    a, b = paired(per_seed(a_rows, column), per_seed(b_rows, column))
    with np.errstate(divide="ignore", invalid="ignore"):
        values = transform(a.to_numpy(float), b.to_numpy(float))
    n, mean, lo, hi = t_interval(values)
    if n < 2:
        holds = None
    elif direction > 0:
        holds = bool(mean >= threshold and lo > null)
    else:
        holds = bool(mean <= threshold and hi < null)
    detail = (
        f"paired over {n} seeds; {base}{'/' + base_variant if base_variant else ''} mean "
        f"{_fmt(np.nanmean(a) if len(a) else math.nan)}, "
        f"{treat}{'/' + treat_variant if treat_variant else ''} mean "
        f"{_fmt(np.nanmean(b) if len(b) else math.nan)}"
    )
    if n < 2:
        detail += "; undetermined: fewer than 2 paired seeds"
    return Claim(experiment, claim, quantity, n, mean, lo, hi, holds, detail)


def ratio_at_least(df, experiment, base, treat, column, factor, what) -> Claim:
    """``mean(treat) >= factor * mean(base)`` on paired seeds.

    A per-seed ratio is undefined where the base is 0 (the ``w = 0`` plan may see no landmark),
    so the quantity is the per-seed excess ``treat - factor * base``: its mean is >= 0 exactly
    when the ratio of the means reaches ``factor``. The claim holds when that mean is >= 0 and
    the interval of the plain paired difference ``treat - base`` is above 0.
    """
    c = _compare(
        df,
        experiment,
        base,
        treat,
        column,
        lambda a, b: b - factor * a,
        0.0,
        -np.inf,
        +1,
        f"with the trace term >= {factor}x the {what}",
        f"{column}(`{treat}`) - {factor} x {column}(`{base}`) per seed",
    )
    a, b = paired(per_seed(select(df, base), column), per_seed(select(df, treat), column))
    n, _, lo, _ = t_interval(b.to_numpy(float) - a.to_numpy(float))
    ratio = (
        math.nan
        if not n
        else (
            float(b.mean() / a.mean()) if a.mean() > 0 else (math.inf if b.mean() > 0 else math.nan)
        )
    )
    c.detail += f"; ratio of the means {_fmt(ratio)}"
    if c.holds is not None:
        c.holds = bool(c.holds and lo > 0)
    return c


def reduction_at_least(df, experiment, base, treat, column, fraction, what) -> Claim:
    return _compare(
        df,
        experiment,
        base,
        treat,
        column,
        lambda a, b: 1 - b / a,
        fraction,
        0.0,
        +1,
        f"with the trace term >= {fraction:.0%} lower {what}",
        f"1 - {column}(`{treat}`) / {column}(`{base}`) per seed",
    )


def lower(df, experiment, base, treat, column, what, **variants) -> Claim:
    return _compare(
        df,
        experiment,
        base,
        treat,
        column,
        lambda a, b: b - a,
        0.0,
        0.0,
        -1,
        f"with the trace term a lower {what}",
        f"{column}(`{treat}`) - {column}(`{base}`) per seed",
        **variants,
    )


def higher(df, experiment, base, treat, column, what, **variants) -> Claim:
    return _compare(
        df,
        experiment,
        base,
        treat,
        column,
        lambda a, b: b - a,
        0.0,
        0.0,
        +1,
        f"with the trace term a larger {what}",
        f"{column}(`{treat}`) - {column}(`{base}`) per seed",
        **variants,
    )


# ---------------------------------------------------------------------------------------------
# filter consistency


def nees_band(runs: int, dof: int) -> tuple[float, float]:
    """Band of the mean of ``runs`` independent chi2_dof variables (the sweep report's
    :func:`activeslam.reporting.report.nees_band`).
    """
    return report_nees_band(dof, runs)


#: the results column of the evaluation noise seed (absent from the study's results table: the
#: study never sets it, so every job runs on conf/config.yaml's one ``evaluation.seed``)
EVALUATION_SEED_COLUMN = "cfg.evaluation.seed"


def independent_runs(rows: pd.DataFrame) -> int:
    """Independent noise draws among the rows' Monte Carlo runs.

    A job's M evaluation runs are drawn from the pair (``evaluation.seed``, ``seed``)
    (:func:`activeslam.planning.evaluation.evaluation_seed`): rows of different seeds hold
    independent draws, while rows that share both (the same seed run twice, or by another
    method) execute on the *same* M draws and, where their plans coincide, report the same
    number. So the draws are
    counted once per distinct pair (the largest ``evaluation_runs`` among its rows); a missing
    evaluation-seed column means the one configured seed.
    """
    runs = rows["evaluation_runs"].astype(int)
    eval_seed = (
        pd.to_numeric(rows[EVALUATION_SEED_COLUMN], errors="coerce").fillna(-1)
        if EVALUATION_SEED_COLUMN in rows
        else pd.Series(-1, index=rows.index)
    )
    seed = (
        pd.to_numeric(rows["seed"], errors="coerce").fillna(-1)
        if "seed" in rows
        else pd.Series(-1, index=rows.index)
    )
    draws = pd.DataFrame(
        {"eval": eval_seed.to_numpy(), "seed": seed.to_numpy(), "runs": runs.to_numpy()}
    )
    return int(draws.groupby(["eval", "seed"])["runs"].max().sum())


def nees_consistent(df, experiment: str, preset: str) -> Claim:
    """Mean terminal NEES over the seeds' Monte Carlo runs inside its chi-square band.

    Each row's ``nees`` is the mean over ``evaluation_runs`` = M runs of the terminal full-state
    NEES (``nees_dof`` = n, robots and landmarks). For a consistent filter a mean of m
    *independent* chi2_n variables lies in ``chi2.ppf([0.025, 0.975], m*n) / m``. The pooled
    mean over the S seeds is compared with the band of the m independent draws the rows hold
    (:func:`independent_runs`: m = S*M, since each seed draws its own evaluation noise). (When
    every seed shared one noise stream, seeds that ended in the same plan reported the same NEES,
    and a band for S*M runs was S^(1/2) times too narrow for what was one M-run mean.) The
    detail also gives the fraction of seeds inside their own M-run band (about 95% expected).
    """
    rows = ok_rows(select(df, preset))
    cols = ["nees", "nees_dof", "evaluation_runs"]
    if rows.empty or any(c not in rows for c in cols):
        return Claim(
            experiment,
            f"`{preset}`: the filter is consistent (NEES in its chi2 band)",
            "terminal NEES",
            0,
            math.nan,
            math.nan,
            math.nan,
            None,
            "no rows",
        )
    keep = cols + [c for c in ("seed", EVALUATION_SEED_COLUMN) if c in rows]
    vals = rows[keep].apply(pd.to_numeric, errors="coerce").dropna(subset=cols)
    n, mean, lo, hi = t_interval(vals["nees"])
    if n == 0:
        return Claim(
            experiment,
            f"`{preset}`: the filter is consistent (NEES in its chi2 band)",
            "terminal NEES",
            0,
            math.nan,
            math.nan,
            math.nan,
            None,
            "no finite NEES",
        )
    dof = int(vals["nees_dof"].iloc[0])
    runs = vals["evaluation_runs"].astype(int)
    pooled = float((vals["nees"] * runs).sum() / runs.sum())
    draws = independent_runs(vals)
    band = nees_band(draws, dof)
    inside = [
        nees_band(int(m), dof)[0] <= x <= nees_band(int(m), dof)[1]
        for x, m in zip(vals["nees"], runs, strict=True)
    ]
    holds = bool(band[0] <= pooled <= band[1])
    return Claim(
        experiment,
        f"`{preset}`: the filter is consistent (NEES inside its chi2 band "
        "over the Monte Carlo runs)",
        f"terminal NEES (n = {dof} states)",
        n,
        mean,
        lo,
        hi,
        holds,
        f"pooled mean over {int(runs.sum())} runs {_fmt(pooled)}, band of "
        f"the {draws} independent noise draws they share [{_fmt(band[0])}, "
        f"{_fmt(band[1])}]; {np.mean(inside):.0%} of seeds inside their own band"
        + _left_out(select(df, preset), n),
    )


# ---------------------------------------------------------------------------------------------
# Fig. 10: the first robot-robot sighting


def first_contact(
    vis: np.ndarray, pairs: np.ndarray, R: int, poses=None, sensing_range: float | None = None
) -> tuple | None:
    """The first robot-robot sighting of ``vis (N+1, J)`` over ``pairs (J, 2)`` (target < ``R``:
    a robot): ``(step, the robots it involves (sorted), the robot-pair mask (J,))``, or ``None``
    when there is none after ``t_0``.

    Without a robot-robot pair (``robot_sensing: false``, the negative control of the Fig. 10
    claims) and given the robots' ``poses (N+1, R, 3)`` and the ``sensing_range``, the contact is
    the first step at which two robots are within range of each other: the sighting they would
    have made.
    """
    robot_pair = pairs[:, 1] < R
    if not robot_pair.any() and poses is not None and sensing_range is not None:
        xy = np.asarray(poses, float)[..., :2]
        near = np.linalg.norm(xy[:, :, None] - xy[:, None], axis=-1) <= sensing_range
        near &= ~np.eye(R, dtype=bool)
        steps = np.flatnonzero(near.any(axis=(1, 2)))
        if steps.size == 0 or steps[0] == 0:
            return None
        k = int(steps[0])
        return k, sorted(set(np.argwhere(near[k]).ravel().tolist())), robot_pair
    steps = np.flatnonzero(vis[:, robot_pair].any(axis=1))
    if steps.size == 0 or steps[0] == 0:
        return None
    k = int(steps[0])
    return k, sorted(set(pairs[robot_pair & vis[k]].ravel().tolist())), robot_pair


def first_mutual_drop(
    art: dict, require_blind: bool = True, sensing_range: float | None = None
) -> dict | None:
    """Drop of a landmark-blind robot's position variance at the first robot-robot sighting.

    From the noise-free record of the plan: ``nominal_visible[k, j]`` is the sighting of pair
    ``pairs[j] = (observer, target)`` taken at step k (target < R: a robot), and
    ``nominal_pose_var[k]`` the variance after it. At the first step k with a robot-robot
    sighting, each robot of the sighting pairs that saw no landmark at any step before k
    (as observer) is "blind"; its drop is ``1 - P(k) / P(k-1)`` with P = var_x + var_y.
    Returns ``{"drop", "robot", "step"}`` (mean drop over the blind robots), or ``None`` when
    there is no robot-robot sighting or every robot saw a landmark first.
    ``require_blind=False``: the robot of the sighting with the larger position variance just
    before it, whatever it saw (a reported companion of the claim when no robot is blind).
    ``sensing_range``: :func:`first_contact`'s (a contact without robot-robot measurements).
    """
    vis = np.asarray(art["nominal_visible"], bool)
    pairs = np.asarray(art["pairs"], int).reshape(-1, 2)
    var = np.asarray(art["nominal_pose_var"], float)
    contact = first_contact(vis, pairs, var.shape[1], art.get("nominal_poses"), sensing_range)
    if contact is None:
        return None
    k, involved, robot_pair = contact
    drops, robots = [], []
    if not require_blind:
        r = max(involved, key=lambda i: var[k - 1, i, :2].sum())
        return {
            "drop": float(1 - var[k, r, :2].sum() / var[k - 1, r, :2].sum()),
            "robot": [r],
            "step": k,
        }
    for r in involved:
        landmark_cols = (pairs[:, 0] == r) & ~robot_pair
        if vis[:k, landmark_cols].any():
            continue
        before, after = var[k - 1, r, :2].sum(), var[k, r, :2].sum()
        drops.append(1 - after / before)
        robots.append(r)
    if not drops:
        return None
    return {"drop": float(np.mean(drops)), "robot": robots, "step": k}


def sighting_drop(
    experiment: str,
    preset: str,
    artifacts: dict,
    threshold: float = SIGHTING_DROP,
    sensing_range: float | None = None,
) -> Claim:
    """``artifacts``: seed -> trajectory arrays (dict-like) of the preset's runs."""
    drops, skipped = [], 0
    for _seed, art in sorted(artifacts.items()):
        got = first_mutual_drop(art, sensing_range=sensing_range)
        if got is None:
            skipped += 1
        else:
            drops.append(got["drop"])
    n, mean, lo, hi = t_interval(drops)
    holds = None if n < 2 else bool(mean >= threshold and lo > 0)
    detail = (
        f"{skipped} of {len(artifacts)} seeds without a landmark-blind robot at a first "
        "mutual sighting"
        if skipped
        else f"{n} seeds"
    )
    if n < 2:
        detail += "; undetermined: fewer than 2 seeds measured"
    return Claim(
        experiment,
        f"`{preset}`: a robot-robot sighting sharply reduces the bound of a "
        f"robot that has seen no landmark (>= {threshold:.0%} of its position variance)",
        "1 - P(k)/P(k-1) at the first mutual sighting k, P = var_x + var_y (plan)",
        n,
        mean,
        lo,
        hi,
        holds,
        detail,
    )


def sighting_drop_any(
    experiment: str, preset: str, artifacts: dict, sensing_range: float | None = None
) -> Claim:
    """Reported companion of :func:`sighting_drop`: the drop of the less certain robot of the
    first mutual sighting, whether or not it saw a landmark before.
    """
    got = [
        first_mutual_drop(a, require_blind=False, sensing_range=sensing_range)
        for _, a in sorted(artifacts.items())
    ]
    drops = [g["drop"] for g in got if g is not None]
    n, mean, lo, hi = t_interval(drops)
    return Claim(
        experiment,
        f"`{preset}`: drop of the less certain robot's position variance at "
        "the first mutual sighting (reported)",
        "1 - P(k)/P(k-1), P = var_x + var_y (plan)",
        n,
        mean,
        lo,
        hi,
        None,
        f"{len(artifacts) - len(drops)} of {len(artifacts)} seeds without a mutual sighting",
        kind="reported",
    )


#: Fig. 10 per robot (issue 21): at the first mutual sighting the robot that has seen no
#: landmark loses at least SIGHTING_DROP of its position variance, and the robot with
#: "continuous landmark detection" less than SEEING_DROP_MAX ("not drastically reduced");
#: at the first landmark sighting after that contact both robots lose at least LATE_DROP_MIN
#: (odometry only grows a variance, so any drop is the sighting's).
SEEING_DROP_MAX = 0.2
LATE_DROP_MIN = 0.01


def robot_drops(
    visible, pairs, pose_var, poses=None, sensing_range: float | None = None
) -> dict | None:
    """Per-robot drops of one execution: ``visible (N+1, J)`` the sightings of ``pairs (J, 2)``
    (observer, target; target < R a robot), ``pose_var (N+1, R, 3)`` the variances after them.

    At the first step ``k`` with a robot-robot sighting, the *blind* robot is the one of the two
    that saw no landmark before ``k``, the *seeing* robot the other, which saw one; drops are
    ``1 - P(k) / P(k-1)`` with ``P = var_x + var_y``. ``late`` is the first step after ``k`` with
    a landmark sighting, and ``late_drops`` both robots' drops there (NaN when there is none).
    ``seeing_gap``: the steps from the seeing robot's last landmark sighting to ``k`` (1: it saw
    one at the step before). Returns ``{"step", "blind", "seeing", "blind_drop", "seeing_drop",
    "late", "late_drops", "seeing_gap"}``, or ``None`` without a mutual sighting or when the
    roles are not one blind and one seeing robot. ``poses`` (the true ones), ``sensing_range``:
    :func:`first_contact`'s.
    """
    vis = np.asarray(visible, bool)
    pairs = np.asarray(pairs, int).reshape(-1, 2)
    var = np.asarray(pose_var, float)[..., :2].sum(axis=-1)  # (N+1, R)
    contact = first_contact(vis, pairs, var.shape[1], poses, sensing_range)
    if contact is None:
        return None
    k, involved, robot_pair = contact
    saw = {r: bool(vis[:k, (pairs[:, 0] == r) & ~robot_pair].any()) for r in involved}
    blind = [r for r in involved if not saw[r]]
    seeing = [r for r in involved if saw[r]]
    if len(blind) != 1 or len(seeing) != 1:
        return None

    def drop(step: int, r: int) -> float:
        return float(1.0 - var[step, r] / var[step - 1, r])

    seen = np.flatnonzero(vis[:k, (pairs[:, 0] == seeing[0]) & ~robot_pair].any(axis=1))
    later = np.flatnonzero(vis[k + 1 :, ~robot_pair].any(axis=1))
    late = int(k + 1 + later[0]) if later.size else None
    both = (blind[0], seeing[0])
    return {
        "step": k,
        "blind": blind[0],
        "seeing": seeing[0],
        "blind_drop": drop(k, blind[0]),
        "seeing_drop": drop(k, seeing[0]),
        "late": late,
        "late_drops": tuple(drop(late, r) if late is not None else math.nan for r in both),
        "seeing_gap": int(k - seen[-1]),
    }


def fig10_per_robot(experiment: str, preset: str, runs_by_seed: dict) -> list[Claim]:
    """Fig. 10 as the paper says it, per robot, on the Monte Carlo executions.

    ``runs_by_seed``: seed -> ``{"visible" (M, N+1, J), "pose_var" (M, N+1, R, 3), "pairs",
    "true_poses" (M, N+1, R, 3), "sensing_range"}`` (the last two optional), the M noisy
    executions of the seed's plan. Per seed, each robot's drop is the mean over the
    executions that have one blind and one seeing robot at their first mutual sighting. Each
    claim is about every seed: it holds when every measured seed meets it (and at least two
    were measured), and fails when one does not.
    """
    blind, seeing, late, gaps, skipped = [], [], [], [], 0
    for _seed, runs in sorted(runs_by_seed.items()):
        poses = runs.get("true_poses", [None] * len(runs["visible"]))
        got = [
            robot_drops(v, runs["pairs"], p, x, runs.get("sensing_range"))
            for v, p, x in zip(runs["visible"], runs["pose_var"], poses, strict=True)
        ]
        got = [g for g in got if g is not None]
        skipped += len(runs["visible"]) - len(got)
        if not got:
            continue
        blind.append(np.mean([g["blind_drop"] for g in got]))
        seeing.append(np.mean([g["seeing_drop"] for g in got]))
        gaps.extend(g["seeing_gap"] for g in got)
        lates = np.array([g["late_drops"] for g in got], float)
        late.append(np.nanmean(lates, axis=0).min() if np.isfinite(lates).any() else math.nan)
    detail = f"{len(blind)} seeds; {skipped} executions without one blind and one seeing robot"
    if gaps:
        detail += (
            f"; the seeing robot's last landmark sighting before the contact: {min(gaps)} to "
            f"{max(gaps)} steps earlier (median {np.median(gaps):g})"
        )

    def every(values, ok) -> bool | None:
        finite = [v for v in values if np.isfinite(v)]
        if any(not ok(v) for v in finite):
            return False
        return True if len(finite) >= 2 else None

    where = f"`{preset}`, first mutual sighting (Monte Carlo executions)"
    rows = [
        (
            f"{where}: the robot that has seen no landmark loses >= {SIGHTING_DROP:.0%} of its "
            "position variance",
            "blind robot's 1 - P(k)/P(k-1), every seed",
            blind,
            lambda v: v >= SIGHTING_DROP,
        ),
        (
            f"{where}: the robot with landmark detection is not drastically reduced (< "
            f"{SEEING_DROP_MAX:.0%})",
            "seeing robot's 1 - P(k)/P(k-1), every seed",
            seeing,
            lambda v: v < SEEING_DROP_MAX,
        ),
        (
            f"`{preset}`: at the first landmark seen after the contact both robots' variance "
            f"drops (>= {LATE_DROP_MIN:.0%} each)",
            "the smaller of the two robots' drops, every seed",
            late,
            lambda v: v >= LATE_DROP_MIN,
        ),
    ]
    out = []
    for claim, quantity, values, ok in rows:
        n, mean, lo, hi = t_interval(values)
        out.append(Claim(experiment, claim, quantity, n, mean, lo, hi, every(values, ok), detail))
    return out


#: consistency through the trajectory (issue 21 item 6): the share of steps whose error lies
#: inside 3 sigma, per robot and pose state. A consistent Gaussian estimate keeps 99.73% inside;
#: decided here: at least 99%, for the errors' non-Gaussian tails and their time correlation.
INSIDE_3SIGMA_MIN = 0.99


def inside_three_sigma(true_poses, est_poses, pose_var) -> np.ndarray:
    """Share ``(R, 3)`` of the executions' steps (``t_1 .. t_N``, all executions) whose error
    (x, y, heading wrapped) lies inside 3 sigma of its own variance, per robot and pose state;
    arrays ``(M, N+1, R, 3)``.
    """
    err = np.asarray(true_poses, float) - np.asarray(est_poses, float)
    err[..., 2] = (err[..., 2] + np.pi) % (2 * np.pi) - np.pi
    bound = 3.0 * np.sqrt(np.clip(np.asarray(pose_var, float), 0.0, None))
    return np.mean(np.abs(err[:, 1:]) <= bound[:, 1:], axis=(0, 1))


def consistent_through_trajectory(experiment: str, preset: str, runs_by_seed: dict) -> Claim:
    """Every seed's executions keep at least :data:`INSIDE_3SIGMA_MIN` of the steps inside
    3 sigma for every robot and pose state (the worst robot-state share per seed).
    ``runs_by_seed``: seed -> ``{"true_poses", "est_poses", "pose_var"}`` ``(M, N+1, R, 3)``.
    """
    worst, where = [], []
    for _seed, runs in sorted(runs_by_seed.items()):
        share = inside_three_sigma(runs["true_poses"], runs["est_poses"], runs["pose_var"])
        r, i = np.unravel_index(int(np.argmin(share)), share.shape)
        worst.append(float(share[r, i]))
        where.append(f"robot {r + 1} {('x', 'y', 'heading')[i]}")
    n, mean, lo, hi = t_interval(worst)
    bad = [v for v in worst if v < INSIDE_3SIGMA_MIN]
    holds = False if bad else (True if n >= 1 else None)
    detail = f"{n} seeds; lowest {min(worst):.4f} ({where[int(np.argmin(worst))]})" if n else ""
    return Claim(
        experiment,
        f"`{preset}`: the estimate is consistent through the trajectory: every robot pose "
        f"state's error inside 3 sigma on >= {INSIDE_3SIGMA_MIN:.0%} of the steps (Monte Carlo "
        "executions, every seed)",
        "share of steps inside 3 sigma, worst robot and state per seed",
        n,
        mean,
        lo,
        hi,
        holds,
        detail,
    )


def pose_nees(true_poses, est_poses, pose_cov) -> np.ndarray:
    """``(M, N, R)`` NEES of each robot pose ``(x, y, heading)`` at steps ``t_1 .. t_N``:
    ``e^T P^-1 e`` with ``e`` the error (heading wrapped) and ``P`` the robot's 3x3 block;
    arrays ``(M, N+1, R, 3)`` and ``(M, N+1, R, 3, 3)``. Its expectation is 3 for a consistent
    filter.
    """
    err = np.asarray(true_poses, float) - np.asarray(est_poses, float)
    err[..., 2] = (err[..., 2] + np.pi) % (2 * np.pi) - np.pi
    e = err[:, 1:]
    solved = np.linalg.solve(np.asarray(pose_cov, float)[:, 1:], e[..., None])[..., 0]
    return np.einsum("mkri,mkri->mkr", e, solved)


def nees_through_trajectory(experiment: str, preset: str, runs_by_seed: dict) -> Claim:
    """Issue 21 item 6: per robot pose, the NEES averaged over the M executions at each step
    (ANEES_k), then over the steps, lies inside the 95% band of an M-execution average of
    chi2_3 variables, on every seed and for every robot. The band is one step's: the time average
    is far less variable than one step's average, so a filter that is off by a constant factor
    leaves it (an underestimated noise, the negative control, does). ``detail`` reports the share
    of steps whose ANEES_k lies inside the band (95% expected). ``runs_by_seed``: seed ->
    ``{"true_poses", "est_poses", "pose_cov"}``.
    """
    means, inside, bad, measured = [], [], 0, 0
    for _seed, runs in sorted(runs_by_seed.items()):
        if runs.get("pose_cov") is None:
            continue
        measured += 1
        per_step = pose_nees(runs["true_poses"], runs["est_poses"], runs["pose_cov"]).mean(axis=0)
        lo, hi = nees_band(len(runs["true_poses"]), 3)
        average = per_step.mean(axis=0)  # (R,)
        worst = average[int(np.argmax(np.abs(np.log(average / 3.0))))]
        means.append(float(worst))
        inside.append(float(np.mean((per_step >= lo) & (per_step <= hi))))
        bad += int(np.any((average < lo) | (average > hi)))
    n, mean, lo_ci, hi_ci = t_interval(means)
    holds = None if measured == 0 else (bad == 0)
    detail = (
        f"{measured} seeds; {bad} with a robot outside the band; steps inside the band "
        f"{np.mean(inside):.1%} on average (95% expected)"
        if measured
        else "no seed recorded the pose covariances"
    )
    return Claim(
        experiment,
        f"`{preset}`: the filter is consistent through the trajectory: each robot pose's NEES "
        "averaged over the executions and the steps lies inside its chi2 band (every seed)",
        "time-averaged ANEES of the robot pose furthest from 3, per seed (3 dof)",
        n,
        mean,
        lo_ci,
        hi_ci,
        holds,
        detail,
    )


# ---------------------------------------------------------------------------------------------
# cost comparison


def cost_comparison(df, experiment: str, preset: str) -> list[Claim]:
    """Terminal trace against information gain on one scenario (same preset, same seeds).

    The paper's Discussion warns that information gain may reward a few large reductions; the
    claim tested is that terminal trace ends with the lower final trace. Sightings and goal
    error are reported as paired differences with no verdict.
    """
    tt, ig = "terminal_trace", "information_gain"
    out = [
        _compare(
            df,
            experiment,
            preset,
            preset,
            "final_trace",
            lambda a, b: b - a,
            0.0,
            0.0,
            +1,
            f"`{preset}`: terminal trace ends with a lower final trace than information gain",
            "final_trace(IG) - final_trace(TT) per seed",
            base_variant=tt,
            treat_variant=ig,
        )
    ]
    for column, what in (
        ("landmark_sightings", "landmark sightings"),
        ("final_goal_error", "final goal error [m]"),
    ):
        c = _compare(
            df,
            experiment,
            preset,
            preset,
            column,
            lambda a, b: b - a,
            0.0,
            0.0,
            +1,
            f"`{preset}`: {what}, information gain against terminal trace (reported)",
            f"{column}(IG) - {column}(TT) per seed",
            base_variant=tt,
            treat_variant=ig,
        )
        c.holds, c.kind = None, "reported"
        out.append(c)
    return out


#: the information-gain breakdown (issue 21 item 7): a reduction is an update that lowers the
#: trace by more than this share of the prior's trace (smaller ones are round-off); the share of
#: the gain that the TOP_REDUCTIONS largest reductions make; a step whose sensors see at least
#: DENSE_VIEW landmarks at once is in a dense region (the paper's "high landmark density")
REDUCTION_TOL = 1e-9
TOP_REDUCTIONS = 5
DENSE_VIEW = 2


def gain_summary(parts: dict, trace_0: float) -> dict:
    """One plan's information gain broken down: ``gain`` (the summed reductions, <= 0),
    ``growth``, ``reductions`` (how many updates lowered the trace), ``top_share`` (the share of
    the gain in the :data:`TOP_REDUCTIONS` largest), ``dense_share`` (the share of its landmark
    sightings made seeing at least :data:`DENSE_VIEW` landmarks at once).
    """
    red = -np.asarray(parts["reduction"], float)
    red = red[red > REDUCTION_TOL * max(trace_0, 0.0)]
    sightings, view = np.asarray(parts["sightings"]), np.asarray(parts["in_view"])
    total = float(red.sum())
    return {
        "gain": -total,
        "growth": float(np.sum(parts["growth"])),
        "reductions": int(red.size),
        "top_share": float(np.sort(red)[::-1][:TOP_REDUCTIONS].sum() / total)
        if total
        else math.nan,
        "dense_share": (
            float(sightings[view >= DENSE_VIEW].sum() / sightings.sum())
            if sightings.sum()
            else math.nan
        ),
        "trace_T": float(parts["trace_T"]),
    }


def information_gain_pathology(experiment: str, preset: str, pairs: dict) -> list[Claim]:
    """The pathology the paper's Discussion warns of, measured on the noise-free plans.

    ``pairs``: seed -> ``{"tt": parts, "ig": parts}``, each plan's step-by-step trace changes
    (``growth``, ``reduction``, ``in_view``, ``sightings``, ``trace_T``, as
    ``studies/paper/report.py``'s ``gain_parts``) and its cost under both objectives
    (``cost_tt``, ``cost_ig``). The pathology shows where the information-gain plan gathers
    the larger information gain (summed reductions) **and** ends with the larger terminal trace
    (paired over seeds, both intervals clear of 0). Whether the objective prefers that plan, or
    its search failed, is the sign of ``cost_ig(IG plan) - cost_ig(TT plan)``. The reductions'
    number and concentration and the dense-region sightings are reported.
    """
    rows = []
    for _seed, both in sorted(pairs.items()):
        trace_0 = float(
            both["tt"]["trace_T"] - np.sum(both["tt"]["growth"]) - np.sum(both["tt"]["reduction"])
        )
        tt, ig = gain_summary(both["tt"], trace_0), gain_summary(both["ig"], trace_0)
        rows.append(
            {
                "more_gain": tt["gain"] - ig["gain"],  # > 0: the IG plan reduces more
                "more_trace": ig["trace_T"] - tt["trace_T"],
                "prefers": both["ig"]["cost_ig"] - both["tt"]["cost_ig"],
                "tt_prefers": both["tt"]["cost_tt"] - both["ig"]["cost_tt"],
                **{f"tt_{k}": v for k, v in tt.items()},
                **{f"ig_{k}": v for k, v in ig.items()},
            }
        )
    t = pd.DataFrame(rows)
    if t.empty:
        return []
    where = f"`{preset}`, information gain against terminal trace (noise-free plans)"
    n, mean, lo, hi = t_interval(t["more_trace"])
    gn, gmean, glo, ghi = t_interval(t["more_gain"])
    shown = None if n < 2 else bool(lo > 0 and glo > 0)
    out = [
        Claim(
            experiment,
            f"{where}: the pathology shows: the information-gain plan gathers the larger "
            "information gain and ends with the larger terminal trace",
            "trace_T(IG plan) - trace_T(TT plan) per seed",
            n,
            mean,
            lo,
            hi,
            shown,
            f"summed reductions, IG plan minus TT plan: {_fmt(gmean)} [{_fmt(glo)}, {_fmt(ghi)}]; "
            f"{int(((t['more_trace'] > 0) & (t['more_gain'] > 0)).sum())} of {n} seeds show both",
        )
    ]
    n, mean, lo, hi = t_interval(t["prefers"])
    failed = int((t["prefers"] > 0).sum())
    out.append(
        Claim(
            experiment,
            f"{where}: information gain's own objective prefers its plan (the pathology is the "
            "objective's, not a failed search)",
            "cost_IG(IG plan) - cost_IG(TT plan) per seed",
            n,
            mean,
            lo,
            hi,
            None if n < 2 else bool(hi < 0),
            f"the IG search failed (the TT plan scores lower under IG's objective) on {failed} of "
            f"{n} seeds; under the trace objective cost_TT(TT plan) - cost_TT(IG plan) = "
            f"{_fmt(t['tt_prefers'].mean())}",
        )
    )
    for key, what in (
        ("reductions", "updates that lower the trace"),
        ("top_share", f"share of the gain in the {TOP_REDUCTIONS} largest reductions"),
        ("dense_share", f"share of landmark sightings made seeing >= {DENSE_VIEW} landmarks"),
    ):
        diff = t[f"ig_{key}"] - t[f"tt_{key}"]
        n, mean, lo, hi = t_interval(diff)
        out.append(
            Claim(
                experiment,
                f"{where}: {what} (reported)",
                f"{key}(IG plan) - {key}(TT plan) per seed",
                n,
                mean,
                lo,
                hi,
                None,
                f"IG plan {_fmt(t[f'ig_{key}'].mean())}, TT plan {_fmt(t[f'tt_{key}'].mean())} "
                "(means over seeds)",
                kind="reported",
            )
        )
    return out


# ---------------------------------------------------------------------------------------------
# optimizers against random at equal budget


def best_known(df: pd.DataFrame, preset: str) -> pd.Series:
    """Per seed, the lowest Monte Carlo cost any run of the preset found (every method, every
    budget, the references at ten times the budget included).
    """
    rows = ok_rows(select(df, preset))
    cost = pd.to_numeric(rows["cost_total"], errors="coerce")
    return cost.groupby(rows["seed"].astype(int).to_numpy()).min()


def gap_closed(random_cost, method_cost, best_cost) -> np.ndarray:
    """``(c_random - c_method) / (c_random - c_best)`` per seed; NaN where there is no gap
    (:func:`activeslam.reporting.profiles.gap_closed`, with random's cost as the floor).
    """
    return profiles.gap_closed(random_cost, method_cost, best_cost)


def optimizer_vs_random(
    df, experiment: str, preset: str, method: str, random: str = "random"
) -> list[Claim]:
    """Two claims for one method on one preset at equal budget (variants without ``_x``)."""
    rows = select(df, preset)
    m_rows, r_rows = select(rows, preset, method), select(rows, preset, random)
    diff = _compare(
        df,
        experiment,
        preset,
        preset,
        "cost_total",
        lambda a, b: b - a,
        0.0,
        0.0,
        -1,
        f"`{preset}`: {method} beats random at equal budget (lower mean cost)",
        f"cost_total({method}) - cost_total({random}) per seed",
        base_variant=random,
        treat_variant=method,
    )
    best = best_known(df, preset)
    m, r = paired(per_seed(m_rows, "cost_total"), per_seed(r_rows, "cost_total"))
    seeds = m.index.intersection(best.index)
    values = gap_closed(r.loc[seeds], m.loc[seeds], best.loc[seeds])
    n, mean, lo, hi = t_interval(values)
    holds = None if n < 2 else bool(mean >= GAP_FRACTION)
    no_gap = int(np.sum(~np.isfinite(values)))
    detail = f"{n} seeds" + (
        f"; {no_gap} seeds with no gap (random already best) left out" if no_gap else ""
    )
    if n < 2:
        detail += "; undetermined: fewer than 2 seeds"
    gap = Claim(
        experiment,
        f"`{preset}`: {method} closes >= {GAP_FRACTION:.0%} of the gap "
        "between random and the best known plan",
        "(c_random - c_method) / (c_random - c_best) per seed",
        n,
        mean,
        lo,
        hi,
        holds,
        detail,
    )
    return [diff, gap]


def claims_table(claims: list[Claim]) -> pd.DataFrame:
    return pd.DataFrame([c.as_dict() for c in claims])
