"""The SLAM model: analytic Jacobians vs finite differences, noise, visibility, layout, input
checks.
"""

from __future__ import annotations

import numpy as np
import pytest

from activeslam.model.system import System, wrap_angle


def make_system(**overrides):
    kwargs = {
        "n_robots": 2,
        "landmarks": [[1.0, 2.0], [-1.5, 0.5], [3.0, -1.0]],
        "dt": 0.1,
        "wheel_base": 0.4,
        "wheel_noise_density": [[0.05, 0.07], [0.03, 0.04]],
        "measurement_noise_std": [[0.1, 0.2], [0.15, 0.05]],
        "sensing_range": 3.0,
    }
    kwargs.update(overrides)
    return System(**kwargs)


def random_state(system, K=3, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-2, 2, size=(K, system.n))
    x[:, system.angle_indices] = rng.uniform(-np.pi, np.pi, size=(K, system.n_robots))
    return x


def random_controls(system, K=3, seed=1):
    rng = np.random.default_rng(seed)
    return np.stack(
        [rng.uniform(0.1, 0.5, (K, system.n_robots)), rng.uniform(-1, 1, (K, system.n_robots))],
        axis=-1,
    )


def central_difference(fun, x, eps=1e-6):
    """``d fun / dx`` for ``fun: (K, n) -> (K, m)``: ``(K, m, n)``."""
    cols = []
    for i in range(x.shape[1]):
        step = np.zeros_like(x)
        step[:, i] = eps
        cols.append((fun(x + step) - fun(x - step)) / (2 * eps))
    return np.stack(cols, axis=-1)


# ------------------------------------------------------------------ Jacobians
def test_motion_jacobian_matches_finite_differences():
    system = make_system()
    x, u = random_state(system), random_controls(system)
    numeric = central_difference(lambda y: system.motion(y, u), x)
    np.testing.assert_allclose(system.motion_jacobian(x, u), numeric, atol=1e-8)


@pytest.mark.parametrize("j", range(make_system().n_measurements))
def test_measurement_jacobian_matches_finite_differences(j):
    system = make_system()
    x = random_state(system)
    numeric = central_difference(lambda y: system.measure(y, j), x)
    H = system.measurement_jacobian(x, j)
    np.testing.assert_allclose(H, numeric, atol=1e-8)
    assert np.count_nonzero(np.abs(H).sum(axis=(0, 1))) <= 5  # only five columns are touched


def _noisy_motion(system, x, u, w):
    """Eqs. (13)-(15) with measured wheel speeds ``V_i + w_i``: ``w (K, R, 2)``."""
    alpha = system.wheel_base
    speed = u[..., 0] + (w[..., 0] + w[..., 1]) / 2
    omega = u[..., 1] + (w[..., 0] - w[..., 1]) / alpha
    return system.motion(x, np.stack([speed, omega], axis=-1))


def test_noise_gain_matches_finite_differences_and_q_is_g_sigma_gt():
    system = make_system()
    x, u = random_state(system), random_controls(system)
    K, R = x.shape[0], system.n_robots
    numeric = central_difference(
        lambda w: _noisy_motion(system, x, u, w.reshape(K, R, 2)), np.zeros((K, 2 * R))
    )
    G = system.noise_gain(x)
    # a wheel-speed error w held over a step is a wheel-travel increment w dt, on which G acts
    np.testing.assert_allclose(G * system.dt, numeric, atol=1e-8)
    Q = system.process_noise(x)
    np.testing.assert_allclose(
        Q, G @ system.wheel_increment_cov @ np.swapaxes(G, 1, 2), rtol=1e-13, atol=1e-16
    )
    for r in range(R):
        block = slice(3 * r, 3 * r + 3)
        np.testing.assert_allclose(
            system.process_noise_blocks(x)[:, r], Q[:, block, block], rtol=1e-13, atol=1e-16
        )
    mask = np.ones(Q.shape[1:], dtype=bool)
    for r in range(R):
        mask[3 * r : 3 * r + 3, 3 * r : 3 * r + 3] = False
    assert np.all(Q[:, mask] == 0)


def test_structured_blocks_equal_dense_forms():
    system = make_system()
    x, u = random_state(system), random_controls(system)
    F = system.motion_jacobian(x, u)
    for r in range(system.n_robots):
        block = slice(3 * r, 3 * r + 3)
        np.testing.assert_array_equal(system.robot_jacobian_blocks(x, u)[:, r], F[:, block, block])
    off = F - np.eye(system.n)
    for r in range(system.n_robots):
        off[:, 3 * r : 3 * r + 3, 3 * r : 3 * r + 3] = 0
    assert np.all(off == 0)  # identity outside the robot blocks
    for j in range(system.n_measurements):
        H = system.measurement_jacobian(x, j)
        cols = system.measurement_columns(j)
        np.testing.assert_array_equal(system.measurement_jacobian_blocks(x, j), H[:, :, cols])
        np.testing.assert_array_equal(system.measure_all(x)[:, j], system.measure(x, j))


def test_sample_motion_is_f_plus_g_w():
    system = make_system()
    x, u = random_state(system), random_controls(system)
    out = system.sample_motion(x, u, np.random.default_rng(7))
    w = np.random.default_rng(7).standard_normal((x.shape[0], system.n_robots, 2))
    w *= np.sqrt(system.wheel_increment_var)
    expected = system.motion(x, u) + np.einsum(
        "kij,kj->ki", system.noise_gain(x), w.reshape(x.shape[0], -1)
    )
    np.testing.assert_allclose(out, expected, rtol=1e-13, atol=1e-14)


def test_measurement_is_relative_position_in_robot_frame():
    system = make_system()
    x = system.stack_state([[1.0, 1.0, np.pi / 2], [0.0, 0.0, 0.0]])[None]
    # robot 1 looking north sees landmark 0 at (1, 2): 1 m ahead, 0 m to the side
    np.testing.assert_allclose(system.measure(x, 0), [[1.0, 0.0]], atol=1e-15)
    j = [tuple(p) for p in system.pairs].index((0, 1))  # robot 1 sees robot 2 at (0, 0)
    np.testing.assert_allclose(system.measure(x, j), [[-1.0, 1.0]], atol=1e-15)


# ------------------------------------------------------------------ visibility
def test_visibility_uses_the_true_state_and_the_range_inclusively():
    system = make_system(sensing_range=2.0)
    poses = [[0.0, 0.0, 0.3], [10.0, 10.0, 0.0]]
    landmarks = np.array([[2.0, 0.0], [0.0, 2.0 + 1e-9], [1.0, 1.0]])
    x = system.stack_state(poses, landmarks)[None]  # true landmarks differ from system's
    vis = system.visible(x)[0]
    j = {tuple(p): i for i, p in enumerate(system.pairs)}
    assert vis[j[(0, 2)]]  # exactly at the range: seen
    assert not vis[j[(0, 3)]]  # just beyond: not seen
    assert vis[j[(0, 4)]]
    assert not vis[j[(0, 1)]] and not vis[j[(1, 0)]]  # the robots are far apart
    meas = system.sample_measurements(x, np.random.default_rng(0))
    np.testing.assert_array_equal(meas.visible, system.visible(x))
    # the same robot poses with system.landmarks: landmark 0 at (1, 2) is now out of range
    assert not system.visible(system.stack_state(poses)[None])[0, j[(0, 2)]]


def test_measurement_noise_is_the_observers():
    system = make_system()
    for j, (r, _) in enumerate(system.pairs):
        np.testing.assert_array_equal(
            system.measurement_noise(j), np.diag(system.measurement_noise_std[r] ** 2)
        )
    meas = system.sample_measurements(
        random_state(system, K=4000, seed=3), np.random.default_rng(0)
    )
    clean = system.sample_measurements(random_state(system, K=4000, seed=3), None)
    err = meas.z - clean.z
    std = err.std(axis=0)
    np.testing.assert_allclose(std, system.measurement_noise_std[system.pairs[:, 0]], rtol=0.06)


# ---------------------------------------------------------------------- layout
def test_layout_helpers():
    system = make_system()
    R, L = system.n_robots, system.n_landmarks
    assert system.n == 3 * R + 2 * L == 12
    np.testing.assert_array_equal(system.angle_indices, [2, 5])
    assert system.target_index(0) == 0 and system.target_index(1) == 3
    assert system.target_index(R) == 6 and system.target_index(R + 2) == 10
    # pairs: robot 1's landmarks, then the robot it sees; then robot 2's
    expected = [(0, 2), (0, 3), (0, 4), (0, 1), (1, 2), (1, 3), (1, 4), (1, 0)]
    assert [tuple(p) for p in system.pairs] == expected
    assert system.n_measurements == len(expected)
    np.testing.assert_array_equal(system.measurement_columns(3), [0, 1, 2, 3, 4])
    np.testing.assert_array_equal(system.measurement_columns(6), [3, 4, 5, 10, 11])
    x = system.stack_state([[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(x, [1, 2, 3, 4, 5, 6, 1, 2, -1.5, 0.5, 3, -1])
    no_robot_sensing = make_system(robot_sensing=False)
    assert all(t >= R for _, t in no_robot_sensing.pairs)
    lone = make_system(
        landmarks=np.zeros((0, 2)), n_robots=1, wheel_noise_density=0.1, measurement_noise_std=0.1
    )
    assert lone.n_measurements == 0 and lone.n == 3
    np.testing.assert_allclose(
        wrap_angle([np.pi, -np.pi, 3 * np.pi + 0.1]), [-np.pi, -np.pi, -np.pi + 0.1]
    )


def test_system_arrays_are_read_only():
    system = make_system()
    with pytest.raises(ValueError):
        system.landmarks[0, 0] = 5.0
    with pytest.raises(ValueError):
        system.pairs[0, 0] = 5


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "overrides, name",
    [
        ({"n_robots": 0}, "n_robots"),
        ({"n_robots": 1.5}, "n_robots"),
        ({"sensing_range": 0.0}, "sensing_range"),
        ({"sensing_range": -1.0}, "sensing_range"),
        ({"sensing_range": np.nan}, "sensing_range"),
        ({"dt": 0.0}, "dt"),
        ({"wheel_base": -0.4}, "wheel_base"),
        ({"wheel_noise_density": -0.1}, "wheel_noise_density"),
        ({"wheel_noise_density": [[0.1, 0.1]] * 3}, "wheel_noise_density"),
        ({"measurement_noise_std": [0.1, -0.2]}, "measurement_noise_std"),
        ({"measurement_noise_std": np.inf}, "measurement_noise_std"),
        ({"landmarks": [1.0, 2.0, 3.0]}, "landmarks"),
        ({"landmarks": [[1.0, np.nan]]}, "landmarks"),
    ],
)
def test_bad_parameters_raise_value_error_naming_them(overrides, name):
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        make_system(**overrides)


def test_bad_states_and_controls_raise():
    system = make_system()
    with pytest.raises(ValueError, match=r"^u\b"):
        system.check_controls("u", np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"^u\b"):
        system.check_controls("u", np.full((3, 2, 2), np.nan))
    with pytest.raises(ValueError, match=r"^x\b"):
        system.check_state("x", np.zeros((3, system.n + 1)))
    with pytest.raises(ValueError, match=r"^robot_poses\b"):
        system.stack_state([[0, 0, 0]])


def test_process_noise_grows_linearly_with_dt():
    """Q ~ dt (Euler-Maruyama): the increment variance is density^2 dt, so N steps of dt/N add
    up to one step of dt (for a fixed heading the blocks are exactly additive).
    """
    coarse, fine = make_system(dt=0.2), make_system(dt=0.05)
    np.testing.assert_allclose(coarse.wheel_increment_var, coarse.wheel_noise_density**2 * 0.2)
    x = random_state(coarse)
    np.testing.assert_allclose(coarse.process_noise(x), 4 * fine.process_noise(x), rtol=1e-12)


@pytest.mark.parametrize(
    "dt, rate, expected",
    [
        (0.05, 4.0, [k % 5 == 4 for k in range(20)]),  # t_5 = 0.25 s, t_10 = 0.5 s, ...
        (0.25, 4.0, [True] * 20),  # one tick per step
        (0.1, 4.0, [k in (2, 4, 7, 9, 12, 14, 17, 19) for k in range(20)]),  # 0.25 in (0.2, 0.3]
    ],
)
def test_sensing_steps_follow_the_sensor_ticks(dt, rate, expected):
    system = make_system(dt=dt, sensor_rate=rate)
    np.testing.assert_array_equal(system.sensing_steps(20), expected)
    assert make_system(dt=dt).sensing_steps(3).all()  # no rate: every step


def test_step_longer_than_the_sensor_period_is_refused():
    with pytest.raises(ValueError, match="dt: .*sensor_rate"):
        make_system(dt=0.5, sensor_rate=4.0)
