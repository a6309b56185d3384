"""iCEM: the colored noise has the spectrum it claims, the warm start is shifted exactly, and
with ``beta = 0`` and no warm start iCEM is cem draw for draw.
"""

from __future__ import annotations

import numpy as np
import pytest

from activeslam.optimizers.cem import CrossEntropy
from activeslam.optimizers.icem import ICem, colored_noise, powerlaw_correlation
from activeslam.optimizers.runner import minimize
from activeslam.testing.optimizers import floor_problem


@pytest.fixture(scope="module")
def problem():
    return floor_problem()


@pytest.mark.parametrize("beta", [1.0, 2.0])
def test_noise_spectrum_has_the_slope_beta(beta):
    """The mean periodogram of long series falls as ``f^-beta`` (log-log slope within 0.15)."""
    n, k = 256, 400
    e = colored_noise(k, (np.arange(n),), n, beta, np.random.default_rng(0))
    power = (np.abs(np.fft.rfft(e, axis=1)) ** 2).mean(axis=0)
    f = np.fft.rfftfreq(n)
    band = (f > 4 / n) & (f < 0.25)  # away from the lowest bins and the window's leakage floor
    slope = np.polyfit(np.log(f[band]), np.log(power[band]), 1)[0]
    assert slope == pytest.approx(-beta, abs=0.15)


def test_noise_has_unit_variance_and_the_stated_correlation():
    series = (np.array([0, 2, 4, 6, 8, 9]), np.array([1, 3, 5]))
    e = colored_noise(200_000, series, 11, 2.0, np.random.default_rng(1))
    np.testing.assert_allclose(e.var(axis=0), 1.0, atol=0.02)
    corr = np.corrcoef(e[:, series[0]].T)
    np.testing.assert_allclose(corr, powerlaw_correlation(6, 2.0), atol=0.01)
    assert abs(np.corrcoef(e[:, 0], e[:, 1])[0, 1]) < 0.01  # two series: independent
    assert abs(np.corrcoef(e[:, 10], e[:, 0])[0, 1]) < 0.01  # in no series: white


def test_beta_zero_correlation_is_white():
    np.testing.assert_allclose(powerlaw_correlation(7, 0.0), np.eye(7), rtol=0, atol=1e-15)


def test_icem_at_beta_zero_is_cem_bit_for_bit(problem):
    """Same settings, same seed: the same plan, cost and history (a real preset)."""
    settings = {
        "population": 20,
        "rho": 0.2,
        "keep_elites": 3,
        "population_decay": 1.25,
        "std_smoothing": 0.5,
    }
    budget = {"max_rollouts": 150}
    cem = minimize(CrossEntropy(**settings), problem, np.random.default_rng(7), budget)
    icem = minimize(ICem(beta=0.0, **settings), problem, np.random.default_rng(7), budget)
    np.testing.assert_array_equal(icem.theta, cem.theta)
    assert icem.cost == cem.cost
    assert icem.history["best"].tolist() == cem.history["best"].tolist()


def test_colored_draws_are_correlated_along_each_robots_segments(problem):
    """At ``beta = 2`` the noise, read back in the chart coordinates, correlates neighbouring
    segments' accelerations as :func:`powerlaw_correlation` says; at 0 it does not.
    """
    space = problem.space
    acc = space.series()[0]
    for beta, expected in ((2.0, powerlaw_correlation(acc.size, 2.0)[0, 1]), (0.0, 0.0)):
        opt = ICem(beta=beta, population=20_000, population_decay=1.0)
        opt.start(space, np.random.default_rng(3))
        opt.tell(np.zeros((1, space.dim)), np.array([1.0]))
        e = opt.ask(np.random.default_rng(4)) @ space.axes().T  # back to per-entry noise
        lag1 = np.corrcoef(e[:, acc[0]], e[:, acc[1]])[0, 1]
        assert lag1 == pytest.approx(expected, abs=0.03)
        np.testing.assert_allclose(e.var(axis=0), 1.0, atol=0.05)


def test_shift_moves_every_series_on_by_the_steps(problem):
    """``SearchSpace.shift`` in chart coordinates: entry ``i`` takes entry ``i + steps`` of its
    series, the last repeated, every series at once (exact up to round-off).
    """
    space = problem.space
    z = np.random.default_rng(5).standard_normal((3, space.dim))
    u = space.centre + z @ space.root.T
    shifted = space.centre + space.shift(z, 2) @ space.root.T
    for idx in space.series():
        expected = np.concatenate([u[:, idx[2:]], np.repeat(u[:, idx[-1:]], 2, axis=1)], axis=1)
        np.testing.assert_allclose(shifted[:, idx], expected, atol=1e-10)
    np.testing.assert_allclose(space.shift(z, 0), z, atol=1e-10)


def test_warm_start_puts_the_shifted_points_in_the_first_batch_only(problem):
    space = problem.space
    previous = np.random.default_rng(6).standard_normal((3, space.dim))
    opt = ICem(population=10, population_decay=1.0)
    opt.warm_start(previous)
    opt.start(space, np.random.default_rng(0))
    opt.tell(np.zeros((1, space.dim)), np.array([1.0]))
    first = opt.ask(np.random.default_rng(1))
    assert first.shape == (13, space.dim)
    np.testing.assert_allclose(first[-3:], space.shift(previous, 1), atol=1e-12)
    opt.tell(first, np.arange(13.0))
    assert opt.ask(np.random.default_rng(2)).shape == (10, space.dim)
    opt.start(space, np.random.default_rng(0))  # a restart: no warm points left
    opt.tell(np.zeros((1, space.dim)), np.array([1.0]))
    assert opt.ask(np.random.default_rng(1)).shape == (10, space.dim)
