"""The config directory and the option registry of every config group, in one place.

An *option* is one YAML in ``conf/<group>/`` (``estimator``, ``cost``, ``optimizer``,
``scenario``, ...), found by file name: ``_target_`` names the class and the other keys are its
constructor's keyword arguments. A new option is one module plus one YAML; nothing here needs
editing, and the conformance suites (``tests/test_*_conformance.py``) run over every option
listed here.

This is the app layer's registry (it knows ``conf/``); the packages below it (``slambase``,
``estimators``, ``optimizers``) never import it (``docs/layout.md``).
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf

#: the repository's Hydra config directory (the only definition)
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


def _kind(group: str):
    """The base class a group's ``_target_`` must build (``None``: any callable, for costs)."""
    if group == "estimator":
        from estimators.base import Estimator

        return Estimator
    if group == "optimizer":
        from optimizers.base import Optimizer

        return Optimizer
    return None


def instantiate_option(group: str, cfg: DictConfig):
    """Build the object of one group's config node and check it is that group's kind.

    Raises ``ValueError``: the constructor's own (naming the bad key), or one naming ``group``.
    """
    from hydra.errors import InstantiationException
    from hydra.utils import instantiate

    try:
        obj = instantiate(cfg, _convert_="all")
    except InstantiationException as exc:  # the constructor's own ValueError names the key
        if isinstance(exc.__cause__, ValueError):
            raise exc.__cause__ from None
        raise ValueError(f"{group}: could not build {cfg.get('_target_')}: {exc}") from None
    kind = _kind(group)
    if kind is not None and not isinstance(obj, kind):  # a config error: ValueError
        raise ValueError(f"{group}: _target_ {cfg.get('_target_')} built a "
                         f"{type(obj).__name__}, expected an {kind.__module__}.{kind.__name__}")
    if group == "cost" and not callable(obj):
        raise ValueError(f"cost: _target_ {cfg.get('_target_')} built a "
                         f"{type(obj).__name__}, expected a callable cost")
    return obj


def make(group: str, option: str, **overrides):
    """Instantiate ``group/option`` from its YAML, with keyword overrides of its values."""
    cfg = load_option(group, option)
    if overrides:
        cfg = OmegaConf.merge(cfg, overrides)
    return instantiate_option(group, cfg)


def estimator_options() -> list[str]:
    """Every estimator option in ``conf/estimator/``."""
    return config_options("estimator")


def make_estimator(option: str, **overrides):
    """Instantiate the estimator option ``option`` (see :func:`make`)."""
    return make("estimator", option, **overrides)
