"""``backend=torch``: the reference code (rollout loop, System, EKF / Joseph EKF) on torch tensors.

The torch path is not a second implementation but the numpy reference run in another array
namespace, so in float64 it must reproduce numpy to round-off: 1e-10 (relative to the largest
entry) on the final covariance, mean, truth and every accumulated quantity, with identical
sighting counts, on every scenario in ``conf/scenario/`` (built from its YAML, five times longer
steps as in ``tests/test_kernel.py``), for the EKF and the Joseph EKF, structured and dense,
noisy and noise-free. Runs on the CPU build of torch: no GPU needed (``device=cuda`` is only
checked to be refused where CUDA is missing).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from compose_helpers import FAST, compose_cfg
from filter_scenarios import coarse_scenario, random_plans

torch = pytest.importorskip("torch")

from activeslam.app import build
from activeslam.problem import PlanningProblem
from activeslam.registry import make, make_estimator
from activeslam.rollout import simulate, torch_applies
from estimators.ekf import EKF, JosephEKF

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((REPO / "conf" / "scenario").glob("*.yaml"))
TOL = 1e-10
CUDA = torch.cuda.is_available()


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    fin = np.isfinite(b)
    assert np.array_equal(fin, np.isfinite(a))
    if not fin.any():
        return 0.0
    return float(np.max(np.abs(a[fin] - b[fin])) / max(np.max(np.abs(b[fin])), 1e-300))




def _run(sc, est, controls, seed, backend):
    rng = None if seed is None else np.random.default_rng(seed)
    return simulate(sc.system, est, sc.true_initial_state(), sc.prior_cov(), controls, rng,
                    sc.obstacle_list, backend=backend)


def _assert_match(got, ref):
    for a, b in ((got.final_belief.cov, ref.final_belief.cov),
                 (got.final_belief.mean, ref.final_belief.mean),
                 (got.final_true, ref.final_true), (got.information_gain, ref.information_gain),
                 (got.min_clearance, ref.min_clearance), (got.control_sq, ref.control_sq)):
        assert isinstance(a, np.ndarray)  # every backend returns numpy
        assert _rel(a, b) <= TOL
    for name in ("landmark_sightings", "robot_sightings", "mutual_steps"):
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name))
    assert got.sensing_steps == ref.sensing_steps


@pytest.mark.parametrize("noisy", [False, True], ids=["noise_free", "noisy"])
@pytest.mark.parametrize("est", [EKF(), JosephEKF(), JosephEKF(structured=False)], ids=repr)
@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_torch_matches_numpy_on_every_scenario(path, est, noisy):
    sc = coarse_scenario(path)
    controls = sc.controls_map().controls(random_plans(sc, 3, 1))
    seed = 5 if noisy else None
    ref = _run(sc, est, controls, seed, "numpy")
    got = _run(sc, est, controls, seed, "torch")
    _assert_match(got, ref)
    assert ref.landmark_sightings.sum() + ref.robot_sightings.sum() > 0  # updates compared too


def test_config_selects_torch_and_the_costs_match():
    cfgs = {b: compose_cfg(["scenario=two_robot_obstacle", f"backend={b}"])
            for b in ("numpy", "torch")}
    problems = {b: build(cfg)[1] for b, cfg in cfgs.items()}
    assert problems["torch"].backend == "torch" and problems["torch"].device == "cpu"
    thetas = random_plans(problems["numpy"].scenario, 4, 3)
    want = problems["numpy"].evaluate(thetas)
    got = problems["torch"].evaluate(thetas)
    assert _rel(got.total, want.total) <= TOL
    for key in want.terms:
        assert _rel(got.terms[key], want.terms[key]) <= TOL, key
    # a recording (figures) runs on the reference path, whatever the backend
    rec = problems["torch"].simulate(thetas[:1], None, record=True)
    assert rec.recording is not None


def test_estimators_not_on_the_array_api_are_refused_naming_them():
    sc = coarse_scenario(SCENARIOS[0])
    controls = sc.controls_map().controls(random_plans(sc, 2, 0))
    ukf = make_estimator("ukf")
    assert not torch_applies(sc.system, ukf) and torch_applies(sc.system, EKF())
    with pytest.raises(ValueError, match=r"^backend: 'torch' .*UKF"):
        _run(sc, ukf, controls, None, "torch")
    with pytest.raises(ValueError, match=r"^backend: 'torch' keeps no per-step recording"):
        simulate(sc.system, EKF(), sc.true_initial_state(), sc.prior_cov(), controls,
                 record=True, backend="torch")


@pytest.mark.parametrize("backend,device,match", [
    ("numpy", "cuda", r"^device: 'cuda' needs backend=torch"),
    ("torch", "tpu", r"^device: "),
    ("torch", 3, r"^device: expected a device name"),
])
def test_bad_device_is_named(backend, device, match):
    sc = coarse_scenario(SCENARIOS[0])
    with pytest.raises(ValueError, match=match):
        PlanningProblem(sc, EKF(), make("cost", "terminal_trace"), backend=backend, device=device)


@pytest.mark.skipif(CUDA, reason="CUDA is available here: device=cuda is valid")
def test_device_cuda_without_cuda_fails_naming_the_key(tmp_path):
    with pytest.raises(ValueError, match=r"^device: 'cuda' requested but CUDA is not available"):
        build(compose_cfg(["backend=torch", "device=cuda"]))
    proc = subprocess.run(
        [sys.executable, "-m", "activeslam", *FAST, "backend=torch", "device=cuda",
         f"hydra.run.dir={tmp_path}"], cwd=REPO, capture_output=True, text=True, check=False)
    assert proc.returncode == 1
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "device" in errors[0], proc.stderr
    assert not (tmp_path / "trajectory.npz").exists()


@pytest.mark.skipif(not CUDA, reason="no CUDA device")
def test_torch_on_cuda_matches_numpy():
    sc = coarse_scenario(SCENARIOS[1])
    controls = sc.controls_map().controls(random_plans(sc, 3, 1))
    ref = _run(sc, JosephEKF(), controls, 5, "numpy")
    got = simulate(sc.system, JosephEKF(), sc.true_initial_state(), sc.prior_cov(), controls,
                   np.random.default_rng(5), sc.obstacle_list, backend="torch", device="cuda")
    _assert_match(got, ref)


def test_gpu_check_script_runs_on_the_cpu():
    proc = subprocess.run([sys.executable, str(REPO / "benchmarks" / "gpu_check.py"), "--quick"],
                          cwd=REPO, capture_output=True, text=True, check=False, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "float64 match" in proc.stdout
    if not CUDA:
        assert "no CUDA" in proc.stdout
