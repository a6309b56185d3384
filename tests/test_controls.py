"""Controls, eq. (29): piecewise-constant angular acceleration over S segments."""

import numpy as np
import pytest

from activeslam.model.controls import PiecewiseAcceleration


def make(R=1, S=3, N=100, dt=0.1, omega0=0.0):
    return PiecewiseAcceleration(R, S, N, dt, np.full(R, 0.3), np.full(R, omega0))


def make_min(R=1, S=3, N=100, dt=0.1, min_duration=0.5):
    return PiecewiseAcceleration(R, S, N, dt, np.full(R, 0.3), np.zeros(R), min_duration)


def test_durations_at_least_the_minimum_and_sum_to_horizon_everywhere_in_the_box():
    ctl = make_min(R=2, S=4)
    rng = np.random.default_rng(0)
    thetas = rng.uniform(0.0, 1.0, (7, ctl.dim))
    thetas[0, ctl.duration_mask()] = 1.0  # box corners are valid plans too
    thetas[1, ctl.duration_mask()] = 0.0
    durations, acc = ctl.split(thetas)
    assert ctl.dim == 2 * 7 and durations.shape == acc.shape == (7, 2, 4)
    assert np.all(durations >= 0.5 - 1e-12)
    np.testing.assert_allclose(durations.sum(-1), ctl.horizon)
    # the acceleration entries are the odd ones and the last of each robot's block
    np.testing.assert_array_equal(acc[:, 0], thetas[:, [1, 3, 5, 6]])


def test_equal_fractions_give_equal_durations():
    ctl = make_min(R=1, S=5)
    theta = np.zeros((1, ctl.dim))
    theta[0, ctl.duration_mask()] = ctl.equal_fractions()
    np.testing.assert_allclose(ctl.split(theta)[0][0, 0], ctl.horizon / 5)


def test_no_flat_direction_each_fraction_moves_its_segment_end():
    """The S-1 fractions map one-to-one to the S-1 segment ends (triangular Jacobian with a
    non-zero diagonal), so no direction of the plan space leaves the plan unchanged.
    """
    ctl = make_min(R=1, S=4)
    theta = np.zeros((1, ctl.dim))
    theta[0, ctl.duration_mask()] = ctl.equal_fractions()

    def ends(th):
        return np.cumsum(ctl.split(th)[0][0, 0])[:-1]

    jac = []
    for i in np.flatnonzero(ctl.duration_mask()):
        step = np.zeros_like(theta)
        step[0, i] = 1e-6
        jac.append((ends(theta + step) - ends(theta - step)) / 2e-6)
    jac = np.array(jac).T  # (ends, fractions)
    np.testing.assert_allclose(np.triu(jac, 1), 0.0, atol=1e-6)
    assert np.all(np.abs(np.diag(jac)) > 1.0)
    assert abs(np.linalg.det(jac)) > 1.0


def test_omega_integrates_piecewise_constant_acceleration():
    # 2 segments of equal length: +a for the first half, -a for the second -> triangle profile
    ctl = make(S=2, N=100, dt=0.1, omega0=0.05)
    theta = np.array([[0.5, 0.02, -0.02]])  # half of the free time (all of it: no minimum)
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
    assert mean.sum() * 0.1 == pytest.approx(0.05 * 10.0 + 0.02 * 5.0**2, rel=1e-12)


def test_a_step_straddling_a_segment_end_takes_the_mean_acceleration():
    # the first segment ends at 2.65 s, inside step 26 = [2.6, 2.7]: half of it at +a, half at -a
    ctl = make(S=2, N=100, dt=0.1)
    acc = ctl.accelerations(np.array([[0.265, 0.01, -0.01]]))[0, :, 0]
    np.testing.assert_allclose(acc[:26], 0.01, rtol=1e-9)
    assert acc[26] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(acc[27:], -0.01, rtol=1e-9)
    # so omega(t_k) is the continuous one at every step: peak 2.65 s * 0.01 at the end
    omega_end = ctl.omegas(np.array([[0.265, 0.01, -0.01]]))[0, :, 0] - 0.05 * acc
    assert omega_end[27] == pytest.approx(0.01 * 2.65 - 0.01 * 0.05, rel=1e-9)


def test_controls_hold_constant_speed_and_multi_robot_concatenation():
    ctl = PiecewiseAcceleration(2, 1, 10, 0.1, np.array([0.3, 0.4]), np.zeros(2))
    u = ctl.controls(np.array([[0.1, -0.2]]))  # S = 1: one acceleration per robot
    assert u.shape == (1, 10, 2, 2)
    np.testing.assert_allclose(u[0, :, 0, 0], 0.3)
    np.testing.assert_allclose(u[0, :, 1, 0], 0.4)
    assert u[0, -1, 0, 1] > 0 > u[0, -1, 1, 1]  # robot 1 uses theta[:1], robot 2 theta[1:]


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"segments": 0}, "segments"),
        ({"horizon_steps": 0}, "horizon_steps"),
        ({"dt": 0.0}, "dt"),
        ({"speeds": np.array([np.nan])}, "speeds"),
    ],
)
def test_bad_arguments_are_named(kwargs, key):
    args = dict(
        n_robots=1,
        segments=2,
        horizon_steps=10,
        dt=0.1,
        speeds=np.ones(1),
        initial_omega=np.zeros(1),
    )
    args.update(kwargs)
    with pytest.raises(ValueError, match=key):
        PiecewiseAcceleration(**args)


def test_fraction_outside_the_box_rejected():
    for bad in (-0.1, 1.5, np.nan):
        with pytest.raises(ValueError, match="thetas"):
            make(S=2).split(np.array([[bad, 0.1, 0.1]]))


def test_minimum_duration_must_leave_free_time():
    with pytest.raises(ValueError, match="min_duration"):
        make_min(S=4, N=100, dt=0.1, min_duration=2.5)  # 4 * 2.5 = T
