"""UKF-specific checks: weights, sigma points, the robust square root, redrawing, parameters."""

from __future__ import annotations

import numpy as np
import pytest
from filter_scenarios import two_robot_circles

from estimators.base import Belief, Measurements
from estimators.ukf import UKF, robust_cholesky


@pytest.mark.parametrize("n", [1, 3, 11, 34])
def test_default_weights_non_negative_and_normalised(n):
    Wm, Wc, c = UKF().weights(n)
    assert Wm.shape == Wc.shape == (2 * n + 1,)
    assert np.all(Wc >= 0) and np.all(Wm >= 0)
    assert np.isclose(Wm.sum(), 1.0)
    assert np.isclose(c, np.sqrt(n))


@pytest.mark.parametrize("params", [{}, {"alpha": 0.5, "beta": 2.0, "kappa": 1.0},
                                    {"alpha": 1e-3, "beta": 2.0, "kappa": 0.0}])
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
    np.testing.assert_allclose(np.einsum("s,ksi,ksj->kij", Wc, dev, dev), cov, rtol=1e-9,
                               atol=1e-9)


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
    after_first = ukf.update(predicted, system, Measurements(meas.z, vis & (np.arange(
        system.n_measurements) == j1)))
    system.measured.clear()
    ukf.update(predicted, system, meas)
    assert [j for j, _ in system.measured] == [j1, j2]  # pairs order
    n = system.n
    expected_first, _ = ukf.sigma_points(predicted.mean, predicted.cov)
    expected_second, _ = ukf.sigma_points(after_first.mean, after_first.cov)
    np.testing.assert_array_equal(system.measured[0][1].reshape(2, 2 * n + 1, n),
                                  expected_first)
    np.testing.assert_allclose(system.measured[1][1].reshape(2, 2 * n + 1, n),
                               expected_second, rtol=1e-12, atol=1e-12)


def test_process_noise_is_added_at_the_prior_mean():
    case = two_robot_circles(K=2, steps=1, seed=4)
    system, u = case.system, case.controls[0]
    prior = case.prior
    tiny = Belief(prior.mean, prior.cov * 1e-18)
    out = UKF().predict(tiny, system, u)
    np.testing.assert_allclose(out.cov, system.process_noise(prior.mean), rtol=1e-6,
                               atol=1e-15)
    np.testing.assert_allclose(out.mean, system.motion(prior.mean, u), atol=1e-9)


@pytest.mark.parametrize("kwargs, name", [({"alpha": 0.0}, "alpha"), ({"alpha": -1}, "alpha"),
                                          ({"beta": np.nan}, "beta"),
                                          ({"kappa": np.inf}, "kappa"),
                                          ({"alpha": "1"}, "alpha")])
def test_bad_parameters_raise(kwargs, name):
    with pytest.raises(ValueError, match=rf"^estimator\.{name}\b"):
        UKF(**kwargs)


def test_kappa_too_negative_for_the_state_raises():
    case = two_robot_circles(K=1, steps=1)
    ukf = UKF(kappa=-case.system.n)
    with pytest.raises(ValueError, match=r"^estimator\.kappa\b"):
        ukf.predict(case.prior, case.system, case.controls[0])
