"""Joseph form vs standard form, and the EKFs' structured fast path vs the dense reference."""

from __future__ import annotations

import numpy as np
import pytest
from filter_scenarios import long_horizon_case

from estimators.ekf import (
    EKF,
    JosephEKF,
    joseph_covariance_update,
    kalman_gain,
    standard_covariance_update,
)


def _min_eig_of_symmetric_part(P):
    return np.linalg.eigvalsh(0.5 * (P + np.swapaxes(P, -1, -2))).min(axis=-1)


def test_joseph_form_stays_psd_where_standard_form_goes_indefinite():
    rng = np.random.default_rng(0)
    k, n = 200, 6
    M = rng.standard_normal((k, n, n))
    P = M @ np.swapaxes(M, 1, 2) + 0.1 * np.eye(n)
    H = rng.standard_normal((k, 2, n))
    R = np.broadcast_to(0.05 * np.eye(2), (k, 2, 2))
    K_opt, _ = kalman_gain(P, H, R)
    K_bad = 2.5 * K_opt  # a deliberately sub-optimal gain (e.g. from a stale covariance)
    joseph = joseph_covariance_update(P, H, R, K_bad)
    standard = standard_covariance_update(P, H, K_bad)
    assert np.all(_min_eig_of_symmetric_part(joseph) >= -1e-12 * np.abs(P).max())
    np.testing.assert_allclose(joseph, np.swapaxes(joseph, 1, 2), rtol=0, atol=1e-12 * np.abs(
        P).max())
    assert np.mean(_min_eig_of_symmetric_part(standard) < 0) > 0.9
    # with the optimal gain the two forms agree
    np.testing.assert_allclose(joseph_covariance_update(P, H, R, K_opt),
                               standard_covariance_update(P, H, K_opt), rtol=1e-8, atol=1e-8)


def test_standard_form_negative_variance_scalar_example():
    # P = 1, H = 1, R = 0.1: K_opt = 1/1.1; doubling it gives (1 - K) P < 0
    P, H, R = np.ones((1, 1, 1)), np.ones((1, 1, 1)), 0.1 * np.ones((1, 1, 1))
    K = 2 / 1.1 * np.ones((1, 1, 1))
    assert standard_covariance_update(P, H, K)[0, 0, 0] < 0
    np.testing.assert_allclose(joseph_covariance_update(P, H, R, K)[0, 0, 0],
                               (1 - 2 / 1.1) ** 2 + (2 / 1.1) ** 2 * 0.1)


def _frobenius_rel(a, b):
    return np.linalg.norm(a - b, axis=(-2, -1)) / np.linalg.norm(b, axis=(-2, -1))


@pytest.mark.parametrize("cls", [EKF, JosephEKF], ids=lambda c: c.name)
def test_structured_path_equals_dense_path_over_long_horizon(cls):
    case = long_horizon_case()
    fast, dense = cls(structured=True), cls(structured=False)
    a = b = case.prior
    worst_cov = worst_mean = 0.0
    for t in range(case.steps):
        a = fast.step(a, case.system, case.controls[t], case.measurements[t])
        b = dense.step(b, case.system, case.controls[t], case.measurements[t])
        worst_cov = max(worst_cov, float(_frobenius_rel(a.cov, b.cov).max()))
        worst_mean = max(worst_mean, float((np.linalg.norm(a.mean - b.mean, axis=1)
                                            / np.linalg.norm(b.mean, axis=1)).max()))
    assert worst_cov <= 1e-12
    assert worst_mean <= 1e-12
