"""Belief / Measurements validation, the default innovation, and the estimator registry."""

from __future__ import annotations

import numpy as np
import pytest
from filter_scenarios import two_robot_circles
from omegaconf import OmegaConf
from plugin_dirs import group_configs

from activeslam.estimators.base import Belief, Estimator, Measurements
from activeslam.estimators.ekf import EKF, kalman_gain
from activeslam.experiments.registry import CONF_DIR, estimator_options, make_estimator


# ----------------------------------------------------------------- Belief
def _good(K=2, n=3):
    return np.zeros((K, n)), np.tile(np.eye(n), (K, 1, 1))


@pytest.mark.parametrize(
    "mutate, name",
    [
        (lambda m, P: (m[:, :, None], P), "belief.mean"),
        (lambda m, P: (np.where(m == 0, np.nan, m), P), "belief.mean"),
        (lambda m, P: (m, P[:, :2, :2]), "belief.cov"),
        (lambda m, P: (m, P[:1]), "belief.cov"),
        (lambda m, P: (m, np.where(P == 1, np.inf, P)), "belief.cov"),
        (lambda m, P: (m, P + np.triu(np.ones(3), 1)), "belief.cov"),  # not symmetric
        (lambda m, P: (m, P - 2 * np.eye(3)), "belief.cov"),  # not PSD
    ],
)
def test_belief_checked_rejects_bad_priors(mutate, name):
    mean, cov = mutate(*_good())
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        Belief.checked(mean, cov)


def test_belief_tile_and_select():
    b = Belief.tile([1.0, 2.0], np.diag([1.0, 4.0]), 3)
    assert b.K == 3 and b.n == 2
    assert b[1].K == 1 and b[[0, 2]].K == 2
    with pytest.raises(ValueError, match=r"^prior_cov\b"):
        Belief.tile([1.0, 2.0], -np.eye(2), 3)


def test_measurements_shapes_checked():
    with pytest.raises(ValueError, match=r"^measurements.z\b"):
        Measurements(np.zeros((2, 3)), np.zeros((2, 3), dtype=bool))
    with pytest.raises(ValueError, match=r"^measurements.visible\b"):
        Measurements(np.zeros((2, 3, 2)), np.zeros((2, 3)))  # not boolean
    with pytest.raises(ValueError, match=r"^measurements.visible\b"):
        Measurements(np.zeros((2, 3, 2)), np.zeros((2, 4), dtype=bool))


def test_default_innovation_is_the_ekf_one():
    case = two_robot_circles(K=2, steps=1, seed=1)
    belief, meas = case.prior, case.measurements[0]
    j = int(np.flatnonzero(meas.visible[0])[0])
    r, S = EKF().innovation(belief, case.system, meas, j)
    H = case.system.measurement_jacobian(belief.mean, j)
    _, S_ref = kalman_gain(belief.cov, H, case.system.measurement_noise(j))
    np.testing.assert_allclose(S, S_ref, rtol=1e-12)
    np.testing.assert_allclose(r, meas.z[:, j] - case.system.measure(belief.mean, j))


# --------------------------------------------------------------- registry
def test_registry_lists_the_yaml_options():
    options = estimator_options()
    assert {"ekf", "joseph_ekf", "ukf"} <= set(options)
    assert options == sorted(p.stem for p in (CONF_DIR / "estimator").glob("*.yaml"))


def test_every_option_instantiates_to_an_estimator(estimator_option, estimator):
    assert "_target_" in OmegaConf.load(group_configs("estimator")[estimator_option])
    est = estimator
    assert isinstance(est, Estimator)
    assert isinstance(est.name, str) and est.name


def test_registry_overrides_and_errors():
    assert make_estimator("ukf", alpha=0.5).alpha == 0.5
    assert make_estimator("ekf", structured=False).structured is False
    with pytest.raises(ValueError, match=r"^estimator\b"):
        make_estimator("no_such_filter")
