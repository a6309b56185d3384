"""Controls, eq. (29): piecewise-constant angular acceleration over S segments."""

import numpy as np
import pytest

from activeslam.controls import PiecewiseAcceleration


def make(R=1, S=3, N=100, dt=0.1, omega0=0.0):
    return PiecewiseAcceleration(R, S, N, dt, np.full(R, 0.3), np.full(R, omega0))


def test_durations_normalised_positive_and_sum_to_horizon():
    ctl = make(R=2, S=4)
    rng = np.random.default_rng(0)
    thetas = rng.uniform(0.1, 5.0, (7, ctl.dim))
    durations, acc = ctl.split(thetas)
    assert durations.shape == acc.shape == (7, 2, 4)
    assert np.all(durations > 0)
    np.testing.assert_allclose(durations.sum(-1), ctl.horizon)


def test_omega_integrates_piecewise_constant_acceleration():
    # 2 segments of equal length: +a for the first half, -a for the second -> triangle profile
    ctl = make(S=2, N=100, dt=0.1, omega0=0.05)
    theta = np.array([[1.0, 0.02, 1.0, -0.02]])
    acc = ctl.accelerations(theta)[0, :, 0]
    np.testing.assert_allclose(acc[:50], 0.02, rtol=1e-12)
    np.testing.assert_allclose(acc[50:], -0.02, rtol=1e-12)
    mean = ctl.omegas(theta)[0, :, 0]  # mean rate over each step
    omega = mean - 0.5 * 0.1 * acc  # omega(t_k)
    assert omega[0] == pytest.approx(0.05)
    np.testing.assert_allclose(np.diff(omega), acc[:-1] * 0.1)  # eq. (29)
    assert omega.argmax() == 50
    # the heading change is the exact integral of the triangle profile omega(t):
    # omega0 T + 2 * (a (T/2)^2 / 2) = 0.05 * 10 + 0.02 * 5^2
    assert mean.sum() * 0.1 == pytest.approx(0.05 * 10.0 + 0.02 * 5.0 ** 2, rel=1e-12)


def test_a_step_straddling_a_segment_end_takes_the_mean_acceleration():
    # the first segment ends at 2.65 s, inside step 26 = [2.6, 2.7]: half of it at +a, half at -a
    ctl = make(S=2, N=100, dt=0.1)
    acc = ctl.accelerations(np.array([[2.65, 0.01, 7.35, -0.01]]))[0, :, 0]
    np.testing.assert_allclose(acc[:26], 0.01, rtol=1e-9)
    assert acc[26] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(acc[27:], -0.01, rtol=1e-9)
    # so omega(t_k) is the continuous one at every step: peak 2.65 s * 0.01 at the end
    omega_end = ctl.omegas(np.array([[2.65, 0.01, 7.35, -0.01]]))[0, :, 0] - 0.05 * acc
    assert omega_end[27] == pytest.approx(0.01 * 2.65 - 0.01 * 0.05, rel=1e-9)


def test_controls_hold_constant_speed_and_multi_robot_concatenation():
    ctl = PiecewiseAcceleration(2, 1, 10, 0.1, np.array([0.3, 0.4]), np.zeros(2))
    u = ctl.controls(np.array([[1.0, 0.1, 1.0, -0.2]]))
    assert u.shape == (1, 10, 2, 2)
    np.testing.assert_allclose(u[0, :, 0, 0], 0.3)
    np.testing.assert_allclose(u[0, :, 1, 0], 0.4)
    assert u[0, -1, 0, 1] > 0 > u[0, -1, 1, 1]  # robot 1 uses theta[:2], robot 2 theta[2:]


@pytest.mark.parametrize("kwargs, key", [
    ({"segments": 0}, "segments"), ({"horizon_steps": 0}, "horizon_steps"),
    ({"dt": 0.0}, "dt"), ({"speeds": np.array([np.nan])}, "speeds"),
])
def test_bad_arguments_are_named(kwargs, key):
    args = dict(n_robots=1, segments=2, horizon_steps=10, dt=0.1, speeds=np.ones(1),
                initial_omega=np.zeros(1))
    args.update(kwargs)
    with pytest.raises(ValueError, match=key):
        PiecewiseAcceleration(**args)


def test_nonpositive_duration_rejected():
    with pytest.raises(ValueError, match="thetas"):
        make(S=2).split(np.array([[0.0, 0.1, 1.0, 0.1]]))
