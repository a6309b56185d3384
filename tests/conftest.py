"""Shared fixtures: every estimator option in ``conf/estimator/`` (ids = option names)."""

from __future__ import annotations

import pytest

from activeslam.registry import estimator_options, make_estimator


@pytest.fixture(params=estimator_options(), ids=str)
def estimator_option(request) -> str:
    """The name of one estimator option (a ``conf/estimator/*.yaml`` stem)."""
    return request.param


@pytest.fixture
def estimator(estimator_option):
    """A fresh instance of the estimator option, built from its YAML with Hydra."""
    return make_estimator(estimator_option)
