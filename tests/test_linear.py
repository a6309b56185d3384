"""The linear-Gaussian model and its reference Kalman filter.

The reference :func:`activeslam.testing.linear_model.kalman_filter` is itself checked against
Gaussian conditioning of the whole trajectory (the joint Gaussian of all states and all
visible measurements, built from the independent noises), so the conformance suite's "exact on
a linear-Gaussian model" check compares every estimator with a trusted answer.
"""

from __future__ import annotations

import numpy as np
import pytest

from activeslam.testing.linear_model import LinearGaussianModel, kalman_filter


def small_model(seed=0, n=3, p=2, J=2):
    rng = np.random.default_rng(seed)
    A = np.eye(n) + 0.2 * rng.standard_normal((n, n))
    B = rng.standard_normal((n, p))
    G = 0.3 * rng.standard_normal((n, n))
    H = rng.standard_normal((J, 2, n))
    R = np.stack([np.diag([0.3, 0.6]) + 0.1 for _ in range(J)])
    return LinearGaussianModel(A, B, G @ G.T + 0.01 * np.eye(n), H, R)


def joint_conditioning(model, m0, P0, u, z, visible, t_end):
    """``E[x_t | z_1..z_t]``, ``Cov`` by conditioning the joint Gaussian (for t = t_end)."""
    n, T = model.n, t_end + 1
    A, B, Q = model.transition_matrix, model.control_matrix, model.process_noise_cov
    # x_t = A^t x_0 + sum_s A^(t-s) (B u_s + w_s); stack noises e = (x0 - m0, w_1..w_T)
    Ms, means = [], []
    M = np.hstack([np.eye(n), np.zeros((n, n * T))])
    mean = m0.copy()
    for t in range(T):
        M = A @ M
        M[:, n * (t + 1) : n * (t + 2)] += np.eye(n)
        mean = A @ mean + B @ u[t]
        Ms.append(M.copy())
        means.append(mean.copy())
    noise_cov = np.zeros((n * (T + 1), n * (T + 1)))
    noise_cov[:n, :n] = P0
    for t in range(T):
        noise_cov[n * (t + 1) : n * (t + 2), n * (t + 1) : n * (t + 2)] = Q
    rows, obs_mean, obs, R_blocks = [], [], [], []
    for t in range(T):
        for j in np.flatnonzero(visible[t]):
            Hj = model.measurement_matrices[j]
            rows.append(Hj @ Ms[t])
            obs_mean.append(Hj @ means[t])
            obs.append(z[t, j])
            R_blocks.append(model.measurement_noise_covs[j])
    Mx = Ms[-1]
    if not rows:
        return means[-1], Mx @ noise_cov @ Mx.T
    Mz = np.vstack(rows)
    Rz = np.zeros((Mz.shape[0], Mz.shape[0]))
    for i, Rb in enumerate(R_blocks):
        Rz[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = Rb
    Sxx = Mx @ noise_cov @ Mx.T
    Sxz = Mx @ noise_cov @ Mz.T
    Szz = Mz @ noise_cov @ Mz.T + Rz
    gain = np.linalg.solve(Szz, Sxz.T).T
    return (means[-1] + gain @ (np.concatenate(obs) - np.concatenate(obs_mean)), Sxx - gain @ Sxz.T)


def test_reference_filter_equals_joint_gaussian_conditioning():
    model = small_model()
    rng = np.random.default_rng(3)
    T = 6
    m0, P0 = rng.standard_normal(3), np.diag([0.5, 0.2, 0.8])
    u = rng.standard_normal((T, 2))
    z = rng.standard_normal((T, 2, 2))
    visible = rng.random((T, 2)) < 0.6
    visible[1] = False
    means, covs = kalman_filter(model, m0, P0, u, z, visible)
    for t in range(T):
        m, P = joint_conditioning(model, m0, P0, u, z, visible, t)
        np.testing.assert_allclose(means[t], m, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(covs[t], P, rtol=1e-9, atol=1e-10)


def test_dense_contract():
    model = small_model()
    rng = np.random.default_rng(1)
    x, u = rng.standard_normal((4, 3)), rng.standard_normal((4, 2))
    np.testing.assert_allclose(
        model.motion(x, u), x @ model.transition_matrix.T + u @ model.control_matrix.T
    )
    assert model.motion_jacobian(x, u).shape == (4, 3, 3)
    assert model.process_noise(x).shape == (4, 3, 3)
    assert model.n == 3 and model.n_controls == 2 and model.n_measurements == 2
    assert model.angle_indices.size == 0 and not model.has_structure
    for j in range(2):
        np.testing.assert_allclose(model.measure(x, j), model.measure_all(x)[:, j])
        np.testing.assert_allclose(
            model.measurement_jacobian(x, j)[0], model.measurement_matrices[j]
        )
        np.testing.assert_array_equal(model.measurement_noise(j), model.measurement_noise_covs[j])
    meas = model.sample_measurements(x, None)
    assert meas.visible.all() and meas.z.shape == (4, 2, 2)
    # sampled noise has the model's covariance
    big = np.zeros((20000, 3))
    w = model.sample_motion(big, np.zeros((20000, 2)), np.random.default_rng(0))
    np.testing.assert_allclose(
        np.cov(w.T), model.process_noise_cov, atol=0.02 * np.max(model.process_noise_cov)
    )
    v = model.sample_measurements(big, np.random.default_rng(0)).z[:, 1]
    np.testing.assert_allclose(np.cov(v.T), model.measurement_noise_covs[1], atol=0.02)
    with pytest.raises(ValueError, match=r"^u\b"):
        model.check_controls("u", np.zeros((4, 3)))


def _args():
    m = small_model()
    return {
        "transition_matrix": m.transition_matrix,
        "control_matrix": m.control_matrix,
        "process_noise_cov": m.process_noise_cov,
        "measurement_matrices": m.measurement_matrices,
        "measurement_noise_covs": m.measurement_noise_covs,
    }


@pytest.mark.parametrize(
    "key, value",
    [
        ("transition_matrix", np.ones((3, 2))),
        ("transition_matrix", np.full((3, 3), np.nan)),
        ("control_matrix", np.ones((2, 2))),
        ("process_noise_cov", -np.eye(3)),  # negative noise
        ("process_noise_cov", np.array([[1, 0.5, 0], [0, 1, 0], [0, 0, 1.0]])),  # not symmetric
        ("process_noise_cov", np.eye(2)),
        ("measurement_matrices", np.ones((2, 3, 3))),
        ("measurement_noise_covs", np.ones((3, 2, 2))),
        ("measurement_noise_covs", np.stack([np.eye(2), -np.eye(2)])),
        ("measurement_noise_covs", np.stack([np.eye(2), np.zeros((2, 2))])),  # singular
    ],
)
def test_bad_parameters_raise_value_error_naming_them(key, value):
    args = _args()
    args[key] = value
    with pytest.raises(ValueError, match=rf"^{key}\b"):
        LinearGaussianModel(**args)


def test_reference_filter_rejects_bad_input():
    model = small_model()
    good = {
        "prior_mean": np.zeros(3),
        "prior_cov": np.eye(3),
        "controls": np.zeros((2, 2)),
        "z": np.zeros((2, 2, 2)),
        "visible": np.ones((2, 2), dtype=bool),
    }
    for key, value in [
        ("prior_mean", np.zeros(2)),
        ("prior_cov", -np.eye(3)),
        ("controls", np.zeros((2, 3))),
        ("z", np.zeros((3, 2, 2))),
        ("visible", np.ones((2, 3), dtype=bool)),
    ]:
        args = dict(good, **{key: value})
        with pytest.raises(ValueError, match=rf"^{key}\b"):
            kalman_filter(model, **args)
