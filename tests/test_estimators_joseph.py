"""Joseph form vs standard form (EKF and UKF), and the EKFs' structured fast path vs the dense
reference.
"""

from __future__ import annotations

import numpy as np
import pytest
from filter_scenarios import long_horizon_case, two_robot_circles
from omegaconf import OmegaConf

from activeslam.core.linalg import sym
from activeslam.estimators.ekf import (
    EKF,
    JosephEKF,
    joseph_covariance_update,
    kalman_gain,
    standard_covariance_update,
)
from activeslam.estimators.gaussian import JOSEPH, STANDARD
from activeslam.experiments.registry import CONF_DIR, instantiate_option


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
    np.testing.assert_allclose(
        joseph, np.swapaxes(joseph, 1, 2), rtol=0, atol=1e-12 * np.abs(P).max()
    )
    assert np.mean(_min_eig_of_symmetric_part(standard) < 0) > 0.9
    # with the optimal gain the two forms agree
    np.testing.assert_allclose(
        joseph_covariance_update(P, H, R, K_opt),
        standard_covariance_update(P, H, K_opt),
        rtol=1e-8,
        atol=1e-8,
    )


def test_standard_form_negative_variance_scalar_example():
    # P = 1, H = 1, R = 0.1: K_opt = 1/1.1; doubling it gives (1 - K) P < 0
    P, H, R = np.ones((1, 1, 1)), np.ones((1, 1, 1)), 0.1 * np.ones((1, 1, 1))
    K = 2 / 1.1 * np.ones((1, 1, 1))
    assert standard_covariance_update(P, H, K)[0, 0, 0] < 0
    np.testing.assert_allclose(
        joseph_covariance_update(P, H, R, K)[0, 0, 0], (1 - 2 / 1.1) ** 2 + (2 / 1.1) ** 2 * 0.1
    )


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
        worst_mean = max(
            worst_mean,
            float((np.linalg.norm(a.mean - b.mean, axis=1) / np.linalg.norm(b.mean, axis=1)).max()),
        )
    assert worst_cov <= 1e-12
    assert worst_mean <= 1e-12


# ------------------------------------------------ the composed forms (estimators/gaussian.py)
def _from_yaml(option: str, **overrides):
    cfg = OmegaConf.load(CONF_DIR / "estimator" / f"{option}.yaml")
    return instantiate_option("estimator", OmegaConf.merge(cfg, overrides))


def test_composed_dense_forms_are_the_textbook_forms_for_any_gain():
    """``STANDARD.dense`` / ``JOSEPH.dense`` on ``C = P H^T``, ``S = H P H^T + R`` are
    ``(I - K H) P`` and eq. 12 ``(I - K H) P (I - K H)^T + K R K^T`` for any gain.
    """
    rng = np.random.default_rng(1)
    k, n = 50, 6
    M = rng.standard_normal((k, n, n))
    P = M @ np.swapaxes(M, 1, 2) + 0.1 * np.eye(n)
    H = rng.standard_normal((k, 2, n))
    R = np.broadcast_to(0.05 * np.eye(2), (k, 2, 2))
    C, S = P @ np.swapaxes(H, 1, 2), H @ P @ np.swapaxes(H, 1, 2) + R
    for K in (
        kalman_gain(P, H, R)[0],
        2.5 * kalman_gain(P, H, R)[0],
        rng.standard_normal((k, n, 2)),
    ):
        scale = np.abs(P).max() * (1 + np.abs(K).max()) ** 2
        np.testing.assert_allclose(
            JOSEPH.dense(P, K, C, S),
            joseph_covariance_update(P, H, R, K),
            rtol=0,
            atol=1e-12 * scale,
        )
        np.testing.assert_allclose(
            STANDARD.dense(P, K, C, S),
            sym(standard_covariance_update(P, H, K)),
            rtol=0,
            atol=1e-12 * scale,
        )


def test_sigma_point_joseph_form_stays_psd_for_a_bad_gain():
    """With the sigma-point ``C`` and ``S`` the Joseph form is a congruence of the PSD joint
    covariance of ``(x, z)``, so it stays PSD for a sub-optimal gain; the standard form does
    not.
    """
    case = two_robot_circles(K=3, steps=1, seed=4)
    ukf = _from_yaml("joseph_ukf", local=False)
    meas = case.measurements[0]
    j = int(np.flatnonzero(meas.visible.all(axis=0))[0])
    m, P = case.prior.mean, case.prior.cov
    _, S, C = ukf._moments(m, P, case.system, j)
    K_bad = 2.5 * np.swapaxes(np.linalg.solve(S, np.swapaxes(C, 1, 2)), 1, 2)
    joseph, standard = JOSEPH.dense(P, K_bad, C, S), STANDARD.dense(P, K_bad, C, S)
    assert np.all(_min_eig_of_symmetric_part(joseph) >= -1e-12 * np.abs(P).max())
    assert np.all(_min_eig_of_symmetric_part(standard) < 0)


@pytest.mark.parametrize("local", [True, False], ids=["local", "classic"])
def test_joseph_ukf_equals_ukf_and_stays_symmetric_psd(local):
    """Joseph and standard forms agree in exact arithmetic for the optimal gain: on a
    well-conditioned case the Joseph UKF (from its YAML) tracks the UKF to 1e-10 at every step,
    and its covariance stays exactly symmetric and PSD.
    """
    case = two_robot_circles(K=3, steps=200, seed=4)
    joseph, standard = _from_yaml("joseph_ukf", local=local), _from_yaml("ukf", local=local)
    assert joseph.covariance_update is JOSEPH and standard.covariance_update is STANDARD
    a = b = case.prior
    worst_cov = worst_mean = 0.0
    for t in range(case.steps):
        a = joseph.step(a, case.system, case.controls[t], case.measurements[t])
        b = standard.step(b, case.system, case.controls[t], case.measurements[t])
        worst_cov = max(worst_cov, float(_frobenius_rel(a.cov, b.cov).max()))
        worst_mean = max(
            worst_mean,
            float((np.linalg.norm(a.mean - b.mean, axis=1) / np.linalg.norm(b.mean, axis=1)).max()),
        )
        np.testing.assert_array_equal(a.cov, np.swapaxes(a.cov, 1, 2))
        assert np.all(_min_eig_of_symmetric_part(a.cov) >= -1e-12 * np.abs(a.cov).max())
    assert sum(int(mz.visible.sum()) for mz in case.measurements) > 100  # many updates compared
    assert worst_cov <= 1e-10
    assert worst_mean <= 1e-10


def test_joseph_ukf_has_no_kernel_but_a_torch_path():
    """No compiled kernel exists for the Joseph UKF: ``backend=auto`` runs the reference and
    ``numba`` is refused; the reference is written on the array API (``array_api = True``), so
    ``backend=torch`` runs it (matched to numpy in ``tests/test_torch_backend.py``).
    """
    from activeslam.rollout.simulate import kernel_applies, torch_applies

    case = two_robot_circles(K=1, steps=1, seed=0)
    est = _from_yaml("joseph_ukf")
    assert not kernel_applies(case.system, est)
    assert est.array_api and torch_applies(case.system, est)
