"""UKF-specific checks: weights, sigma points, the robust square root, redrawing, parameters,
and the local sigma-point sets (``local=True``) against independent dense forms of the same
derivation (``estimators/ukf.py``).
"""

from __future__ import annotations

import numpy as np
import pytest
from filter_scenarios import two_robot_circles

from activeslam.estimators.base import Belief, Measurements
from activeslam.estimators.ukf import UKF, robust_cholesky


@pytest.mark.parametrize("n", [1, 3, 11, 34])
def test_default_weights_non_negative_and_normalised(n):
    Wm, Wc, c = UKF().weights(n)
    assert Wm.shape == Wc.shape == (2 * n + 1,)
    assert np.all(Wc >= 0) and np.all(Wm >= 0)
    assert np.isclose(Wm.sum(), 1.0)
    assert np.isclose(c, np.sqrt(n))


@pytest.mark.parametrize(
    "params",
    [{}, {"alpha": 0.5, "beta": 2.0, "kappa": 1.0}, {"alpha": 1e-3, "beta": 2.0, "kappa": 0.0}],
)
def test_sigma_points_reproduce_mean_and_covariance(params):
    ukf = UKF(**params)
    rng = np.random.default_rng(0)
    k, n = 3, 6
    mean = rng.standard_normal((k, n))
    M = rng.standard_normal((k, n, n))
    cov = M @ np.swapaxes(M, 1, 2) + 0.1 * np.eye(n)
    X, L = ukf.sigma_points(mean, cov)
    Wm, Wc, _ = ukf.weights(n)
    assert X.shape == (k, 2 * n + 1, n)
    np.testing.assert_allclose(L @ np.swapaxes(L, 1, 2), cov, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.einsum("s,ksi->ki", Wm, X), mean, rtol=1e-9, atol=1e-9)
    dev = X - mean[:, None]
    np.testing.assert_allclose(np.einsum("s,ksi,ksj->kij", Wc, dev, dev), cov, rtol=1e-9, atol=1e-9)


def test_robust_cholesky_handles_singular_and_slightly_indefinite():
    rng = np.random.default_rng(1)
    M = rng.standard_normal((5, 3))
    singular = M @ M.T  # rank 3
    good = np.eye(5) * 2.0
    w, V = np.linalg.eigh(singular)
    w[0] = -1e-13 * w[-1]  # round-off made it indefinite
    indefinite = (V * w) @ V.T
    P = np.stack([good, singular, indefinite])
    L = robust_cholesky(P)
    assert np.all(np.isfinite(L))
    np.testing.assert_allclose(L @ np.swapaxes(L, 1, 2), P, atol=1e-8 * np.abs(P).max())
    # a failing sample does not change another sample's factor
    np.testing.assert_array_equal(L[0], np.linalg.cholesky(good))


class RecordingSystem:
    """A System proxy that records the points ``measure`` is evaluated at."""

    has_structure = False

    def __init__(self, system):
        self._system = system
        self.measured = []

    def __getattr__(self, name):
        return getattr(self._system, name)

    def measure(self, x, j):
        self.measured.append((j, x.copy()))
        return self._system.measure(x, j)


def test_update_redraws_sigma_points_from_the_current_belief():
    case = two_robot_circles(K=2, steps=1, seed=4)
    ukf = UKF()
    system = RecordingSystem(case.system)
    predicted = ukf.predict(case.prior, system, case.controls[0])
    vis = np.zeros((2, system.n_measurements), dtype=bool)
    j1, j2 = np.flatnonzero(case.measurements[0].visible[0])[:2]
    vis[:, [j1, j2]] = True
    meas = Measurements(case.measurements[0].z, vis)
    after_first = ukf.update(
        predicted, system, Measurements(meas.z, vis & (np.arange(system.n_measurements) == j1))
    )
    system.measured.clear()
    ukf.update(predicted, system, meas)
    assert [j for j, _ in system.measured] == [j1, j2]  # pairs order
    n = system.n
    expected_first, _ = ukf.sigma_points(predicted.mean, predicted.cov)
    expected_second, _ = ukf.sigma_points(after_first.mean, after_first.cov)
    np.testing.assert_array_equal(system.measured[0][1].reshape(2, 2 * n + 1, n), expected_first)
    np.testing.assert_allclose(
        system.measured[1][1].reshape(2, 2 * n + 1, n), expected_second, rtol=1e-12, atol=1e-12
    )


def test_process_noise_is_added_at_the_prior_mean():
    case = two_robot_circles(K=2, steps=1, seed=4)
    system, u = case.system, case.controls[0]
    prior = case.prior
    tiny = Belief(prior.mean, prior.cov * 1e-18)
    out = UKF().predict(tiny, system, u)
    np.testing.assert_allclose(out.cov, system.process_noise(prior.mean), rtol=1e-6, atol=1e-15)
    np.testing.assert_allclose(out.mean, system.motion(prior.mean, u), atol=1e-9)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"alpha": 0.0}, "alpha"),
        ({"alpha": -1}, "alpha"),
        ({"beta": np.nan}, "beta"),
        ({"kappa": np.inf}, "kappa"),
        ({"alpha": "1"}, "alpha"),
    ],
)
def test_bad_parameters_raise(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name}\b"):  # the argument; the app adds estimator.
        UKF(**kwargs)


def test_kappa_too_negative_for_the_state_raises():
    case = two_robot_circles(K=1, steps=1)
    ukf = UKF(kappa=-case.system.n)
    with pytest.raises(ValueError, match=r"^estimator\.kappa\b"):
        ukf.predict(case.prior, case.system, case.controls[0])


# ------------------------------------------------------------------ local sigma points
class StructuredRecordingSystem(RecordingSystem):
    """As RecordingSystem, but declaring the structure, so the local path runs."""

    has_structure = True


def _visible_case(seed=4):
    case = two_robot_circles(K=3, steps=1, seed=seed)
    ukf = UKF()
    predicted = ukf.predict(case.prior, case.system, case.controls[0])
    meas = case.measurements[0]
    j = int(np.flatnonzero(meas.visible.all(axis=0))[0])
    only = Measurements(meas.z, np.zeros_like(meas.visible))
    only.visible[:, j] = True
    return case, predicted, only, j


def test_local_update_is_the_dense_statistically_linearised_kalman_update():
    """One sighting: the local update equals the textbook Kalman update with the dense
    ``H = [H~ on the five columns, 0 elsewhere]``, ``H~ = (P_cc^-1 C_cc)^T`` from the five-state
    sigma points (weights of dimension 5), the sigma-point ``S`` and ``z^``.
    """
    case, predicted, meas, j = _visible_case()
    system, ukf = case.system, UKF()
    m, P = predicted.mean, predicted.cov
    cols = system.measurement_columns(j)
    Wm, Wc, _ = ukf.weights(5)
    Xc, _ = ukf.sigma_points(m[:, cols], P[:, cols][:, :, cols])
    X = np.repeat(m[:, None], 11, axis=1)
    X[:, :, cols] = Xc
    Z = np.stack([system.measure(X[:, i], j) for i in range(11)], axis=1)  # (k, 11, 2)
    zhat = np.einsum("s,ksq->kq", Wm, Z)
    dZ, dX = Z - zhat[:, None], Xc - m[:, None, cols]
    S = np.einsum("s,ksa,ksb->kab", Wc, dZ, dZ) + system.measurement_noise(j)
    Ccc = np.einsum("s,ksa,ksb->kab", Wc, dX, dZ)  # (k, 5, 2)
    H = np.zeros((m.shape[0], 2, system.n))
    H[:, :, cols] = np.swapaxes(np.linalg.solve(P[:, cols][:, :, cols], Ccc), 1, 2)
    gain = P @ np.swapaxes(H, 1, 2) @ np.linalg.inv(S)
    want_m = m + (gain @ (meas.z[:, j] - zhat)[..., None])[..., 0]
    want_P = P - gain @ S @ np.swapaxes(gain, 1, 2)
    got = ukf.update(predicted, system, meas)
    np.testing.assert_allclose(got.mean, want_m, rtol=0, atol=1e-12 * np.abs(want_m).max())
    np.testing.assert_allclose(got.cov, want_P, rtol=0, atol=1e-12 * np.abs(want_P).max())
    zi, Si = ukf.innovation(predicted, system, meas, j)
    np.testing.assert_allclose(zi, meas.z[:, j] - zhat, atol=1e-14)
    np.testing.assert_allclose(Si, S, rtol=1e-12)


def test_local_predict_is_the_dense_statistically_linearised_propagation():
    """Predict: robot block from the 3R-state sigma points (+ Q at the prior mean), the
    robot-landmark block ``A P_rl`` with ``A = Cov(f, x_r) P_rr^-1``, landmarks unchanged.
    """
    case = two_robot_circles(K=3, steps=1, seed=5)
    system, ukf, u = case.system, UKF(), case.controls[0]
    m, P = case.prior.mean, case.prior.cov
    d = 3 * system.n_robots
    Wm, Wc, _ = ukf.weights(d)
    Xr, _ = ukf.sigma_points(m[:, :d], P[:, :d, :d])
    X = np.repeat(m[:, None], 2 * d + 1, axis=1)
    X[:, :, :d] = Xr
    Y = np.stack([system.motion(X[:, i], u)[:, :d] for i in range(2 * d + 1)], axis=1)
    mean_r = np.einsum("s,ksd->kd", Wm, Y)  # headings far from +-pi: a plain mean suffices
    dY, dX = Y - mean_r[:, None], Xr - m[:, None, :d]
    A = np.swapaxes(np.linalg.solve(P[:, :d, :d], np.einsum("s,ksa,ksb->kab", Wc, dX, dY)), 1, 2)
    got = ukf.predict(case.prior, system, u)
    Q = system.process_noise(m)
    np.testing.assert_allclose(got.mean[:, :d], mean_r, atol=1e-12)
    np.testing.assert_array_equal(got.mean[:, d:], m[:, d:])
    np.testing.assert_allclose(
        got.cov[:, :d, :d], np.einsum("s,ksa,ksb->kab", Wc, dY, dY) + Q[:, :d, :d], atol=1e-14
    )
    np.testing.assert_allclose(got.cov[:, :d, d:], A @ P[:, :d, d:], atol=1e-14)
    np.testing.assert_array_equal(got.cov[:, d:, d:], P[:, d:, d:])
    np.testing.assert_array_equal(got.cov, np.swapaxes(got.cov, 1, 2))


def test_local_sets_touch_only_the_sightings_states():
    """The measurement is evaluated at 11 points per sample: the five touched states at the
    5-dimensional sigma points, every other state at the mean.
    """
    case, predicted, meas, j = _visible_case(seed=6)
    system = StructuredRecordingSystem(case.system)
    UKF().update(predicted, system, meas)
    ((jj, pts),) = system.measured
    k, n = predicted.mean.shape
    pts = pts.reshape(k, 11, n)
    cols = case.system.measurement_columns(j)
    others = np.setdiff1d(np.arange(n), cols)
    assert jj == j
    np.testing.assert_array_equal(
        pts[:, :, others], np.repeat(predicted.mean[:, None, others], 11, axis=1)
    )
    want, _ = UKF().sigma_points(predicted.mean[:, cols], predicted.cov[:, cols][:, :, cols])
    np.testing.assert_array_equal(pts[:, :, cols], want)


def test_local_and_classic_agree_in_the_near_linear_regime():
    """With a small covariance the measurement and motion are nearly linear over the sigma
    points, where any UKF tends to the EKF: the local and the classic forms agree closely.
    """
    case = two_robot_circles(K=2, steps=3, seed=7)
    small = Belief(case.prior.mean, case.prior.cov * 1e-4)
    a, b = small, small
    for t in range(3):
        a = UKF().step(a, case.system, case.controls[t], case.measurements[t])
        b = UKF(local=False).step(b, case.system, case.controls[t], case.measurements[t])
    # the forms differ at second order in the spread; a wrong robot-landmark block (e.g. A = I)
    # is off by O(1)
    assert np.abs(a.cov - b.cov).max() <= 1e-3 * np.abs(b.cov).max()
    assert np.abs(a.mean - b.mean).max() <= 1e-5


def test_local_kappa_is_checked_on_the_local_dimension():
    case, predicted, meas, _ = _visible_case()
    with pytest.raises(ValueError, match=r"^estimator\.kappa\b"):  # 5 + kappa = 0
        UKF(kappa=-5.0).update(predicted, case.system, meas)


def test_local_flag_must_be_a_bool():
    with pytest.raises(ValueError, match=r"^local\b"):  # the argument; the app adds estimator.
        UKF(local="yes")
