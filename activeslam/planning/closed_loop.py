"""Closed-loop execution: replan the remaining horizon from the filter's belief while executing.

The paper plans once and executes the plan open loop (``execution=open_loop``, the default:
:func:`activeslam.planning.evaluation.evaluate_plan`). In closed loop (``execution=closed_loop``)
each of the evaluation's runs executes the plan under the same wheel-speed and measurement
noise, and every ``replan_every_s`` seconds the planner re-optimises the rest of the horizon
(up to the fixed final time ``T``) from the run's **current belief**: the filter's mean and
covariance after the measurements that run actually received. The true state moves on under
the noise, the filter runs on the noisy measurements, and only the belief crosses to the planner.

How the truth is kept out. The executor (:func:`execute`) holds the true state; the replanner
(:class:`Replanner`) is handed a :class:`~activeslam.core.types.Belief` ``(1, n)`` and nothing
else of the run. It builds the replanning problem from that belief alone
(:func:`scenario_from_belief`): the scenario's start poses and its landmarks, the two things the
scenario holds that are the evaluation's truth, are replaced by the belief's mean, and the
rollouts start from the belief's mean and covariance (``PlanningProblem.initial_belief``). What
stays of the scenario is what a robot knows without measuring: targets, speeds, obstacles, the
noise model, the plan space. ``tests/test_closed_loop.py`` checks that a replan receives the
filter's estimate, and that a variant handing it the truth is caught.

The warm start (:func:`remaining_plan`). The previous plan is **re-expressed on the remaining
horizon**, not shifted: the segments that have ended are dropped, the one in progress keeps its
acceleration for the rest of its duration, the later ones are kept as they are, and the tail is
filled by splitting the *last* segment into equal pieces (its acceleration repeated) until there
are ``S`` segments again; the rotational speed starts at the plan's ``omega`` at the replan time.
The shortest segment of the replanning problem is ``min(scenario.min_duration, the shortest
remaining segment, T_rem / 2S)``, so the re-expressed plan is exact: it gives the previous plan's
controls on the rest of the horizon to round-off (``tests/test_closed_loop.py``). The search
space is centred at it (``PlanningProblem.start_plan``), so every optimizer, plug-ins included,
starts from the previous plan through the ordinary contract and, as every start's origin is
scored, never returns a plan it predicts to be worse.

Replan times are ``j * replan_every_s`` (``j >= 1``, a whole number of steps) before ``T``, with at
least ``S`` steps left (a plan needs a step per segment). A run whose believed pose lies inside
an obstacle's planning keep-out (radius + ``safety_margin``) keeps its plan: every plan from
there is infeasible. The noise is the open loop's, drawn from the same stream in the same order
(the prior draw, then each step's wheel and measurement noise), so a run's noise does not depend
on the optimizer, and a closed loop with no replan is the open loop exactly.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from activeslam.core.params import Integer, Options, ParameterError, Real, validate_fields
from activeslam.core.types import Belief
from activeslam.model.controls import PiecewiseAcceleration
from activeslam.model.scenario import Scenario
from activeslam.planning.problem import PlanningProblem
from activeslam.rollout.batch import Recording, RolloutBatch
from activeslam.rollout.simulate import simulate

__all__ = [
    "MODES",
    "ClosedLoopRun",
    "Execution",
    "ExecutionInterrupted",
    "Plan",
    "Replanner",
    "execute",
    "remaining_plan",
    "scenario_from_belief",
]

#: ``execution.mode`` values
MODES = ("open_loop", "closed_loop")
_KEY = "execution"

#: ``(problem, rng, max_rollouts) -> (theta (m,), rollouts spent)``: one optimisation, supplied by
#: the app (the optimizer of the run's config through the one runner)
Planner = Callable[[PlanningProblem, np.random.Generator, int], tuple[np.ndarray, int]]


@dataclass(frozen=True)
class Execution:
    """The ``execution`` config group, validated; every error names ``execution.<key>``.

    Args:
        mode: ``open_loop`` (the paper: plan once, execute) or ``closed_loop``.
        replan_every_s: seconds between replans (> 0, a whole number of steps); closed loop only.
        replan_rollouts: the budget of each replan, rollouts (>= 1); closed loop only.
    """

    mode: str = "open_loop"
    replan_every_s: float | None = None
    replan_rollouts: int | None = None

    _parameter_constraints: ClassVar[dict] = {
        "mode": [Options(MODES)],
        "replan_every_s": [Real(0, closed="neither"), None],
        "replan_rollouts": [Integer(1), None],
    }

    def __post_init__(self) -> None:
        try:
            validate_fields(self)
        except ParameterError as exc:
            raise exc.prefixed(_KEY) from None
        if self.closed:
            for key in ("replan_every_s", "replan_rollouts"):
                if getattr(self, key) is None:
                    raise ParameterError.because(
                        f"{_KEY}.{key}", "expected a value with execution=closed_loop, got null"
                    )

    @classmethod
    def from_config(cls, node: Mapping[str, Any] | None) -> Execution:
        """From the config's ``execution`` node (``None``: open loop)."""
        if node is None:
            return cls()
        values = dict(node)
        unknown = sorted(set(values) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(
                f"{_KEY}.{unknown[0]}: unknown key (expected mode, replan_every_s, replan_rollouts)"
            )
        return cls(**values)

    @property
    def closed(self) -> bool:
        """Whether this is the closed loop."""
        return self.mode == "closed_loop"

    def replan_steps(self, scenario: Scenario) -> list[int]:
        """The steps at which a run replans: ``j * replan_every_s / dt`` for ``j >= 1``, before
        the horizon's end with at least ``segments`` steps left (none in open loop).
        """
        if not self.closed:
            return []
        assert self.replan_every_s is not None  # checked in __post_init__
        ratio = self.replan_every_s / scenario.dt
        every = int(round(ratio))
        if every < 1 or abs(ratio - every) > 1e-9 * max(1.0, ratio):
            raise ParameterError.because(
                f"{_KEY}.replan_every_s",
                f"expected a whole number of steps of scenario.dt = {scenario.dt:g} s, got "
                f"{self.replan_every_s:g} s",
            )
        N = int(scenario.horizon_steps or 0)
        return [k for k in range(every, N, every) if N - k >= scenario.segments]


@dataclass(frozen=True)
class Plan:
    """A plan ``theta (m,)`` of ``controls_map``, beginning at step ``first_step`` of the run."""

    theta: np.ndarray
    controls_map: PiecewiseAcceleration
    first_step: int = 0

    def controls(self) -> np.ndarray:
        """``(N_plan, R, 2)`` controls from ``first_step`` to the end of the horizon."""
        return self.controls_map.controls(self.theta[None])[0]


def remaining_plan(
    plan: Plan, step: int, min_duration: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """The previous plan re-expressed on the horizon left at ``step`` (see the module docstring).

    Returns ``(durations (R, S), accelerations (R, S), min_d)``: the remaining plan's segments
    (summing to the horizon left) and the shortest segment its problem allows (at most
    ``min_duration``, at most the shortest of these segments). Its rotational speed at ``step``:
    :func:`omega_at`.
    """
    ctl = plan.controls_map
    S, R, dt = ctl.segments, ctl.n_robots, ctl.dt
    elapsed = (step - plan.first_step) * dt
    durations, acc = (a[0] for a in ctl.split(plan.theta[None]))  # (R, S) each
    left = (ctl.horizon_steps - (step - plan.first_step)) * dt
    out_d, out_a = np.empty((R, S)), np.empty((R, S))
    for r in range(R):
        ends = np.cumsum(durations[r])
        j = min(int(np.searchsorted(ends, elapsed + 1e-9, side="right")), S - 1)
        d = np.concatenate([[ends[j] - elapsed], durations[r, j + 1 :]])
        a = acc[r, j:]
        pieces = S - d.size + 1  # the last segment split into this many equal pieces
        out_d[r] = np.concatenate([d[:-1], np.full(pieces, d[-1] / pieces)])
        out_a[r] = np.concatenate([a[:-1], np.full(pieces, a[-1])])
        out_d[r, -1] = left - out_d[r, :-1].sum()  # the horizon exactly, whatever round-off
    shortest = min(float(min_duration), float(out_d.min()), left / (2 * S))
    return out_d, out_a, max(shortest, 0.0)


def omega_at(plan: Plan, step: int) -> np.ndarray:
    """``(R,)`` the plan's rotational speed ``omega(t_step)`` (eq. 29: the initial one plus the
    accelerations integrated over the steps before).
    """
    ctl = plan.controls_map
    k = step - plan.first_step
    acc = ctl.accelerations(plan.theta[None])[0, :k]  # (k, R)
    return ctl.initial_omega + acc.sum(axis=0) * ctl.dt


def theta_of(durations: np.ndarray, accelerations: np.ndarray, min_duration: float) -> np.ndarray:
    """The plan ``theta (m,)`` (eq. 29, stick-breaking fractions) of segment ``durations`` and
    ``accelerations`` ``(R, S)`` that sum, per robot, to the horizon.
    """
    R, S = durations.shape
    out = []
    for r in range(R):
        free = np.maximum(durations[r] - min_duration, 0.0)
        left = free.sum() - np.concatenate([[0.0], np.cumsum(free[:-1])])
        with np.errstate(divide="ignore", invalid="ignore"):
            fractions = np.where(left[: S - 1] > 0, free[: S - 1] / left[: S - 1], 0.0)
        per = np.empty(2 * S - 1)
        per[0 : 2 * S - 2 : 2] = np.clip(fractions, 0.0, 1.0)
        per[1 : 2 * S - 2 : 2] = accelerations[r, : S - 1]
        per[-1] = accelerations[r, -1]
        out.append(per)
    return np.concatenate(out)


def scenario_from_belief(
    template: Scenario, mean: np.ndarray, omega: np.ndarray, steps_left: int, min_duration: float
) -> Scenario:
    """The scenario of a replan: ``template`` with its start poses and landmarks replaced by the
    belief's ``mean (n,)``, the rotational speeds ``omega (R,)``, ``steps_left`` steps of
    horizon and the shortest segment ``min_duration``.
    """
    R = template.n_robots
    poses = np.asarray(mean[: 3 * R], float).reshape(R, 3)
    landmarks = np.asarray(mean[3 * R :], float).reshape(-1, 2)
    robots = [
        {
            "start": [float(v) for v in poses[r]],
            "target": [float(v) for v in template.targets[r]],
            "speed": float(template.robots[r]["speed"]),
            "initial_omega": float(omega[r]),
        }
        for r in range(R)
    ]
    return dataclasses.replace(
        template,
        robots=robots,
        landmarks=landmarks,
        duration_s=None,
        horizon_steps=int(steps_left),
        min_duration=float(min_duration),
    )


def _inside_keep_out(template: Scenario, mean: np.ndarray) -> bool:
    R = template.n_robots
    xy = np.asarray(mean[: 3 * R], float).reshape(R, 3)[:, :2]
    return any(
        np.hypot(*(p - o.center)) <= o.radius + template.safety_margin
        for p in xy
        for o in template.obstacle_list
    )


@dataclass
class Replanner:
    """Re-optimises a run's remaining horizon from its belief.

    Args:
        template: the run's planning problem: its estimator, cost, rollout settings and the
            scenario's known parts (targets, speeds, obstacles, noise model, plan space); its
            start poses and landmarks never reach a replan (:func:`scenario_from_belief`).
        planner: one optimisation, ``(problem, rng, max_rollouts) -> (theta, rollouts)``.
        rollouts: the budget of each replan.
    """

    template: PlanningProblem
    planner: Planner
    rollouts: int

    def problem(self, belief: Belief, previous: Plan, step: int) -> PlanningProblem:
        """The replanning problem at ``step`` from ``belief (1, n)`` alone, its search space
        centred at ``previous`` re-expressed on the remaining horizon.
        """
        if belief.mean.shape[0] != 1:
            raise ValueError(f"belief: expected one belief (1, n), got {belief.mean.shape}")
        sc = self.template.scenario
        durations, acc, min_d = remaining_plan(previous, step, sc.min_duration)
        omega = omega_at(previous, step)
        steps_left = int(sc.horizon_steps or 0) - step
        scenario = scenario_from_belief(sc, belief.mean[0], omega, steps_left, min_d)
        t = self.template
        return PlanningProblem(
            scenario,
            t.estimator,
            t.cost,
            rollout_noise=t.rollout_noise,
            chunk_size=t.chunk_size,
            backend=t.backend,
            device=t.device,
            initial_belief=belief,
            start_plan=theta_of(durations, acc, min_d),
            first_step=step,
        )

    def replan(
        self, belief: Belief, previous: Plan, step: int, rng: np.random.Generator
    ) -> tuple[Plan, int] | None:
        """``(the new plan, rollouts spent)``, or ``None`` when the run keeps its plan (its
        believed pose is inside an obstacle's keep-out).
        """
        if _inside_keep_out(self.template.scenario, belief.mean[0]):
            return None
        problem = self.problem(belief, previous, step)
        theta, spent = self.planner(problem, rng, self.rollouts)
        return Plan(np.asarray(theta, float), problem.controls_map, step), int(spent)


@dataclass(frozen=True)
class ClosedLoopRun:
    """What :func:`execute` returns: the executed runs joined over the horizon (``batch``, as
    the open loop's), the replans over all runs, their rollouts and seconds, and each run's
    plans in the order they were made (``plans[i][0]`` the initial one).
    """

    batch: RolloutBatch
    replans: int
    rollouts: int
    seconds: float
    plans: list[list[Plan]]


class ExecutionInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`execute` (a replan, or a stretch between two): what was done.

    A ``KeyboardInterrupt``, so whatever stops on Ctrl-C stops on it; the app writes the run's
    ``status = interrupted`` row from its fields.

    Attributes:
        step: the step the runs had reached (the replan step in progress, or the stretch's start).
        replans, rollouts, seconds: the replans finished before it, their rollouts and seconds.
        plans: each run's plans so far, as :attr:`ClosedLoopRun.plans`.
    """

    def __init__(
        self, step: int, replans: int, rollouts: int, seconds: float, plans: list[list[Plan]]
    ) -> None:
        super().__init__(f"interrupted at step {step} after {replans} replans")
        self.step, self.replans, self.rollouts, self.seconds = step, replans, rollouts, seconds
        self.plans = plans


def current_belief(batch: RolloutBatch) -> Belief:
    """The filter's belief at the end of an executed chunk: what a replan is handed."""
    return batch.final_belief


def execute(
    problem: PlanningProblem,
    theta: np.ndarray,
    runs: int,
    seed: int | tuple[int, int],
    replanner: Replanner,
    steps: Sequence[int],
    plan_seed: int = 0,
    wheel_noise_scale: float = 1.0,
) -> ClosedLoopRun:
    """Execute plan ``theta (m,)`` ``runs`` times under the evaluation's noise (``seed``,
    ``wheel_noise_scale``: as :func:`~activeslam.planning.evaluation.evaluate_plan`'s),
    replanning each run at ``steps``.

    The runs advance together between replan steps (one batched rollout per stretch, continued
    from the true states and the beliefs where the last one ended); at a replan step each run's
    belief goes to ``replanner`` (its optimizer's noise: ``(plan_seed, run, step)``).

    Raises:
        ExecutionInterrupted: on Ctrl-C (a ``KeyboardInterrupt`` in a replan or a stretch), with
            the replans done so far.
    """
    sc = problem.scenario
    N = int(sc.horizon_steps or 0)
    rng = np.random.default_rng(seed)
    first = Plan(np.asarray(theta, float), problem.controls_map, 0)
    controls = np.repeat(first.controls()[None], runs, axis=0)  # (runs, N, R, 2)
    plans = [[first] for _ in range(runs)]
    backend = "numpy" if problem.backend == "torch" else problem.backend
    bounds = [0, *[int(k) for k in steps], N]
    chunks: list[RolloutBatch] = []
    truth: np.ndarray | None = None
    belief: Belief | None = None
    replans = spent = 0
    seconds = 0.0
    step, t0 = 0, None  # where the runs are; when the replans in progress began
    try:
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            step = a
            chunk = simulate(
                sc.system,
                problem.estimator,
                sc.true_initial_state() if truth is None else truth,
                sc.prior_cov(),
                controls[:, a:b],
                rng,
                sc.obstacle_list,
                True,
                backend=backend,
                initial_belief=belief,
                first_step=a,
                truth_noise_scale=wheel_noise_scale,
            )
            chunks.append(chunk)
            if b == N:
                break
            truth, belief = chunk.final_true, current_belief(chunk)
            step, t0 = b, time.perf_counter()
            for i in range(runs):
                one = Belief(belief.mean[i : i + 1].copy(), belief.cov[i : i + 1].copy())
                noise = np.random.default_rng((plan_seed, i, b))
                made = replanner.replan(one, plans[i][-1], b, noise)
                if made is None:
                    continue
                plan, used = made
                controls[i, b:] = plan.controls()
                plans[i].append(plan)
                replans, spent = replans + 1, spent + used
            seconds += time.perf_counter() - t0
            t0 = None
    except KeyboardInterrupt as exc:  # Ctrl-C: what was done goes with it
        if t0 is not None:
            seconds += time.perf_counter() - t0
        raise ExecutionInterrupted(step, replans, spent, seconds, plans) from exc
    return ClosedLoopRun(_join(chunks), replans, spent, seconds, plans)


def _join(chunks: list[RolloutBatch]) -> RolloutBatch:
    """One batch of the whole horizon from its consecutive stretches."""
    if len(chunks) == 1:
        return chunks[0]
    last = chunks[-1]
    recs = [c.recording for c in chunks]
    assert all(r is not None for r in recs), "execute records every stretch"

    def along(name: str) -> np.ndarray:
        parts = [getattr(r, name) for r in recs]
        return np.concatenate([parts[0], *[p[:, 1:] for p in parts[1:]]], axis=1)

    recording = Recording(
        along("true_poses"),
        along("est_poses"),
        along("pose_var"),
        along("trace"),
        along("visible"),
        last.recording.est_landmarks,  # type: ignore[union-attr]
        None if any(r.pose_cov is None for r in recs) else along("pose_cov"),  # type: ignore[union-attr]
    )
    return RolloutBatch(
        last.final_true,
        last.final_belief,
        np.sum([c.landmark_sightings for c in chunks], axis=0),
        np.sum([c.robot_sightings for c in chunks], axis=0),
        np.sum([c.mutual_steps for c in chunks], axis=0),
        np.sum([c.information_gain for c in chunks], axis=0),
        np.sum([c.control_sq for c in chunks], axis=0),
        np.minimum.reduce([c.min_clearance for c in chunks]),
        sum(c.horizon_steps for c in chunks),
        sum(c.sensing_steps for c in chunks),
        recording,
    )
