"""Shared fixtures: every estimator option (ids = option names).

The options are ``conf/estimator/*.yaml`` plus the ``estimator/`` YAMLs of every plug-in folder
named by ``ACTIVESLAM_PLUGIN_DIRS`` (``tests/plugin_dirs.py``), so the estimator suites check a
user's estimator without edits.
"""

from __future__ import annotations

import pytest
from omegaconf import OmegaConf
from plugin_dirs import group_configs

from activeslam.experiments.registry import instantiate_option

ESTIMATORS = group_configs("estimator")


@pytest.fixture(params=list(ESTIMATORS), ids=str)
def estimator_option(request) -> str:
    """The name of one estimator option (a YAML stem, ``<folder>/<stem>`` for a plug-in)."""
    return request.param


@pytest.fixture
def estimator(estimator_option):
    """A fresh instance of the estimator option, built from its YAML with Hydra."""
    return instantiate_option("estimator", OmegaConf.load(ESTIMATORS[estimator_option]))
