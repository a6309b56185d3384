"""Closed-loop execution (activeslam/planning/closed_loop.py): replans see the belief, never the
truth; the warm start is exact; the budget holds; no replan is the open loop exactly; bad
``execution.*`` values name their key.
"""

from __future__ import annotations

import numpy as np
import pytest
from compose_helpers import compose_cfg

from activeslam.core.types import Belief
from activeslam.experiments.app import build, run
from activeslam.planning import closed_loop
from activeslam.planning.closed_loop import (
    Execution,
    Plan,
    Replanner,
    execute,
    omega_at,
    remaining_plan,
    scenario_from_belief,
    theta_of,
)
from activeslam.planning.evaluation import evaluate_plan, evaluation_metrics

#: a short horizon: 20 s of 0.25 s steps (80 steps), replans at 5 s
SHORT = ["scenario.duration_s=20", "scenario.min_duration=0.25"]


def _problem(*overrides: str):
    _, problem, _, _ = build(compose_cfg([*SHORT, *overrides]))
    return problem


def _plan(problem, seed: int = 0, spread: float = 0.5) -> np.ndarray:
    rng = np.random.default_rng(seed)
    draw = problem.init_mean + spread * problem.init_std * rng.standard_normal(problem.dim)
    return problem.clip(draw)


def _keep(problem, rng, max_rollouts):
    """A planner that returns the warm start (the previous plan re-expressed), spending nothing."""
    return problem.init_mean, 0


@pytest.mark.parametrize("scenario", ["single_robot", "two_robot_meet"])
def test_the_warm_start_reproduces_the_previous_plan_exactly(scenario):
    problem = _problem(f"scenario={scenario}")
    sc = problem.scenario
    for seed in range(3):
        first = Plan(_plan(problem, seed, spread=1.0), problem.controls_map, 0)
        u = first.controls()
        for step in (1, 17, 40, 63):
            durations, acc, min_d = remaining_plan(first, step, sc.min_duration)
            assert np.allclose(durations.sum(axis=1), (sc.horizon_steps - step) * sc.dt)
            assert durations.min() >= min_d
            left = scenario_from_belief(
                sc, sc.true_initial_state(), omega_at(first, step), sc.horizon_steps - step, min_d
            )
            again = left.controls_map().controls(theta_of(durations, acc, min_d)[None])[0]
            np.testing.assert_allclose(again, u[step:], rtol=0, atol=1e-12)
            # and a replan after a replan: the re-expressed plan re-expressed again
            second = Plan(theta_of(durations, acc, min_d), left.controls_map(), step)
            d2, a2, m2 = remaining_plan(second, step + 9, min_d)
            last = scenario_from_belief(
                sc, sc.true_initial_state(), omega_at(second, step + 9), left.horizon_steps - 9, m2
            )
            again2 = last.controls_map().controls(theta_of(d2, a2, m2)[None])[0]
            np.testing.assert_allclose(again2, u[step + 9 :], rtol=0, atol=1e-12)


def test_the_replanning_space_starts_at_the_warm_start():
    problem = _problem()
    first = Plan(_plan(problem), problem.controls_map, 0)
    sc = problem.scenario
    belief = Belief(sc.true_initial_state()[None], sc.prior_cov()[None])
    replan = Replanner(problem, _keep, 10).problem(belief, first, 20)
    origin = replan.space.to_plan(np.zeros((1, replan.dim)))[0]
    np.testing.assert_allclose(origin, replan.init_mean, rtol=0, atol=1e-12)


def test_no_replan_keeps_the_open_loop_noise_exactly():
    """Replans that keep the plan, at three steps: the same runs as the open loop, on the same
    noise stream (the stretches continue the truth and the belief where they stopped).
    """
    problem = _problem()
    theta = _plan(problem)
    open_metrics, open_batch = evaluate_plan(problem, theta, 5, (3, 4))
    loop = execute(problem, theta, 5, (3, 4), Replanner(problem, _keep, 10), [20, 40, 60])
    assert loop.replans == 15 and loop.rollouts == 0
    closed = evaluation_metrics(problem, loop.batch)
    for key, value in open_metrics.items():
        assert closed[key] == pytest.approx(value, rel=1e-12, nan_ok=True), key
    np.testing.assert_allclose(
        loop.batch.recording.est_poses, open_batch.recording.est_poses, rtol=0, atol=1e-12
    )


def _received_beliefs_are_the_filters():
    """Run a closed loop with a spy planner; assert every replan got the filter's estimate (the
    recording's) and not the true state, and that its problem holds no truth.
    """
    problem = _problem()
    sc = problem.scenario
    seen = []

    def spy(replan_problem, rng, max_rollouts):
        seen.append(
            (
                replan_problem.first_step,
                replan_problem.initial_belief.mean[0].copy(),
                replan_problem.scenario.true_initial_state(),
            )
        )
        return replan_problem.init_mean, 0

    loop = execute(problem, _plan(problem), 3, (5, 6), Replanner(problem, spy, 10), [20, 40])
    rec = loop.batch.recording
    R = sc.n_robots
    assert len(seen) == 6
    for index, (step, mean, planning_truth) in enumerate(seen):
        run = index % 3
        est = rec.est_poses[run, step].reshape(-1)
        true = rec.true_poses[run, step].reshape(-1)
        assert np.abs(est - true).max() > 1e-6  # the noise sets the two apart
        np.testing.assert_allclose(mean[: 3 * R], est, rtol=0, atol=1e-12)
        # the replanning scenario's "truth" (its rollouts' start) is the belief, map included
        np.testing.assert_allclose(planning_truth, mean, rtol=0, atol=1e-12)
        assert np.abs(mean[3 * R :] - sc.landmarks.reshape(-1)).max() > 1e-6


def test_a_replan_receives_the_belief_and_never_the_truth():
    _received_beliefs_are_the_filters()


def test_a_replanner_handed_the_truth_is_caught(monkeypatch):
    """The deliberately broken variant: the executor hands the true state (with the filter's
    covariance) to the replanner. The check above must fail on it.
    """

    def truth_instead(batch):
        return Belief(batch.final_true, batch.final_belief.cov)

    monkeypatch.setattr(closed_loop, "current_belief", truth_instead)
    with pytest.raises(AssertionError):
        _received_beliefs_are_the_filters()


def test_the_replanning_problem_is_built_from_the_belief_alone():
    """A sentinel belief far from the truth: the replanning problem's start, map and prior are
    the belief's, and its rollouts start from it.
    """
    problem = _problem("scenario=two_robot_meet")
    sc = problem.scenario
    mean = sc.true_initial_state() + 0.37
    cov = 2.0 * sc.prior_cov()
    first = Plan(_plan(problem), problem.controls_map, 0)
    replan = Replanner(problem, _keep, 10).problem(Belief(mean[None], cov[None]), first, 12)
    np.testing.assert_array_equal(replan.scenario.true_initial_state(), mean)
    np.testing.assert_array_equal(replan.scenario.system.landmarks, mean[6:].reshape(-1, 2))
    batch = replan.simulate(replan.init_mean[None], None, record=True)
    np.testing.assert_allclose(batch.recording.true_poses[0, 0].reshape(-1), mean[:6])
    np.testing.assert_allclose(batch.recording.trace[0, 0], np.trace(cov))


CLOSED = ["execution=closed_loop", "execution.replan_every_s=5", "execution.replan_rollouts=24"]


def test_the_budget_holds_across_replans(tmp_path):
    cfg = compose_cfg([*SHORT, *CLOSED, "budget.max_rollouts=60", "output.figures=false"])
    row = run(cfg, tmp_path, verbose=False)
    assert row["replans"] == 3 * 4  # at 5, 10, 15 s, each of the 4 runs
    assert row["rollouts"] <= 60
    assert row["rollouts_total"] <= 60 + row["replans"] * 24
    assert row["rollouts_total"] > row["rollouts"]
    assert row["compute_s"] >= row["wall_time_s"]


def test_a_closed_loop_run_draws_its_replans_and_both_modes_over_time(tmp_path, monkeypatch):
    """``replans.png``: the first execution's path, its initial plan and 3 replans (each from
    where it was made), its beliefs at the replans; ``over_time.png``: open against closed loop
    on the same noise, ending at the row's final goal error.
    """
    from activeslam.reporting import plotting

    drawn = {}
    for name in ("plot_replans", "plot_over_time"):
        real = getattr(plotting, name)

        def keep(*args, _real=real, _name=name, **kwargs):
            drawn[_name] = args
            return _real(*args, **kwargs)

        monkeypatch.setattr(plotting, name, keep)
    cfg = compose_cfg([*SHORT, *CLOSED, "budget.max_rollouts=60", "output.sampled_trajectories=0"])
    row = run(cfg, tmp_path, verbose=False)
    assert (tmp_path / "replans.png").stat().st_size > 0
    assert (tmp_path / "over_time.png").stat().st_size > 0
    _, scenario, true_poses, planned, beliefs, _ = drawn["plot_replans"]
    assert len(planned) == 4 and len(beliefs) == 3  # replans at 5, 10, 15 s
    assert [len(p) for p in planned] == [81, 61, 41, 21]  # each to the end of the horizon
    np.testing.assert_allclose(planned[0][0], true_poses[0])  # the initial plan: from the start
    _, times, modes, _ = drawn["plot_over_time"]
    goal, trace = modes["closed loop"]
    assert goal.shape == trace.shape == (4, times.size)
    assert goal[:, -1].mean() == pytest.approx(row["final_goal_error"])


def test_the_open_loop_row_is_the_evaluation_of_the_plan(tmp_path):
    cfg = compose_cfg([*SHORT, "output.figures=false"])
    assert cfg.execution.mode == "open_loop"
    row = run(cfg, tmp_path, verbose=False)
    _, problem, _, _ = build(cfg)
    theta = np.load(tmp_path / "trajectory.npz")["theta"]
    metrics, _ = evaluate_plan(problem, theta, 4, (cfg.evaluation.seed, cfg.seed))
    for key, value in metrics.items():
        assert row[key] == pytest.approx(value, rel=0, abs=0, nan_ok=True), key
    assert (row["replans"], row["rollouts_total"]) == (0, row["rollouts"])
    assert row["compute_s"] == row["wall_time_s"]


def test_replanning_every_horizon_is_the_open_loop_exactly(tmp_path):
    base = [*SHORT, "output.figures=false"]
    open_row = run(compose_cfg(base), tmp_path / "open", verbose=False)
    closed_row = run(
        compose_cfg([*base, *CLOSED, "execution.replan_every_s=20"]),
        tmp_path / "closed",
        verbose=False,
    )
    assert closed_row["replans"] == 0
    for key, value in open_row.items():
        if key.startswith("cfg.execution") or key in ("wall_time_s", "compute_s"):
            continue
        if isinstance(value, float) and np.isnan(value):
            assert np.isnan(closed_row[key]), key
        else:
            assert closed_row[key] == value, key


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("execution.mode=sometimes", "execution.mode"),
        ("execution.replan_every_s=-1", "execution.replan_every_s"),
        ("execution.replan_every_s=0.3", "execution.replan_every_s"),  # not a whole step count
        ("execution.replan_rollouts=0", "execution.replan_rollouts"),
        ("execution.replan_rollouts=null", "execution.replan_rollouts"),
        ("+execution.horizon_s=5", "execution.horizon_s"),
    ],
)
def test_a_bad_execution_value_names_its_key(tmp_path, override, key):
    cfg = compose_cfg([*SHORT, *CLOSED, override])
    with pytest.raises(ValueError, match=rf"^{key}: "):
        run(cfg, tmp_path, verbose=False)
    assert not (tmp_path / "result.parquet").exists()


def test_execution_defaults_are_open_loop():
    assert Execution.from_config(None) == Execution()
    assert Execution().replan_steps(_problem().scenario) == []


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_a_continued_rollout_is_the_whole_rollout(backend):
    """``simulate`` continued from a stretch's truth and belief (``initial_belief``, with the
    sensor's clock at ``first_step``) is the whole rollout, at the paper's dt (a sensor tick every
    5 steps, so the clock's offset matters).
    """
    from activeslam.rollout.simulate import simulate

    problem = _problem("scenario.dt=0.05", "optimizer=random")
    sc = problem.scenario
    u = problem.controls_map.controls(np.stack([_plan(problem, s) for s in range(3)]))[:, :23]
    args = (sc.system, problem.estimator)
    whole = simulate(
        *args, sc.true_initial_state(), sc.prior_cov(), u, np.random.default_rng(9), backend=backend
    )
    rng = np.random.default_rng(9)
    head = simulate(*args, sc.true_initial_state(), sc.prior_cov(), u[:, :7], rng, backend=backend)
    tail = simulate(
        *args,
        head.final_true,
        None,
        u[:, 7:],
        rng,
        backend=backend,
        initial_belief=head.final_belief,
        first_step=7,
    )
    np.testing.assert_allclose(tail.final_true, whole.final_true, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(
        tail.final_belief.cov, whole.final_belief.cov, rtol=1e-12, atol=1e-16
    )
    np.testing.assert_allclose(
        tail.final_belief.mean, whole.final_belief.mean, rtol=1e-12, atol=1e-14
    )
    assert head.sensing_steps + tail.sensing_steps == whole.sensing_steps
    np.testing.assert_array_equal(
        head.landmark_sightings + tail.landmark_sightings, whole.landmark_sightings
    )


def _sigint_in_minimize(monkeypatch, interrupt_call: int):
    """Make the app's ``interrupt_call``-th optimisation (0: the initial plan, 1: the first
    replan, ...) receive SIGINT after its first batch, as a Ctrl-C at the terminal would; the
    runner's handler, the app and the executor then do what they do on a real Ctrl-C.
    """
    import os
    import signal

    from activeslam.experiments import app

    real, calls = app.minimize, []

    def minimize(optimizer, problem, rng, *args, **kwargs):
        if len(calls) == interrupt_call:
            tell = optimizer.tell

            def tell_then_sigint(z, costs):
                out = tell(z, costs)
                if len(z) > 1:  # the first sampled batch (the start's origin is told alone)
                    os.kill(os.getpid(), signal.SIGINT)
                return out

            optimizer.tell = tell_then_sigint
        calls.append(problem.first_step)
        return real(optimizer, problem, rng, *args, **kwargs)

    monkeypatch.setattr(app, "minimize", minimize)
    return calls


def test_an_interrupted_replan_leaves_an_interrupted_row(tmp_path, monkeypatch):
    import pandas as pd

    calls = _sigint_in_minimize(monkeypatch, interrupt_call=2)  # the second replan
    cfg = compose_cfg([*SHORT, *CLOSED, "budget.max_rollouts=60", "output.figures=false"])
    with pytest.raises(KeyboardInterrupt):
        run(cfg, tmp_path, verbose=False)
    assert calls == [0, 20, 20]  # the initial plan, run 0's replan at 5 s, run 1's (stopped)
    row = pd.read_parquet(tmp_path / "result.parquet").iloc[0]
    assert row["status"] == "interrupted" and row["error_type"] == "KeyboardInterrupt"
    assert "t = 5 s after 1 replans" in row["error"]
    assert row["replans"] == 1 and 0 < row["rollouts_total"] - row["rollouts"] <= 24
    assert row["compute_s"] > row["wall_time_s"]
    for key in ("final_goal_error", "final_trace", "ate", "cost_total"):
        assert np.isnan(row[key]), key  # no evaluation finished: nothing looks like a result
    assert (tmp_path / "interrupted_plan.npz").exists()
    assert (tmp_path / "history.parquet").exists()


def test_an_interrupted_initial_plan_leaves_an_interrupted_row(tmp_path, monkeypatch):
    import pandas as pd

    _sigint_in_minimize(monkeypatch, interrupt_call=0)
    with pytest.raises(KeyboardInterrupt):
        run(compose_cfg([*SHORT, "output.figures=false"]), tmp_path, verbose=False)
    row = pd.read_parquet(tmp_path / "result.parquet").iloc[0]
    assert row["status"] == "interrupted" and row["optimizer_status"] == "interrupted"
    assert row["replans"] == 0 and np.isnan(row["final_goal_error"])
