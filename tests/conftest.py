"""Shared fixtures (every estimator option, ids = option names) and the session's kernel warm-up.

The options are ``conf/estimator/*.yaml`` plus the ``estimator/`` YAMLs of every plug-in folder
named by ``ACTIVESLAM_PLUGIN_DIRS`` (``tests/plugin_dirs.py``), so the estimator suites check a
user's estimator without edits.

The compiled rollout kernel is compiled (or loaded from numba's on-disk cache) once, when the
session starts, so that no single test carries the compilation (about a minute on 2 cores with an
empty cache, about a second from the cache).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from omegaconf import OmegaConf
from plugin_dirs import group_configs

from activeslam.experiments.registry import instantiate_option

ESTIMATORS = group_configs("estimator")


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile (or load) the numba kernel once, before the first test runs."""
    from filter_scenarios import single_robot_mc

    from activeslam.estimators.ekf import EKF
    from activeslam.rollout.simulate import simulate

    start = time.perf_counter()
    case = single_robot_mc(K=2, steps=8, seed=0)
    controls = np.ascontiguousarray(np.swapaxes(case.controls, 0, 1))
    for rng in (None, np.random.default_rng(0)):
        simulate(
            case.system,
            EKF(),
            case.prior.mean[0],
            case.prior.cov[0],
            controls,
            rng,
            record=rng is not None,
            backend="numba",
        )
    elapsed = time.perf_counter() - start
    if elapsed > 5:
        print(f"\ncompiled the rollout kernel in {elapsed:.0f} s (cached for later sessions)")


@pytest.fixture(params=list(ESTIMATORS), ids=str)
def estimator_option(request) -> str:
    """The name of one estimator option (a YAML stem, ``<folder>/<stem>`` for a plug-in)."""
    return request.param


@pytest.fixture
def estimator(estimator_option):
    """A fresh instance of the estimator option, built from its YAML with Hydra."""
    return instantiate_option("estimator", OmegaConf.load(ESTIMATORS[estimator_option]))
