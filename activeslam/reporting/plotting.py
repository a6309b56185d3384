"""Figures in the paper's style (Figs. 1-11), drawn with matplotlib's non-interactive backend.

The figures are drawn on bare :class:`matplotlib.figure.Figure` objects with an Agg canvas
(pyplot is never imported: no global state, nothing to close). The three figures every run
writes get fixed margins instead of an automatic layout pass (see :func:`_fixed_margins`).

* :func:`plot_plan`: sampled plans faint (orange / magenta per robot), the chosen plan bold (blue /
  green), wider where the robots see each other, landmarks with dotted sensing circles, targets,
  starts and obstacles (red dashed safety circle).
* :func:`plot_errors`: estimation error (blue) against the 3-sigma bounds (red) of x, y, phi for
  each robot (Figs. 3-5), from one noisy execution of the plan.
* :func:`plot_trace`: trace of the covariance over time.
* :func:`plot_overlay`: several runs' plans on one map, one colour per compared setting (the
  report's plan overlays, :mod:`activeslam.reporting.report`); :func:`draw_map` is the map both
  share.
* :func:`plot_plan_overlay`: compared conditions' plans on one map, each with its own faint
  lines and its robot-robot sightings drawn wider (the paper study's Figs. 1, 6, 7, 9, 11);
  :func:`plot_bounds`: the 3-sigma bound of each robot state over time with the first mutual
  sighting marked (Fig. 10). Both take ``trajectory.npz`` arrays, not a Scenario.
"""

from __future__ import annotations

import textwrap
import weakref
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib
import numpy as np

matplotlib.use(
    "Agg"
)  # for the modules that draw with pyplot (activeslam.reporting.report, studies/)
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from numpy.typing import ArrayLike

from activeslam.core.linalg import wrap_angle

if TYPE_CHECKING:
    from matplotlib.axes import Axes

SAMPLE_COLORS = ("tab:orange", "m", "tab:olive", "tab:cyan")
BEST_COLORS = ("tab:blue", "tab:green", "tab:purple", "tab:brown")


def _color(palette: Sequence[str], r: int) -> str:
    return palette[r % len(palette)]


# the axes: one Axes, or an array of them (matplotlib's subplots types them as Any)
def _subplots(nrows: int = 1, ncols: int = 1, **kwargs: Any) -> tuple[Figure, Any]:
    """``(fig, axes)`` on a bare Agg canvas: no pyplot (not imported, no global figure
    registry, nothing to close), which is all a non-interactive figure needs.
    """
    figure_kw = {k: kwargs.pop(k) for k in ("figsize", "layout") if k in kwargs}
    fig = Figure(**figure_kw)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def _fixed_margins(
    fig: Figure,
    title_lines: int,
    title_pt: float,
    left: float,
    bottom: float,
    right: float = 0.97,
    extra_top_pt: float = 8.0,
    **space: float,
) -> None:
    """Fixed subplot margins, with room at the top for ``title_lines`` lines of ``title_pt``.

    Used instead of ``tight_layout`` / constrained layout on the figures every run writes:
    those measure every text's extent (a full text layout pass) before drawing, which cost about
    as much as drawing the figure itself; the layout of these figures is known in advance.
    """
    height_pt = fig.get_figheight() * 72.0
    top = 1.0 - (title_lines * 1.25 * title_pt + extra_top_pt) / height_pt
    fig.subplots_adjust(left=left, right=right, bottom=bottom, top=top, **space)
    _FIXED.add(fig)


#: figures laid out by :func:`_fixed_margins` (``_save`` leaves their layout alone)
_FIXED: weakref.WeakSet = weakref.WeakSet()


def plot_plan(
    path: Path,
    scenario: Any,  # a model Scenario (reporting imports only core, so it is not named here)
    best_poses: np.ndarray,
    sample_poses: np.ndarray | None,
    mutual: np.ndarray | None,
    title: str = "",
) -> Path:
    """Plan figure.

    Args:
        best_poses: ``(N+1, R, 3)`` poses of the chosen plan (noise-free).
        sample_poses: ``(S, N+1, R, 3)`` sampled plans from the optimizer, or ``None``.
        mutual: ``(N+1,)`` bool, steps where the robots see each other, or ``None``.
    """
    fig, ax = _subplots(figsize=(6.5, 6.5))
    R = best_poses.shape[1]
    if sample_poses is not None:
        for r in range(R):  # one collection per robot: one artist, not one per sampled plan
            ax.add_collection(
                LineCollection(
                    list(sample_poses[:, :, r, :2]),
                    colors=_color(SAMPLE_COLORS, r),
                    linewidths=0.5,
                    alpha=0.25,
                    zorder=1,
                )
            )
    obstacles = np.array([[*o.center, o.radius] for o in scenario.obstacle_list]).reshape(-1, 3)
    draw_map(ax, scenario.landmarks, scenario.sensing_range, obstacles)
    for r in range(R):
        c = _color(BEST_COLORS, r)
        ax.plot(
            best_poses[:, r, 0],
            best_poses[:, r, 1],
            color=c,
            lw=2,
            zorder=5,
            label=f"robot {r + 1} plan",
        )
        if mutual is not None and R > 1 and mutual.any():
            seen = np.where(mutual, best_poses[:, r, 1], np.nan)
            ax.plot(
                best_poses[:, r, 0],
                seen,
                color=c,
                lw=5,
                alpha=0.8,
                zorder=6,
                label="robots see each other" if r == 0 else None,
            )
        ax.plot(*scenario.starts[r, :2], "o", color=c, ms=7, zorder=7)
        ax.plot(
            *scenario.targets[r], "X", color=c, mec="k", ms=11, zorder=7, label=f"target {r + 1}"
        )
    _finish_map(ax, title)
    ax.autoscale_view()  # a collection does not update the data limits by itself
    _fixed_margins(fig, ax.get_title().count("\n") + 1, 9, left=0.1, bottom=0.07)
    return _save(fig, path)


def draw_map(
    ax: Axes, landmarks: ArrayLike, sensing_range: float | None, obstacles: ArrayLike
) -> None:
    """The scenario's fixed map on ``ax``: landmarks (black stars) with their dotted sensing
    circles (radius ``sensing_range``; ``None``: no circles), and each obstacle's safety circle
    (red dashed) with its centre.

    Args:
        landmarks: ``(L, 2)`` positions.
        obstacles: ``(k, 3)`` rows ``[cx, cy, radius]`` (the layout ``trajectory.npz`` stores).
    """
    landmarks = np.asarray(landmarks, float).reshape(-1, 2)
    if sensing_range is not None and np.isfinite(sensing_range):
        for lm in landmarks:
            ax.add_patch(
                Circle(lm, sensing_range, fill=False, ls=":", lw=0.8, color="0.4", zorder=2)
            )
    if len(landmarks):
        ax.plot(*landmarks.T, "k*", ms=8, label="landmarks", zorder=4)
    for o, (cx, cy, radius) in enumerate(np.asarray(obstacles, float).reshape(-1, 3)):
        ax.add_patch(
            Circle(
                (cx, cy),
                radius,
                fill=False,
                ls="--",
                lw=1.5,
                color="r",
                zorder=3,
                label="obstacle (safety circle)" if o == 0 else None,
            )
        )
        ax.plot(cx, cy, "r+", ms=8)


def _finish_map(ax: Axes, title: str) -> None:
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(wrap_title(title, ax.figure, 9), fontsize=9)
    ax.legend(loc="best", fontsize=7)
    ax.grid(alpha=0.3)


def plot_overlay(
    path: Path,
    landmarks: np.ndarray,
    sensing_range: float | None,
    obstacles: np.ndarray,
    starts: np.ndarray,
    targets: np.ndarray,
    plans: list,
    title: str = "",
) -> Path:
    """Several runs' plans on one map (the paper's Fig. 1: one colour per compared setting).

    Args:
        starts: ``(R, 3)`` start poses; targets: ``(R, 2)``.
        plans: ``(label, color, poses_list, best_index)`` per level: ``poses_list`` the
            noise-free ``(N+1, R, 3)`` poses of that level's runs; the run at ``best_index``
            (its lowest cost) is drawn bold, the others thin, so the spread over seeds shows.
    """
    fig, ax = _subplots(figsize=(6.5, 6.5))
    draw_map(ax, landmarks, sensing_range, obstacles)
    for label, color, poses_list, best in plans:
        for i, poses in enumerate(poses_list):
            bold = i == best
            for r in range(poses.shape[1]):
                ax.plot(
                    poses[:, r, 0],
                    poses[:, r, 1],
                    color=color,
                    lw=2.2 if bold else 0.8,
                    alpha=1.0 if bold else 0.45,
                    zorder=6 if bold else 5,
                    label=label if bold and r == 0 else None,
                )
    starts = np.asarray(starts, float).reshape(-1, 3)
    targets = np.asarray(targets, float).reshape(-1, 2)
    for r in range(len(starts)):
        ax.plot(*starts[r, :2], "ko", ms=6, zorder=7, label="start" if r == 0 else None)
    for r in range(len(targets)):
        ax.plot(
            *targets[r],
            "X",
            color="w",
            mec="k",
            ms=11,
            zorder=7,
            label="target" if r == 0 else None,
        )
    _finish_map(ax, title)
    return _save(fig, path)


def plot_errors(
    path: Path,
    times: np.ndarray,
    true_poses: np.ndarray,
    est_poses: np.ndarray,
    pose_var: np.ndarray,
    title: str = "",
) -> Path:
    """Error against 3-sigma bounds: arrays ``(N+1, R, 3)``; one column per robot."""
    R = true_poses.shape[1]
    err = true_poses - est_poses
    err[..., 2] = wrap_angle(err[..., 2])
    bound = 3 * np.sqrt(np.clip(pose_var, 0, None))
    # fixed margins reserve room for the suptitle (tight_layout ignores it), and the title is
    # wrapped to the figure's width: one robot's column is narrower than a long label
    fig, axes = _subplots(3, R, figsize=(max(4.5 * R, 6.0), 7), sharex=True, squeeze=False)
    for r in range(R):
        for i, name in enumerate(("x [m]", "y [m]", "phi [rad]")):
            ax = axes[i, r]
            ax.plot(times, err[:, r, i], color="tab:blue", lw=1, label="error")
            ax.plot(times, bound[:, r, i], color="r", lw=1, label="3-sigma")
            ax.plot(times, -bound[:, r, i], color="r", lw=1)
            ax.set_ylabel(name)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(f"robot {r + 1}")
        axes[-1, r].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7)
    text = wrap_title(title, fig, 8)
    fig.suptitle(text, fontsize=8, y=1.0 - 4.0 / (fig.get_figheight() * 72.0), va="top")
    # below the suptitle: the robot columns' titles (10 pt)
    _fixed_margins(
        fig,
        text.count("\n") + 1,
        8,
        left=0.95 / fig.get_figwidth(),
        bottom=0.07,
        right=0.98,
        extra_top_pt=28.0,
        hspace=0.12,
        wspace=0.28,
    )
    return _save(fig, path)


def plot_trace(path: Path, times: np.ndarray, trace: np.ndarray, title: str = "") -> Path:
    """Trace of the covariance over time: ``trace (N+1,)``."""
    fig, ax = _subplots(figsize=(6, 3.5))
    ax.semilogy(times, trace, color="k")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("trace(Sigma)")
    text = wrap_title(title, fig, 10)
    ax.set_title(text, fontsize=10)
    ax.grid(alpha=0.3, which="both")
    _fixed_margins(fig, text.count("\n") + 1, 10, left=0.17, bottom=0.14)
    return _save(fig, path)


def plot_replans(
    path: Path,
    scenario: Any,
    true_poses: np.ndarray,
    planned: Sequence[np.ndarray],
    beliefs: Sequence[tuple[np.ndarray, np.ndarray]],
    title: str = "",
) -> Path:
    """One closed-loop execution: the path it drove, every plan it made (the superseded ones
    faint, the last one dashed) and the belief at each replan.

    Args:
        true_poses: ``(N+1, R, 3)`` the executed (true) poses.
        planned: each plan's noise-free poses ``(n_j, R, 3)`` from where it was made, in order.
        beliefs: at each replan, the estimated poses ``(R, 3)`` and their variances ``(R, 3)``;
            drawn as 3-sigma ellipses of the position variances.
    """
    from matplotlib.patches import Ellipse

    fig, ax = _subplots(figsize=(6.5, 6.5))
    R = true_poses.shape[1]
    obstacles = np.array([[*o.center, o.radius] for o in scenario.obstacle_list]).reshape(-1, 3)
    draw_map(ax, scenario.landmarks, scenario.sensing_range, obstacles)
    for r in range(R):
        c = _color(BEST_COLORS, r)
        old = [p[:, r, :2] for p in planned[:-1]]
        if old:
            ax.add_collection(LineCollection(old, colors=c, linewidths=0.8, alpha=0.3, zorder=3))
        if planned:
            last = planned[-1][:, r]
            ax.plot(last[:, 0], last[:, 1], "--", color=c, lw=1, zorder=4)
        ax.plot(
            true_poses[:, r, 0], true_poses[:, r, 1], color=c, lw=2, zorder=5,
            label=f"robot {r + 1} executed",
        )  # fmt: skip
        for mean, var in beliefs:
            w, h = 6 * np.sqrt(np.clip(var[r, :2], 0, None))  # 3-sigma: twice 3 std
            centre = (float(mean[r, 0]), float(mean[r, 1]))
            ax.add_patch(Ellipse(centre, w, h, fill=False, ec="k", lw=0.8, zorder=6))
        ax.plot(*scenario.starts[r, :2], "o", color=c, ms=7, zorder=7)
        ax.plot(
            *scenario.targets[r], "X", color=c, mec="k", ms=11, zorder=7, label=f"target {r + 1}"
        )
    ax.plot([], [], color="0.5", alpha=0.4, label="superseded plans")
    ax.plot([], [], "--", color="0.5", label="last plan")
    ax.add_patch(Ellipse((np.nan, np.nan), 0, 0, fill=False, ec="k", label="belief at replans"))
    _finish_map(ax, title)
    ax.autoscale_view()
    _fixed_margins(fig, ax.get_title().count("\n") + 1, 9, left=0.1, bottom=0.07)
    return _save(fig, path)


def plot_over_time(
    path: Path,
    times: np.ndarray,
    runs: dict[str, tuple[np.ndarray, np.ndarray]],
    title: str = "",
) -> Path:
    """The goal error and the covariance trace over time, one line per mode.

    Args:
        runs: per label (e.g. ``"open loop"``), the distance to the goal ``(M, N+1)`` (the
            mean over the robots) and the trace ``(M, N+1)`` of M executions; their means
            are drawn (log scales: the last seconds are where the modes differ), with the band
            between the 10% and 90% quantiles of the goal distance.
    """
    fig, axes = _subplots(1, 2, figsize=(10, 3.8))
    for i, (label, (goal, trace)) in enumerate(runs.items()):
        c = _color(BEST_COLORS, i)
        axes[0].semilogy(times, goal.mean(axis=0), color=c, lw=1.5, label=label)
        lo, hi = np.quantile(goal, [0.1, 0.9], axis=0)
        axes[0].fill_between(times, lo, hi, color=c, alpha=0.15, lw=0)
        axes[1].semilogy(times, trace.mean(axis=0), color=c, lw=1.5, label=label)
    axes[0].set_ylabel("distance to the goal [m]")
    axes[1].set_ylabel("trace(Sigma)")
    for ax in axes:
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=8)
    text = wrap_title(title, fig, 9)
    fig.suptitle(text, fontsize=9, y=1.0 - 4.0 / (fig.get_figheight() * 72.0), va="top")
    _fixed_margins(fig, text.count("\n") + 1, 9, left=0.07, bottom=0.13, right=0.98, wspace=0.25)
    return _save(fig, path)


# fig: a Figure; Any, as callers pass ax.figure (typed Figure | SubFigure, and only a Figure
# has get_figwidth)
def wrap_title(title: str, fig: Any, fontsize: float) -> str:
    """``title`` broken into lines that fit the width of ``fig`` at ``fontsize`` points (an
    average glyph is about 0.6 em wide; '|' separators are preferred break points).
    """
    width_chars = max(20, int(fig.get_figwidth() * 72 / (0.6 * fontsize)) - 2)
    return textwrap.fill(title, width=width_chars, break_long_words=False)


def _save(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as a PNG, laid out by ``tight_layout`` unless it has fixed margins."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if fig not in _FIXED and fig.get_layout_engine() is None:
        fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


# ---------------------------------------------------------------------------------------------
# Array-based helpers for studies (e.g. studies/paper): they take the arrays of a
# ``trajectory.npz`` instead of a Scenario, so figures can be drawn from saved runs.


def robot_sightings_mask(visible: np.ndarray, pairs: np.ndarray, n_robots: int) -> np.ndarray:
    """``(N+1,)`` bool: steps with any robot-robot sighting (``pairs[j, 1] < n_robots``)."""
    pairs = np.asarray(pairs, int).reshape(-1, 2)
    return np.asarray(np.asarray(visible, bool)[:, pairs[:, 1] < n_robots].any(axis=1))


def plot_plan_overlay(
    path: Path,
    plans: list[dict],
    landmarks: ArrayLike,
    sensing_range: float | None,
    starts: ArrayLike,
    targets: ArrayLike,
    obstacles: ArrayLike = (),
    title: str = "",
) -> Path:
    """Several plans on one map (e.g. Fig. 1: ``w = 0`` blue, with the trace red).

    Each plan is a dict: ``poses`` ``(N+1, R, 3)``, ``color`` (one colour, or one per robot),
    ``label``, optional ``faint`` (a list of ``(N+1, R, 3)`` drawn thin and transparent in the
    same colour) and optional ``mutual`` ``(N+1,)`` bool, drawn with a wider line (Figs. 6, 7, 9).
    """
    fig, ax = _subplots(figsize=(6.5, 6.5))
    draw_map(ax, landmarks, sensing_range, obstacles)
    starts = np.asarray(starts, float).reshape(-1, 3)
    for r, target in enumerate(np.asarray(targets, float).reshape(-1, 2)):
        ax.plot(*starts[r, :2], "ko", ms=6, zorder=7, label="start" if r == 0 else None)
        ax.plot(*target, "kX", ms=10, zorder=7, label="target" if r == 0 else None)
    for plan in plans:
        poses = np.asarray(plan["poses"], float)
        R = poses.shape[1]
        colors = plan["color"] if isinstance(plan["color"], (list, tuple)) else [plan["color"]] * R
        for faint in plan.get("faint") or ():
            for r in range(R):
                ax.plot(
                    faint[:, r, 0], faint[:, r, 1], color=colors[r], lw=0.5, alpha=0.25, zorder=1
                )
        mutual = plan.get("mutual")
        for r in range(R):
            label = plan.get("label", "")
            if R > 1:
                label = f"{label} robot {r + 1}".strip()
            ax.plot(poses[:, r, 0], poses[:, r, 1], color=colors[r], lw=2, zorder=5, label=label)
            if mutual is not None and np.any(mutual):
                seen = np.where(mutual, poses[:, r, 1], np.nan)
                ax.plot(
                    poses[:, r, 0],
                    seen,
                    color=colors[r],
                    lw=6,
                    alpha=0.6,
                    zorder=6,
                    label="robots see each other" if r == 0 else None,
                )
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(wrap_title(title, fig, 9), fontsize=9)
    ax.legend(loc="best", fontsize=7)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_bounds(
    path: Path,
    times: np.ndarray,
    pose_var: np.ndarray,
    mark_time: float | None = None,
    mark_label: str = "first mutual sighting",
    title: str = "",
) -> Path:
    """3-sigma bound of each robot state against time (Fig. 10): ``pose_var (N+1, R, 3)``, one
    colour per robot, one panel per state; ``mark_time`` drawn as a vertical line.
    """
    bound = 3 * np.sqrt(np.clip(np.asarray(pose_var, float), 0, None))
    R = bound.shape[1]
    fig, axes = _subplots(3, 1, figsize=(6.5, 7), sharex=True)
    for i, name in enumerate(("3-sigma x [m]", "3-sigma y [m]", "3-sigma phi [rad]")):
        ax = axes[i]
        for r in range(R):
            ax.plot(
                times, bound[:, r, i], color=_color(BEST_COLORS, r), lw=1.5, label=f"robot {r + 1}"
            )
        if mark_time is not None:
            ax.axvline(mark_time, color="k", ls="--", lw=1, label=mark_label if i == 0 else None)
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(wrap_title(title, fig, 9), fontsize=9)
    return _save(fig, path)
