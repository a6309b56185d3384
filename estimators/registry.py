"""The estimator options: one YAML per option in ``conf/estimator/``, found by file name.

A new estimator is one module with an :class:`estimators.base.Estimator` subclass plus one
``conf/estimator/<option>.yaml`` whose ``_target_`` names the class (its other keys are the
constructor's keyword arguments); nothing here needs editing, and the conformance suite
(``tests/test_estimator_conformance.py``) runs over every option it lists.
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from estimators.base import Estimator

#: the repository's Hydra config directory
CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


def config_options(group: str) -> list[str]:
    """Option names (YAML file stems) of a config group, sorted: e.g. ``["ekf", "ukf"]``."""
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def load_option(group: str, option: str) -> DictConfig:
    """The YAML of ``group/option``; ``ValueError`` naming ``group`` for an unknown option."""
    path = CONF_DIR / group / f"{option}.yaml"
    if not path.is_file():
        raise ValueError(f"{group}: unknown option {option!r}; expected one of "
                         f"{config_options(group)}")
    return OmegaConf.load(path)


def estimator_options() -> list[str]:
    """Every estimator option in ``conf/estimator/``."""
    return config_options("estimator")


def make_estimator(option: str, **overrides) -> Estimator:
    """Instantiate the estimator option ``option``, with keyword overrides of its YAML values."""
    from hydra.utils import instantiate

    cfg = load_option("estimator", option)
    if overrides:
        cfg = OmegaConf.merge(cfg, overrides)
    est = instantiate(cfg)
    if not isinstance(est, Estimator):  # a config error: ValueError, like all bad input
        raise ValueError(f"estimator: option {option!r} builds a {type(est).__name__}, "  # noqa: TRY004
                         "not an estimators.base.Estimator")
    return est
