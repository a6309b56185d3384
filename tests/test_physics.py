"""dt-invariance: one plan in seconds gives the same physics at dt = 0.05, 0.1 and 0.25.

The plan space does not involve ``dt`` (duration fractions of the free time ``T - S
min_duration``, s; accelerations, rad/s^2), so a fixed theta is the same plan in seconds at
every ``dt``. Built from the scenario YAMLs (``conf/scenario/``), only
``scenario.dt`` changes; ``horizon_steps`` follows from ``duration_s``. Each case runs the
deterministic belief rollout the planners optimise (noise-free truth, maximum-likelihood
measurements) with the configured estimator and compares, against ``dt = 0.05`` (the paper's):

* **final position** -- the heading is exact at every ``t_k`` (controls.py: mean acceleration and
  mean rotational speed per step), so the only discretisation error is the Euler position step,
  which holds the heading over a step: at most ``V |omega| dt^2 / 2`` per step, i.e.
  ``e(dt) <= V max|omega| T dt / 2`` over the horizon. We check the difference against that bound
  (for both dts) and that it is first order: ``|p(0.25) - p(0.05)| / |p(0.1) - p(0.05)|`` is
  near ``(0.25 - 0.05) / (0.1 - 0.05) = 4``.
* **sightings per second** -- the sensor ticks at 4 Hz whatever ``dt`` is, but a tick is taken at
  the end of the step that contains it, up to ``dt`` late. A sighting can then differ only where
  a target crosses the sensing range (one tick either side per crossing for the timing, one for
  the O(dt) path shift): ``|delta sightings| <= 2 * crossings``, crossings counted at dt = 0.05.
* **final trace** -- the same ticks, so the same measurements up to that timing offset (a
  measurement taken up to ``dt`` later, after up to ``dt`` more process noise) and the boundary
  sightings above; the process noise per second is the same (Q ~ dt). Each of these moves the
  trace by a small fraction; we allow 10 % (measured: under 4 %), which is far below what the
  former per-step noise model gave (negative control below: 1.7x and 4.6x between dt = 0.05 and
  0.25 on these scenarios; the test computes it and requires it to exceed 1.5x, i.e. five times
  the tolerance).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from compose_helpers import compose_cfg

from activeslam.experiments.app import build
from activeslam.rollout.simulate import simulate

DTS = (0.05, 0.1, 0.25)
TRACE_RTOL = 0.10


#: the draw of each scenario's fixed plan (single_robot's re-picked when its layout moved: the
#: first seed whose plan passes the landmark line near enough for the comparisons to bite)
PLAN_SEEDS = {"single_robot": 10, "two_robot_no_landmarks": 5}


def fixed_plan(problem) -> np.ndarray:
    """Equal durations and fixed accelerations (a seeded draw, +-0.01 rad/s^2)."""
    theta = problem.init_mean.copy()
    acc = ~problem.controls_map.duration_mask()
    seed = PLAN_SEEDS[problem.scenario.name]
    theta[acc] = np.random.default_rng(seed).uniform(-0.01, 0.01, acc.sum())
    return theta


def rollout(scenario_name: str, dt: float, old_model: bool = False):
    """Deterministic belief rollout of :func:`fixed_plan` at ``dt``.

    ``old_model``: the former physics -- a wheel-speed std of 0.005 m/s *per step* (so
    ``Q = dt^2 sigma^2 g g^T``, written here as a density ``0.005 sqrt(dt)``) and a measurement
    of 0.02 m after every step.
    """
    cfg = compose_cfg([f"scenario={scenario_name}", f"scenario.dt={dt}"], fast=False)
    sc, problem = build(cfg)[:2]
    system = sc.system
    if old_model:
        system = dataclasses.replace(
            system,
            wheel_noise_density=0.005 * np.sqrt(dt),
            sensor_rate=None,
            measurement_noise_std=0.02,
        )
    theta = fixed_plan(problem)
    controls = problem.controls_map.controls(theta[None])
    batch = simulate(
        system,
        problem.estimator,
        sc.true_initial_state(),
        sc.prior_cov(),
        controls,
        None,
        record=True,
    )
    R = sc.n_robots
    return {
        "trace": float(np.trace(batch.final_belief.cov[0])),
        "sightings_per_s": float(batch.landmark_sightings[0] + batch.robot_sightings[0])
        / sc.horizon,
        "position": batch.final_true[0, : 3 * R].reshape(R, 3)[:, :2],
        "visible": batch.recording.visible[0][1:][system.sensing_steps(sc.horizon_steps)],
        "max_omega": float(np.abs(controls[0, :, :, 1]).max()),
        "speed": float(controls[0, :, :, 0].max()),
        "horizon": sc.horizon,
    }


@pytest.mark.parametrize("scenario_name", ["single_robot", "two_robot_no_landmarks"])
def test_same_plan_in_seconds_gives_the_same_physics_at_every_dt(scenario_name):
    runs = {dt: rollout(scenario_name, dt) for dt in DTS}
    ref = runs[0.05]
    assert ref["sightings_per_s"] > 1.0  # the case has sightings to compare
    crossings = int(np.abs(np.diff(ref["visible"].astype(int), axis=0)).sum())
    errors = {}
    for dt in DTS[1:]:
        got = runs[dt]
        assert got["trace"] == pytest.approx(ref["trace"], rel=TRACE_RTOL), dt
        delta = abs(got["sightings_per_s"] - ref["sightings_per_s"]) * ref["horizon"]
        assert delta <= 2 * crossings, (dt, delta, crossings)
        errors[dt] = np.linalg.norm(got["position"] - ref["position"], axis=-1).max()
        bound = ref["speed"] * ref["max_omega"] * ref["horizon"] * (dt + 0.05) / 2
        assert errors[dt] <= bound, (dt, errors[dt], bound)
    assert errors[0.25] < 0.1  # m, after 50 s and ~15 m of path
    assert 3.0 < errors[0.25] / errors[0.1] < 5.0  # first order in dt


@pytest.mark.parametrize("scenario_name", ["single_robot", "two_robot_no_landmarks"])
def test_negative_control_noise_per_step_breaks_the_trace(scenario_name):
    """The former model (noise and measurements per step) fails the trace tolerance."""
    traces = [rollout(scenario_name, dt, old_model=True)["trace"] for dt in (0.05, 0.25)]
    spread = max(traces) / min(traces)
    assert spread > 1.0 + 5 * TRACE_RTOL, spread
    assert traces[1] != pytest.approx(traces[0], rel=TRACE_RTOL)
