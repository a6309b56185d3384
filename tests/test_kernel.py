"""The compiled rollout (:mod:`activeslam.rollout.kernel`) against the numpy reference path.

Every scenario in ``conf/scenario/`` (built from its YAML, the horizon shortened by taking five
times fewer, five times longer steps so the paths and the sightings along them stay the same) and
the estimator test cases of ``tests/filter_scenarios.py``, for the EKF, the Joseph EKF and the
(local) UKF, noisy and noise-free: the final covariance, mean and truth, every accumulated
quantity and the per-step recording agree to 1e-12 (relative to the largest entry). Dispatch: a
subclass, the EKFs' dense path and the classic UKF run on the reference path; the sensing mask is
honoured by both paths alike.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from filter_scenarios import (
    coarse_scenario,
    random_plans,
    relative_error,
    single_robot_mc,
    two_robot_circles,
    two_robot_mc,
)

from activeslam.core.linalg import psd_sqrt
from activeslam.core.types import Belief
from activeslam.estimators.ekf import EKF, JosephEKF
from activeslam.estimators.ukf import UKF
from activeslam.experiments.registry import make_estimator
from activeslam.planning.problem import PlanningProblem
from activeslam.rollout.simulate import kernel_applies, simulate

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((REPO / "conf" / "scenario").glob("*.yaml"))
TOL = 1e-12


def _assert_match(kern, ref):
    if ref.recording is not None:
        for name in ("true_poses", "est_poses", "pose_var", "pose_cov", "trace", "est_landmarks"):
            assert (
                relative_error(getattr(kern.recording, name), getattr(ref.recording, name)) <= TOL
            ), name
        np.testing.assert_array_equal(kern.recording.visible, ref.recording.visible)
    assert relative_error(kern.final_belief.cov, ref.final_belief.cov) <= TOL
    assert relative_error(kern.final_belief.mean, ref.final_belief.mean) <= TOL
    assert relative_error(kern.final_true, ref.final_true) <= TOL
    assert relative_error(kern.information_gain, ref.information_gain) <= TOL
    assert relative_error(kern.min_clearance, ref.min_clearance) <= TOL
    assert relative_error(kern.control_sq, ref.control_sq) <= TOL
    np.testing.assert_array_equal(kern.landmark_sightings, ref.landmark_sightings)
    np.testing.assert_array_equal(kern.robot_sightings, ref.robot_sightings)
    np.testing.assert_array_equal(kern.mutual_steps, ref.mutual_steps)
    np.testing.assert_array_equal(kern.final_belief.cov, np.swapaxes(kern.final_belief.cov, 1, 2))


def _both(system, est, x0, P0, controls, seed, obstacles=(), record=False):
    out = []
    for backend in ("numba", "numpy"):
        rng = None if seed is None else np.random.default_rng(seed)
        out.append(
            simulate(system, est, x0, P0, controls, rng, obstacles, record=record, backend=backend)
        )
    return out


@pytest.mark.parametrize("noisy", [False, True], ids=["noise_free", "noisy"])
@pytest.mark.parametrize("est_cls", [EKF, JosephEKF, UKF])
@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_kernel_matches_reference_on_every_scenario(path, est_cls, noisy):
    sc = coarse_scenario(path)
    controls = sc.controls_map().controls(random_plans(sc, 5, 0))
    kern, ref = _both(
        sc.system,
        est_cls(),
        sc.true_initial_state(),
        sc.prior_cov(),
        controls,
        3 if noisy else None,
        sc.obstacle_list,
        record=noisy,
    )
    assert (ref.landmark_sightings + ref.robot_sightings).sum() > 0  # the updates were exercised
    _assert_match(kern, ref)


@pytest.mark.parametrize("noisy", [False, True], ids=["noise_free", "noisy"])
@pytest.mark.parametrize("est_cls", [EKF, JosephEKF, UKF])
@pytest.mark.parametrize("case_fn", [single_robot_mc, two_robot_mc, two_robot_circles])
def test_kernel_matches_reference_on_filter_scenarios(case_fn, est_cls, noisy):
    case = case_fn(K=4, steps=120, seed=1)
    controls = np.ascontiguousarray(np.swapaxes(case.controls, 0, 1))
    kern, ref = _both(
        case.system,
        est_cls(),
        case.prior.mean[0],
        case.prior.cov[0],
        controls,
        5 if noisy else None,
    )
    assert (ref.landmark_sightings + ref.robot_sightings).sum() > 0
    _assert_match(kern, ref)


@pytest.mark.parametrize("est_cls", [EKF, JosephEKF, UKF])
def test_parallel_path_matches_reference(est_cls):
    """Enough sample-steps that the kernel runs on all numba threads (not the small-call path)."""
    from activeslam.rollout import kernel

    sc = coarse_scenario(REPO / "conf" / "scenario" / "two_robot_obstacle.yaml")
    K = 24
    controls = sc.controls_map().controls(random_plans(sc, K, 5))
    assert K * controls.shape[1] >= kernel.PARALLEL_MIN_SAMPLE_STEPS
    kern, ref = _both(
        sc.system,
        est_cls(),
        sc.true_initial_state(),
        sc.prior_cov(),
        controls,
        11,
        sc.obstacle_list,
    )
    _assert_match(kern, ref)


def test_sensing_mask_is_honoured_by_both_paths(monkeypatch):
    sc = coarse_scenario(REPO / "conf" / "scenario" / "two_robot_meet.yaml")
    controls = sc.controls_map().controls(random_plans(sc, 4, 1))
    N = controls.shape[1]
    monkeypatch.setattr(type(sc.system), "sensing_steps", lambda system, n: np.arange(n) % 3 == 0)
    kern, ref = _both(sc.system, JosephEKF(), sc.true_initial_state(), sc.prior_cov(), controls, 7)
    _assert_match(kern, ref)
    monkeypatch.undo()
    full = simulate(
        sc.system,
        JosephEKF(),
        sc.true_initial_state(),
        sc.prior_cov(),
        controls,
        np.random.default_rng(7),
    )
    assert N > 3 and ref.landmark_sightings.sum() < full.landmark_sightings.sum()


class InflatedEKF(EKF):
    """A plug-in: an EKF that trusts the sensor four times less (changes the maths)."""

    def update(self, belief, system, measurements):
        from dataclasses import replace

        return super().update(
            belief,
            replace(system, measurement_noise_std=(2 * system.measurement_noise_std)),
            measurements,
        )


def test_plugins_and_unsupported_modes_run_on_the_reference_path():
    sc = coarse_scenario(REPO / "conf" / "scenario" / "single_robot.yaml")
    controls = sc.controls_map().controls(random_plans(sc, 3, 2))
    args = (sc.system, sc.true_initial_state(), sc.prior_cov(), controls, None)
    assert kernel_applies(sc.system, EKF()) and kernel_applies(sc.system, JosephEKF())
    assert kernel_applies(sc.system, make_estimator("ukf"))  # the YAML's local UKF
    for est in (InflatedEKF(), EKF(structured=False), UKF(local=False)):
        assert not kernel_applies(sc.system, est)
        with pytest.raises(ValueError, match="backend"):
            simulate(sc.system, est, *args[1:], backend="numba")
    plug = simulate(sc.system, InflatedEKF(), *args[1:])
    plug_ref = simulate(sc.system, InflatedEKF(), *args[1:], backend="numpy")
    plain = simulate(sc.system, EKF(), *args[1:])
    np.testing.assert_array_equal(plug.final_belief.cov, plug_ref.final_belief.cov)
    assert relative_error(plug.final_belief.cov, plain.final_belief.cov) > 1e-6
    rec = simulate(sc.system, EKF(), *args[1:], record=True)  # auto: the kernel, recorded
    rec_ref = simulate(sc.system, EKF(), *args[1:], record=True, backend="numpy")
    assert rec.recording is not None
    assert relative_error(rec.final_belief.cov, plain.final_belief.cov) <= TOL
    _assert_match(rec, rec_ref)
    with pytest.raises(ValueError, match="backend"):
        simulate(sc.system, EKF(), *args[1:], backend="jax")  # no such backend


def test_planning_problem_backend_argument():
    from activeslam.experiments.registry import make

    sc = coarse_scenario(REPO / "conf" / "scenario" / "two_robot_obstacle.yaml")
    thetas = random_plans(sc, 6, 4)
    costs = {}
    for backend in ("auto", "numpy", "numba"):
        prob = PlanningProblem(sc, JosephEKF(), make("cost", "terminal_trace"), backend=backend)
        costs[backend] = prob.evaluate(thetas).total
    assert relative_error(costs["auto"], costs["numpy"]) <= TOL
    assert relative_error(costs["numba"], costs["numpy"]) <= TOL
    with pytest.raises(ValueError, match="backend"):
        PlanningProblem(sc, JosephEKF(), make("cost", "terminal_trace"), backend="cuda")


def test_quick_benchmark_runs():
    res = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "bench_rollout.py"), "--quick"],
        check=False,
        capture_output=True,
        text=True,
        timeout=300,
        cwd=REPO,
    )
    assert res.returncode == 0, res.stderr
    assert "(c) kernel" in res.stdout and "JosephEKF  2" in res.stdout


def test_quick_app_benchmark_runs():
    """benchmarks/bench_app.py --quick: the jobs run as subprocesses and their time, CPU time and
    peak memory are printed.
    """
    res = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "bench_app.py"), "--quick"],
        check=False,
        capture_output=True,
        text=True,
        timeout=600,
        cwd=REPO,
    )
    assert res.returncode == 0, res.stderr
    lines = {line.split()[0]: line for line in res.stdout.splitlines() if line.strip()}
    for job in ("main", "fig9_10"):
        assert "MiB" in lines[job]


def test_each_filter_family_has_its_own_cache_files():
    """The two families' kernels (closures of one source) never share a numba cache index."""
    from activeslam.rollout import kernel

    names = {
        str(d._cache._cache_file._index_path)
        for d in (kernel._ekf_sample, kernel._ukf_sample, kernel.kernel(False), kernel.kernel(True))
    }
    assert len(names) == 4


def _sped_up_motion(xp, x, y, phi, speed, omega, dt):
    """``model.motion`` with the speed doubled and the turn rate halved: another physics."""
    return (
        x + 2.0 * speed * xp.cos(phi) * dt,
        y + 2.0 * speed * xp.sin(phi) * dt,
        phi + omega * dt / 2,
    )


@pytest.mark.parametrize("est_cls", [JosephEKF, UKF])
def test_the_kernel_runs_the_models_equations(monkeypatch, est_cls):
    """One model: the kernel's own code, interpreted on ``model.equations``, is the compiled
    kernel; with ``model.motion`` changed, it follows the change exactly as the numpy reference
    (whose ``System`` calls the same function) does. Tiny sizes: the interpreted kernel is slow.
    """
    from activeslam.model import equations
    from activeslam.rollout import kernel
    from activeslam.rollout.simulate import _KERNELS

    case = single_robot_mc(K=2, steps=6, seed=1)
    controls = np.ascontiguousarray(np.swapaxes(case.controls, 0, 1))
    system, x0, P0 = case.system, case.prior.mean[0], case.prior.cov[0]
    ukf = est_cls is UKF

    def run(rollout_block=None, seed=4):
        rng = np.random.default_rng(seed)
        prior = Belief.tile(x0, P0, controls.shape[0])
        truth = prior.mean.copy()
        root = psd_sqrt(prior.cov[0], method="eigh")  # as simulate draws the prior mean
        prior = Belief(truth + rng.standard_normal(truth.shape) @ root.T, prior.cov)
        sense = system.sensing_steps(controls.shape[1])
        args = (system, _KERNELS[est_cls], est_cls(), truth, prior, controls, rng, (), sense, False)
        return kernel.simulate_batch(*args, rollout_block=rollout_block)

    compiled = run()
    _assert_match(run(kernel.interpreted(ukf)), compiled)
    monkeypatch.setattr(equations, "motion", _sped_up_motion)
    changed = run(kernel.interpreted(ukf, equations))
    assert relative_error(changed.final_true, compiled.final_true) > 1e-3
    reference = simulate(
        system, est_cls(), x0, P0, controls, np.random.default_rng(4), backend="numpy"
    )
    assert relative_error(changed.final_true, reference.final_true) <= TOL
    assert relative_error(changed.final_belief.cov, reference.final_belief.cov) <= TOL
    assert relative_error(changed.final_belief.mean, reference.final_belief.mean) <= TOL
