"""``backend=torch``: the reference code (rollout loop, System, every estimator) on torch tensors.

The torch path is not a second implementation but the numpy reference run in another array
namespace, so in float64 it must reproduce numpy to round-off: 1e-10 (relative to the largest
entry) on the final covariance, mean, truth and every accumulated quantity, with identical
sighting counts, on every scenario in ``conf/scenario/`` (built from its YAML, five times longer
steps as in ``tests/test_kernel.py``), for every estimator in ``conf/estimator/`` (built from its
YAML: the EKF and the Joseph EKF on their structured path, the UKF and the Joseph UKF on their
local sigma points) and the other path of each family (the dense Joseph EKF, the full-set Joseph
UKF), noisy and noise-free. Runs on the CPU build of torch: no GPU needed (``device=cuda`` is
only checked to be refused where CUDA is missing).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from compose_helpers import FAST, compose_cfg
from filter_scenarios import coarse_scenario, random_plans, relative_error

from activeslam.estimators.base import Estimator
from activeslam.estimators.ekf import EKF
from activeslam.estimators.ukf import UnscentedFilter
from activeslam.experiments.app import build
from activeslam.experiments.registry import make, make_estimator
from activeslam.planning.problem import PlanningProblem
from activeslam.rollout.simulate import simulate, torch_applies

torch = pytest.importorskip("torch")

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((REPO / "conf" / "scenario").glob("*.yaml"))
#: every estimator option, from its YAML, and the other path of each family (dense / full set)
ESTIMATORS = {
    p.stem: make_estimator(p.stem) for p in sorted((REPO / "conf" / "estimator").glob("*.yaml"))
}
ESTIMATORS["joseph_ekf-dense"] = make_estimator("joseph_ekf", structured=False)
ESTIMATORS["joseph_ukf-full"] = make_estimator("joseph_ukf", local=False)
TOL = 1e-10
CUDA = torch.cuda.is_available()


def _run(sc, est, controls, seed, backend):
    rng = None if seed is None else np.random.default_rng(seed)
    return simulate(
        sc.system,
        est,
        sc.true_initial_state(),
        sc.prior_cov(),
        controls,
        rng,
        sc.obstacle_list,
        backend=backend,
    )


def _assert_match(got, ref):
    for a, b in (
        (got.final_belief.cov, ref.final_belief.cov),
        (got.final_belief.mean, ref.final_belief.mean),
        (got.final_true, ref.final_true),
        (got.information_gain, ref.information_gain),
        (got.min_clearance, ref.min_clearance),
        (got.control_sq, ref.control_sq),
    ):
        assert isinstance(a, np.ndarray)  # every backend returns numpy
        assert relative_error(a, b) <= TOL
    for name in ("landmark_sightings", "robot_sightings", "mutual_steps"):
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name))
    assert got.sensing_steps == ref.sensing_steps


@pytest.mark.parametrize("noisy", [False, True], ids=["noise_free", "noisy"])
@pytest.mark.parametrize("name", list(ESTIMATORS))
@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_torch_matches_numpy_on_every_scenario(path, name, noisy):
    sc = coarse_scenario(path)
    est = ESTIMATORS[name]
    assert torch_applies(sc.system, est)
    controls = sc.controls_map().controls(random_plans(sc, 3, 1))
    seed = 5 if noisy else None
    ref = _run(sc, est, controls, seed, "numpy")
    got = _run(sc, est, controls, seed, "torch")
    _assert_match(got, ref)
    assert ref.landmark_sightings.sum() + ref.robot_sightings.sum() > 0  # updates compared too


def test_every_estimator_option_is_covered():
    """The parametrisation above holds every option of ``conf/estimator/`` and both paths of
    each family (structured / dense EKF, local / full-set UKF).
    """
    options = {p.stem for p in (REPO / "conf" / "estimator").glob("*.yaml")}
    assert {"ekf", "joseph_ekf", "ukf", "joseph_ukf"} <= options <= set(ESTIMATORS)
    paths = {
        (type(e).__name__, e.local)
        if isinstance(e, UnscentedFilter)
        else (type(e).__name__, e.structured)
        for e in ESTIMATORS.values()
    }
    assert {
        ("JosephEKF", False),
        ("JosephUKF", False),
        ("UKF", True),
        ("JosephUKF", True),
        ("EKF", True),
        ("JosephEKF", True),
    } <= paths


def test_config_selects_torch_and_the_costs_match():
    cfgs = {
        b: compose_cfg(["scenario=two_robot_obstacle", f"backend={b}"]) for b in ("numpy", "torch")
    }
    problems = {b: build(cfg)[1] for b, cfg in cfgs.items()}
    assert problems["torch"].backend == "torch" and problems["torch"].device == "cpu"
    thetas = random_plans(problems["numpy"].scenario, 4, 3)
    want = problems["numpy"].evaluate(thetas)
    got = problems["torch"].evaluate(thetas)
    assert relative_error(got.total, want.total) <= TOL
    for key in want.terms:
        assert relative_error(got.terms[key], want.terms[key]) <= TOL, key
    # a recording (figures) runs on the reference path, whatever the backend
    rec = problems["torch"].simulate(thetas[:1], None, record=True)
    assert rec.recording is not None


def test_sigma_point_square_root_fallbacks_on_torch():
    """The UKF's square root on torch takes the reference's fallbacks (torch's ``cholesky_ex``
    reports the failing matrices): a positive definite sample keeps its plain factor, a singular
    and a slightly indefinite one get a root of the same ``L L^T`` as numpy's, and the
    ``"eigh"`` root reproduces ``P`` too.
    """
    from activeslam.core.linalg import psd_sqrt

    rng = np.random.default_rng(1)
    M = rng.standard_normal((5, 3))
    singular = M @ M.T  # rank 3: plain Cholesky fails, a jitter rescues it
    w, V = np.linalg.eigh(singular)
    w[0] = -1e-6 * w[-1]  # clearly indefinite: every jitter fails, the eigen-root takes over
    P = np.stack([np.eye(5) * 2.0, singular, (V * w) @ V.T])
    for method in ("cholesky", "eigh"):
        ref = psd_sqrt(P, method)
        got = psd_sqrt(torch.as_tensor(P), method)
        assert isinstance(got, torch.Tensor) and got.dtype == torch.float64
        got = got.numpy()
        np.testing.assert_allclose(
            got @ np.swapaxes(got, 1, 2),
            ref @ np.swapaxes(ref, 1, 2),
            rtol=0,
            atol=1e-12 * np.abs(P).max(),
        )
    got = psd_sqrt(torch.as_tensor(P)).numpy()
    np.testing.assert_allclose(got[0], np.linalg.cholesky(P[0]), rtol=0, atol=1e-15)
    assert np.allclose(np.triu(got[1], 1), 0.0)  # the jittered factor is a Cholesky factor


class NumpyOnlyFilter(Estimator):
    """A plug-in estimator as a user writes it, on numpy (``array_api`` left at ``False``)."""

    name = "numpy_only"

    def __init__(self):
        self.inner = EKF()

    def __repr__(self) -> str:
        return "NumpyOnlyFilter()"

    def predict(self, belief, system, u):
        return self.inner.predict(belief, system, np.asarray(u))

    def update(self, belief, system, measurements):
        return self.inner.update(belief, system, measurements)


def test_estimators_not_on_the_array_api_are_refused_naming_them():
    sc = coarse_scenario(SCENARIOS[0])
    controls = sc.controls_map().controls(random_plans(sc, 2, 0))
    plugin = NumpyOnlyFilter()
    assert not torch_applies(sc.system, plugin)
    assert all(torch_applies(sc.system, est) for est in ESTIMATORS.values())
    with pytest.raises(ValueError, match=r"^backend: 'torch' .*NumpyOnlyFilter\(\).*backend=numpy"):
        _run(sc, plugin, controls, None, "torch")
    _run(sc, plugin, controls, None, "numpy")  # the plug-in itself works on the reference
    # ... and a run with it is refused when it is built, before any rollout
    with pytest.raises(ValueError, match=r"^backend: 'torch' .*NumpyOnlyFilter\(\)"):
        PlanningProblem(sc, plugin, make("cost", "terminal_trace"), backend="torch")
    with pytest.raises(ValueError, match=r"^backend: 'torch' keeps no per-step recording"):
        simulate(
            sc.system,
            EKF(),
            sc.true_initial_state(),
            sc.prior_cov(),
            controls,
            record=True,
            backend="torch",
        )


@pytest.mark.parametrize(
    "backend,device,match",
    [
        ("numpy", "cuda", r"^device: 'cuda' needs backend=torch"),
        ("torch", "tpu", r"^device: "),
        ("torch", 3, r"^device: expected a device name"),
    ],
)
def test_bad_device_is_named(backend, device, match):
    sc = coarse_scenario(SCENARIOS[0])
    with pytest.raises(ValueError, match=match):
        PlanningProblem(sc, EKF(), make("cost", "terminal_trace"), backend=backend, device=device)


@pytest.mark.skipif(CUDA, reason="CUDA is available here: device=cuda is valid")
def test_device_cuda_without_cuda_fails_naming_the_key(tmp_path):
    with pytest.raises(ValueError, match=r"^device: 'cuda' requested but CUDA is not available"):
        build(compose_cfg(["backend=torch", "device=cuda"]))
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "activeslam",
            *FAST,
            "backend=torch",
            "device=cuda",
            f"hydra.run.dir={tmp_path}",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 1
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "device" in errors[0], proc.stderr
    assert not (tmp_path / "trajectory.npz").exists()


@pytest.mark.skipif(not CUDA, reason="no CUDA device")
@pytest.mark.parametrize("name", ["joseph_ekf", "ukf", "joseph_ukf-full"])
def test_torch_on_cuda_matches_numpy(name):
    sc = coarse_scenario(SCENARIOS[1])
    est = ESTIMATORS[name]
    controls = sc.controls_map().controls(random_plans(sc, 3, 1))
    ref = _run(sc, est, controls, 5, "numpy")
    got = simulate(
        sc.system,
        est,
        sc.true_initial_state(),
        sc.prior_cov(),
        controls,
        np.random.default_rng(5),
        sc.obstacle_list,
        backend="torch",
        device="cuda",
    )
    _assert_match(got, ref)


def test_gpu_check_script_runs_on_the_cpu():
    proc = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "gpu_check.py"), "--quick"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=False,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "float64 match" in proc.stdout
    if not CUDA:
        assert "no CUDA" in proc.stdout
