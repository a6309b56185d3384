"""Conformance suite: every estimator option in ``conf/estimator/`` passes the same checks.

The ``estimator`` fixture (``tests/conftest.py``) is parametrised over the YAML files, so a new
estimator (one module + one YAML) is tested here without edits. No test branches on the name.

Checks:

* exact Kalman filter on a linear-Gaussian model (against the closed form
  :func:`activeslam.testing.linear_model.kalman_filter`, relative error <= 1e-10);
* symmetric PSD covariance at every step of a 1500-step two-robot horizon with many sightings;
* Monte Carlo consistency (NEES and NIS), see below;
* the batch equals the samples run one by one; an update is the composition of one-sighting
  updates in ``system.pairs`` order; samples that do not see a sighting are left unchanged;
* inputs are never mutated, outputs never alias them;
* a system that wraps headings gives the same belief modulo ``2 pi`` (angles handled);
* bad input raises ``ValueError`` naming the argument;
* where a compiled kernel exists it matches the reference to 1e-12; an estimator on the array
  API (``array_api = True``) runs on torch tensors and matches it to 1e-10, any other is refused
  by ``backend=torch`` naming it.

Monte Carlo consistency (Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to
Tracking and Navigation*, 2001, sec. 5.4): N = 200 runs, vectorised as the batch K, on the
paper's single-robot (n = 11) and two-robot (n = 12) models, 100 steps of dt = 0.05 s
(``tests/filter_scenarios.py``). Each run's true initial state is drawn from the filter's
prior -- robots known to 0.05 m and 0.02 rad, each landmark to 0.3 m per axis, diagonal
(``consistency_prior``) -- so a consistent filter has E[NEES] = n at every step.

* NIS (the standard per-step test): at step t the sum over runs of each visible sighting's
  ``r^T S^-1 r`` (taken with the estimator's own ``innovation``, sequentially in pairs order)
  is chi-square with ``2 * (number of sightings)`` degrees of freedom; the share of steps
  inside its two-sided 95 % band must be >= 0.85. Innovations are white, so out-of-band steps
  are independent (Binomial(100, 0.05): more than 15 happens with probability ~4e-4).
* NEES: the N-run average NEES at step t is chi2(n N) / N under consistency. Estimation errors
  are strongly correlated over time (measured: the per-step share inside the band ranged
  0.68-1.0 over 20 seeds for a consistent filter), so instead of counting steps we require the
  *time average* of the N-run average NEES to lie in the per-step two-sided 95 % band
  ``[chi2_{nN}(0.025), chi2_{nN}(0.975)] / N``. Averaging positively correlated steps does not
  increase the variance, so this band is conservative. Negative control
  (``test_consistency_checks_reject_an_overconfident_filter``): an EKF told the noise is 20 %
  smaller than it is lands at about 1.45 n and fails both checks.

Measured with the EKF over seeds 0-39 (2026-12-13): time-averaged NEES / n in 0.954-1.049
(bands about +-0.058), NIS share inside the band 0.89-0.99.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from filter_scenarios import (
    long_horizon_case,
    masked,
    relative_error,
    run,
    single_robot_mc,
    two_robot_circles,
    two_robot_mc,
)
from omegaconf import OmegaConf
from plugin_dirs import group_configs
from scipy.stats import chi2

from activeslam.estimators.base import Belief, Measurements
from activeslam.estimators.ekf import EKF
from activeslam.experiments.registry import instantiate_option
from activeslam.model.system import wrap_angle
from activeslam.testing.estimators import check_linear_exact


# ---------------------------------------------------------------- linear-Gaussian
def test_exact_on_linear_gaussian_model(estimator):
    for seed in (0, 1):  # two random linear-Gaussian models (activeslam.testing.estimators)
        check_linear_exact(estimator, seed)


# ------------------------------------------------------------------- long horizon
def test_covariance_symmetric_psd_over_long_horizon(estimator):
    case = long_horizon_case()
    worst = {"asym": 0.0, "min_eig": np.inf}

    def check(t, belief):
        P = belief.cov
        assert np.all(np.isfinite(P)) and np.all(np.isfinite(belief.mean)), f"step {t}"
        scale = np.max(np.abs(np.diagonal(P, axis1=1, axis2=2)), axis=1)
        worst["asym"] = max(
            worst["asym"], float(np.max(np.abs(P - np.swapaxes(P, 1, 2)).max((1, 2)) / scale))
        )
        worst["min_eig"] = min(
            worst["min_eig"], float(np.min(np.linalg.eigvalsh(P).min(1) / scale))
        )

    run(estimator, case, every=check)
    assert worst["asym"] <= 1e-12
    assert worst["min_eig"] >= -1e-12


# -------------------------------------------------------------------- Monte Carlo
MC_CASES = {"single_robot": single_robot_mc, "two_robot": two_robot_mc}


def _monte_carlo(estimator, case, filter_system=None):
    """Per-step NEES ``(T, N)``, NIS sums ``(T, N)``, NIS degrees of freedom ``(T, N)`` and n.

    ``filter_system`` (default: the true one) is the model the estimator is given.
    """
    system = case.system if filter_system is None else filter_system
    angles = system.angle_indices
    belief = case.prior
    nees, nis, dof = [], [], []
    for t in range(case.steps):
        belief = estimator.predict(belief, system, case.controls[t])
        meas = case.measurements[t]
        s, d = np.zeros(belief.K), np.zeros(belief.K)
        for j in np.flatnonzero(meas.visible.any(axis=0)):
            r, S = estimator.innovation(belief, system, meas, j)
            vis = meas.visible[:, j]
            q = np.einsum("ki,ki->k", r, np.linalg.solve(S, r[..., None])[..., 0])
            s += np.where(vis, q, 0.0)
            d += 2 * vis
            belief = estimator.update(belief, system, masked(meas, j))
        e = case.truth[t] - belief.mean
        e[:, angles] = wrap_angle(e[:, angles])
        nees.append(np.einsum("ki,ki->k", e, np.linalg.solve(belief.cov, e[..., None])[..., 0]))
        nis.append(s)
        dof.append(d)
    return np.array(nees), np.array(nis), np.array(dof), system.n


@functools.cache
def _monte_carlo_of(option: str, case_name: str):
    estimator = instantiate_option("estimator", OmegaConf.load(group_configs("estimator")[option]))
    return _monte_carlo(estimator, MC_CASES[case_name]())


def nees_check(nees, n):
    """``(passed, time-averaged N-run average NEES, band lo, band hi)``."""
    N = nees.shape[1]
    lo, hi = chi2.ppf([0.025, 0.975], n * N) / N
    avg = float(nees.mean(axis=1).mean())
    return bool(lo <= avg <= hi), avg, lo, hi


def nis_check(nis, dof, min_inside=0.85):
    """``(passed, share of steps whose N-run NIS sum is inside its 95 % band)``."""
    total, D = nis.sum(axis=1), dof.sum(axis=1)
    steps = D > 0
    lo, hi = chi2.ppf(0.025, D[steps]), chi2.ppf(0.975, D[steps])
    inside = float(np.mean((total[steps] >= lo) & (total[steps] <= hi)))
    return inside >= min_inside, inside


@pytest.mark.parametrize("case_name", sorted(MC_CASES))
def test_nees_consistent(estimator_option, case_name):
    nees, _, _, n = _monte_carlo_of(estimator_option, case_name)
    passed, avg, lo, hi = nees_check(nees, n)
    assert passed, f"time-averaged NEES {avg:.3f} outside [{lo:.3f}, {hi:.3f}] (n={n})"


@pytest.mark.parametrize("case_name", sorted(MC_CASES))
def test_nis_consistent(estimator_option, case_name):
    _, nis, dof, _ = _monte_carlo_of(estimator_option, case_name)
    assert np.mean(dof.sum(axis=1) > 0) > 0.9  # the case has sightings at (nearly) every step
    passed, inside = nis_check(nis, dof)
    assert passed, f"only {inside:.2f} of the steps have NIS inside the 95% band"


def test_consistency_checks_reject_an_overconfident_filter():
    """Negative control: the same checks fail for an EKF told the noise is 20 % smaller."""
    case = single_robot_mc()
    s = case.system
    told = dataclasses.replace(
        s,
        wheel_noise_density=0.8 * s.wheel_noise_density,
        measurement_noise_std=0.8 * s.measurement_noise_std,
    )
    nees, nis, dof, n = _monte_carlo(EKF(), case, filter_system=told)
    assert not nees_check(nees, n)[0]
    assert not nis_check(nis, dof)[0]


# ------------------------------------------------------- batching and sequencing
@functools.cache
def _short_circles():
    """The long-horizon case cut to 200 steps (robots start seeing each other at ~100)."""
    case = two_robot_circles(K=4, steps=200, seed=3)
    vis = np.array([m.visible for m in case.measurements])
    # the samples disagree on visibility at some steps, so the partial-update path is used
    assert np.any(vis.any(axis=1) & ~vis.all(axis=1))
    return case


def test_batch_equals_separate_runs(estimator):
    case = _short_circles()
    batch = run(estimator, case)
    for k in range(case.prior.K):
        belief = case.prior[k]
        for t in range(case.steps):
            belief = estimator.step(
                belief, case.system, case.controls[t, k : k + 1], case.measurements[t][k]
            )
        assert relative_error(belief.mean, batch.mean[k : k + 1]) <= 1e-12
        assert relative_error(belief.cov, batch.cov[k : k + 1]) <= 1e-12


def test_update_is_sequential_in_pairs_order(estimator):
    case = _short_circles()
    system, belief = case.system, case.prior
    checked = 0
    for t in range(case.steps):
        belief = estimator.predict(belief, system, case.controls[t])
        meas = case.measurements[t]
        full = estimator.update(belief, system, meas)
        if t % 3 == 0:
            seq = belief
            for j in np.flatnonzero(meas.visible.any(axis=0)):
                seq = estimator.update(seq, system, masked(meas, j))
            assert relative_error(seq.mean, full.mean) <= 1e-12
            assert relative_error(seq.cov, full.cov) <= 1e-12
            checked += int(meas.visible.sum(axis=1).max() > 1)
        belief = full
    assert checked > 30  # many of the checked steps fuse more than one sighting


def test_samples_without_sightings_unchanged(estimator):
    case = _short_circles()
    system = case.system
    belief = estimator.predict(case.prior, system, case.controls[0])
    meas = case.measurements[0]
    vis = meas.visible.copy()
    vis[1] = False  # sample 1 sees nothing
    vis[2, : system.n_measurements // 2] = False  # sample 2 sees only part of it
    z = meas.z.copy()
    z[1] = np.nan  # never read
    out = estimator.update(belief, system, Measurements(z, vis))
    assert np.array_equal(out.mean[1], belief.mean[1])
    assert np.array_equal(out.cov[1], belief.cov[1])
    assert vis[0].any() and not np.array_equal(out.cov[0], belief.cov[0])
    # the other samples are unaffected by sample 2's partial visibility
    alone = estimator.update(belief[[0, 3]], system, Measurements(z[[0, 3]], vis[[0, 3]]))
    assert relative_error(out.cov[[0, 3]], alone.cov) <= 1e-12


# ------------------------------------------------------------------- no mutation
def test_inputs_not_mutated_and_outputs_not_aliased(estimator):
    case = _short_circles()
    system = case.system
    belief = estimator.predict(case.prior, system, case.controls[0])
    u, meas = case.controls[1], case.measurements[0]
    snapshot = [a.copy() for a in (belief.mean, belief.cov, u, meas.z, meas.visible)]
    out = [
        estimator.predict(belief, system, u),
        estimator.update(belief, system, meas),
        estimator.step(belief, system, u, meas),
    ]
    estimator.innovation(belief, system, meas, int(np.flatnonzero(meas.visible[0])[0]))
    for before, after in zip(
        snapshot, (belief.mean, belief.cov, u, meas.z, meas.visible), strict=True
    ):
        assert np.array_equal(before, after)
    for b in out:
        b.mean[...] = -1.0
        b.cov[...] = -1.0
    for before, after in zip(snapshot[:2], (belief.mean, belief.cov), strict=True):
        assert np.array_equal(before, after)


# --------------------------------------------------------------------- angles
class DenseOnlySystem:
    """A System seen through the dense contract only (no structure, no block methods)."""

    has_structure = False

    def __init__(self, system):
        self._system = system

    def __getattr__(self, name):
        if name in (
            "robot_jacobian_blocks",
            "process_noise_blocks",
            "measurement_columns",
            "measurement_jacobian_blocks",
        ):
            raise AttributeError(name)
        return getattr(self._system, name)


class WrappingSystem(DenseOnlySystem):
    """A System whose motion reports headings wrapped to ``[-pi, pi)`` (dense contract only)."""

    def motion(self, x, u):
        out = self._system.motion(x, u)
        idx = self._system.angle_indices
        out[:, idx] = wrap_angle(out[:, idx])
        return out


class StructuredWrappingSystem:
    """As WrappingSystem, but keeping the structure (the estimators' fast / local paths)."""

    has_structure = True

    def __init__(self, system):
        self._system = system

    def __getattr__(self, name):
        return getattr(self._system, name)

    motion = WrappingSystem.motion


@pytest.mark.parametrize("structured", [False, True], ids=["dense_contract", "structured"])
def test_heading_wrapping_does_not_change_the_belief(estimator, structured):
    """The same filter path on a system that wraps its headings and on one that does not
    (the dense contract, and the structured paths an estimator may take on the built-in
    System).
    """
    case = _short_circles()
    system = case.system
    plain_system = system if structured else DenseOnlySystem(system)
    wrapping_system = StructuredWrappingSystem(system) if structured else WrappingSystem(system)
    angles = system.angle_indices
    mean = case.prior.mean.copy()
    mean[:, angles] = np.pi - 0.02  # the heading spread straddles +-pi
    cov = case.prior.cov.copy()
    cov[:, angles, angles] = 0.1**2
    plain = wrapped = Belief(mean, cov)
    u = np.broadcast_to(np.array([[0.3, 0.4], [0.3, 0.2]]), case.controls[0].shape)
    rng = np.random.default_rng(5)
    truth = rng.multivariate_normal(np.zeros(system.n), cov[0], size=mean.shape[0]) + mean
    for _ in range(20):
        truth = system.sample_motion(truth, u, rng)
        meas = system.sample_measurements(truth, rng)
        plain = estimator.step(plain, plain_system, u, meas)
        wrapped = estimator.step(wrapped, wrapping_system, u, meas)
    assert np.any(np.abs(plain.mean[:, angles]) > np.pi)  # the plain heading left [-pi, pi)
    assert np.all(np.abs(wrapped.mean[:, angles]) <= np.pi)
    diff = wrapped.mean - plain.mean
    diff[:, angles] = wrap_angle(diff[:, angles])
    assert np.max(np.abs(diff)) <= 1e-9
    assert relative_error(wrapped.cov, plain.cov) <= 1e-9


# ------------------------------------------------------------------ bad input
def _bad_inputs():
    """``(id, call(estimator, belief, system, u, meas), name the error must mention)``."""

    def with_z(meas, fn):
        z = meas.z.copy()
        fn(z)
        return Measurements(z, meas.visible)

    def nan_on_visible(z):
        z[0, 0, 0] = np.nan

    return [
        ("u_shape", lambda e, b, s, u, m: e.predict(b, s, u[..., 0]), "u"),
        ("u_rows", lambda e, b, s, u, m: e.predict(b, s, u[:-1]), "u"),
        ("u_nan", lambda e, b, s, u, m: e.predict(b, s, u + np.nan), "u"),
        ("belief_type", lambda e, b, s, u, m: e.predict((b.mean, b.cov), s, u), "belief"),
        (
            "belief_dim",
            lambda e, b, s, u, m: e.predict(Belief(b.mean[:, :-1], b.cov[:, :-1, :-1]), s, u),
            "belief",
        ),
        ("measurements_type", lambda e, b, s, u, m: e.update(b, s, m.z), "measurements"),
        (
            "z_columns",
            lambda e, b, s, u, m: e.update(b, s, Measurements(m.z[:, :-1], m.visible[:, :-1])),
            "measurements.z",
        ),
        ("z_rows", lambda e, b, s, u, m: e.update(b, s, m[:-1]), "measurements.z"),
        (
            "z_nan",
            lambda e, b, s, u, m: e.update(b, s, with_z(m, nan_on_visible)),
            "measurements.z",
        ),
        (
            "innovation_z_rows",
            lambda e, b, s, u, m: e.innovation(b, s, m[:-1], 0),
            "measurements.z",
        ),
    ]


@pytest.mark.parametrize("case", _bad_inputs(), ids=lambda c: c[0])
def test_bad_input_raises_value_error_naming_it(estimator, case):
    _, call, name = case
    data = _short_circles()
    meas = data.measurements[0]
    vis = meas.visible.copy()
    vis[0, 0] = True  # the NaN case needs sighting 0 visible in sample 0
    meas = Measurements(meas.z, vis)
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        call(estimator, data.prior, data.system, data.controls[0], meas)


# ------------------------------------------------------------------ compiled rollout
def _circle_rollouts(estimator, noisy: bool, steps: int):
    """``(case, go)``: two robots on circles (3 plans, ``steps`` steps), and ``go(backend)``,
    the rollout of ``estimator`` along them on that backend (the same noise draw each call).
    """
    from activeslam.rollout.simulate import simulate

    case = two_robot_circles(K=3, steps=steps, seed=4)
    controls = np.ascontiguousarray(np.swapaxes(case.controls, 0, 1))
    args = (case.system, estimator, case.prior.mean[0], case.prior.cov[0], controls)

    def go(backend):
        rng = np.random.default_rng(9) if noisy else None
        return simulate(*args, rng, backend=backend)

    return case, go


def _assert_rollouts_match(got, ref, tol: float):
    """Final covariance, mean and information gain within ``tol`` (relative) of the reference,
    and the same sighting counts.
    """
    for a, b in (
        (got.final_belief.cov, ref.final_belief.cov),
        (got.final_belief.mean, ref.final_belief.mean),
        (got.information_gain, ref.information_gain),
    ):
        assert relative_error(a, b) <= tol
    for name in ("landmark_sightings", "robot_sightings", "mutual_steps"):
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=name)


@pytest.mark.parametrize("noisy", [False, True], ids=["noise_free", "noisy"])
def test_compiled_rollout_matches_reference(estimator, noisy):
    """Where a compiled kernel exists for the estimator (``activeslam.rollout.kernel``), the
    rollout it runs matches the numpy reference to 1e-12; where none exists, ``backend="auto"`` is
    the reference and ``backend="numba"`` is refused.
    """
    from activeslam.rollout.simulate import kernel_applies

    case, go = _circle_rollouts(estimator, noisy, steps=300)
    ref = go("numpy")
    if kernel_applies(case.system, estimator):
        _assert_rollouts_match(go("numba"), ref, 1e-12)
    else:
        with pytest.raises(ValueError, match="backend"):
            go("numba")
        np.testing.assert_array_equal(go("auto").final_belief.cov, ref.final_belief.cov)


# ------------------------------------------------------------------ torch backend
@pytest.mark.parametrize("noisy", [False, True], ids=["noise_free", "noisy"])
def test_torch_rollout_matches_reference_or_is_refused(estimator, noisy):
    """An estimator written on the array API (``array_api = True``) runs unchanged on torch
    tensors (``backend="torch"``, CPU here) and matches the numpy reference to 1e-10; one that
    is not is refused with a ``ValueError`` naming the backend and the estimator.
    """
    pytest.importorskip("torch")
    from activeslam.rollout.simulate import torch_applies

    case, go = _circle_rollouts(estimator, noisy, steps=100)
    if not torch_applies(case.system, estimator):
        with pytest.raises(ValueError, match=rf"^backend: 'torch' .*{type(estimator).__name__}"):
            go("torch")
        return
    _assert_rollouts_match(go("torch"), go("numpy"), 1e-10)
