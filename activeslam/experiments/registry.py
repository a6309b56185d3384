"""The config directory and the option registry of every config group, in one place.

An *option* is one YAML in ``conf/<group>/`` (``estimator``, ``cost``, ``optimizer``,
``scenario``, ...), found by file name: ``_target_`` names the class and the other keys are its
constructor's keyword arguments. A new option is one module plus one YAML; nothing here needs
editing, and the conformance suites (``tests/test_*_conformance.py``) run over every option
listed here.

This is the app layer's registry (it knows ``conf/``); the packages below it (``activeslam.core``,
``estimators``, ``optimizers``) never import it (``docs/layout.md``).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

from hydra.errors import InstantiationException
from hydra.utils import instantiate
from omegaconf import DictConfig, ListConfig, OmegaConf

from activeslam import conf
from activeslam.core.params import ParameterError
from activeslam.estimators.base import Estimator
from activeslam.optimizers.base import Optimizer
from activeslam.optimizers.runner import AskTell, Descent

#: the repository's Hydra config directory (the only definition)
CONF_DIR = Path(conf.__file__).resolve().parent


def config_options(group: str) -> list[str]:
    """Option names (YAML file stems) of a config group, sorted: e.g. ``["ekf", "ukf"]``."""
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


#: the first line of an option's YAML that marks it experimental, followed by the reason
EXPERIMENTAL_MARK = "# experimental:"


def experimental_options(conf_dir: Path = CONF_DIR) -> dict[str, str]:
    """``{"group=option": reason}`` of the options whose YAML begins with
    :data:`EXPERIMENTAL_MARK` (an option measured not to do what its group promises).
    """
    out = {}
    for path in sorted(conf_dir.glob("*/*.yaml")):
        first = path.read_text().partition("\n")[0]
        if first.startswith(EXPERIMENTAL_MARK):
            out[f"{path.parent.name}={path.stem}"] = first[len(EXPERIMENTAL_MARK) :].strip()
    return out


def experimental_help() -> str:
    """The ``--help`` lines naming the experimental options (empty when there are none)."""
    marked = experimental_options()
    if not marked:
        return ""
    lines = [f"  {name}: {why}" for name, why in marked.items()]
    return "\n".join(["Experimental options (measured, see docs/decisions.md):", *lines, ""])


if not OmegaConf.has_resolver("activeslam_experimental"):  # conf/config.yaml's hydra.help
    OmegaConf.register_new_resolver("activeslam_experimental", experimental_help)


def load_option(group: str, option: str) -> DictConfig:
    """The YAML of ``group/option``; ``ValueError`` naming ``group`` for an unknown option."""
    path = CONF_DIR / group / f"{option}.yaml"
    if not path.is_file():
        raise ValueError(
            f"{group}: unknown option {option!r}; expected one of {config_options(group)}"
        )
    cfg = OmegaConf.load(path)
    if not isinstance(cfg, DictConfig):
        raise ValueError(f"{group}: {path} holds a list, expected a mapping of keyword arguments")
    return cfg


#: what each group's ``_target_`` must build, and how an error names it (costs: any callable)
KINDS: dict[str, tuple[tuple[type, ...], str]] = {
    "estimator": ((Estimator,), "an activeslam.estimators.base.Estimator"),
    "optimizer": (
        (AskTell, Descent),
        "an ask/tell optimizer (start, ask, tell: docs/plugins.md)",
    ),
}


#: module paths of the previous release -> their place in the one namespace (for one release)
MOVED_MODULES = {
    "optimizers": "activeslam.optimizers",
    "estimators": "activeslam.estimators",
    "slambase": "activeslam.core",
    "activeslam.model": "activeslam.model.equations",
    "activeslam.system": "activeslam.model.system",
    "activeslam.controls": "activeslam.model.controls",
    "activeslam.scenario": "activeslam.model.scenario",
    "activeslam.chart": "activeslam.model.chart",
    "activeslam.rollout": "activeslam.rollout.simulate",
    "activeslam.kernel": "activeslam.rollout.kernel",
    "activeslam.smoothed": "activeslam.rollout.smoothed",
    "activeslam.symbolic": "activeslam.planning.symbolic",
    "activeslam.costs": "activeslam.planning.costs",
    "activeslam.problem": "activeslam.planning.problem",
    "activeslam.evaluation": "activeslam.planning.evaluation",
}
_WARNED: set[str] = set()


def current_target(target: str) -> str:
    """``target`` with a module path of the previous release replaced by its new one.

    The first use of each old path warns once (``DeprecationWarning`` naming the new path); the
    old top-level modules are never installed, so nothing collides with a user's own package.
    """
    module, _, name = target.rpartition(".")
    for old in sorted(MOVED_MODULES, key=len, reverse=True):
        if (
            module == old
            or module.startswith(old + ".")
            and old in {"optimizers", "estimators", "slambase"}
        ):
            new = MOVED_MODULES[old] + module[len(old) :] + "." + name
            if target not in _WARNED:
                _WARNED.add(target)
                with warnings.catch_warnings():
                    warnings.simplefilter("always", DeprecationWarning)
                    warnings.warn(
                        f"_target_: {target} has moved to {new}; write {new} "
                        "(the old path works for this release only)",
                        DeprecationWarning,
                        stacklevel=3,
                    )
            return new
    return target


def _old_module_imported(exc: BaseException) -> str | None:
    """The old top-level module (``optimizers``, ...) whose import failed under ``exc``."""
    seen: BaseException | None = exc
    while seen is not None:
        if isinstance(seen, ModuleNotFoundError) and seen.name in MOVED_MODULES:
            return seen.name
        seen = seen.__cause__ or seen.__context__
    return None


def _current_targets(node: Any) -> Any:
    """A copy of a config node with every ``_target_`` in it (at any depth) made current."""
    if isinstance(node, DictConfig):
        out = OmegaConf.create({}, flags={"allow_objects": True})
        for key in node.keys():
            value = node._get_node(key)
            if key == "_target_" and isinstance(node[key], str):
                out[key] = current_target(node[key])
            elif isinstance(value, DictConfig | ListConfig):
                out[key] = _current_targets(value)
            else:
                out[key] = value
        return out
    if isinstance(node, ListConfig):
        return OmegaConf.create([_current_targets(node._get_node(i)) for i in range(len(node))])
    return node


def _with_stages(cfg: DictConfig) -> DictConfig:
    """A chain's config with each stage named by a ``conf/optimizer`` option replaced by that
    option's YAML node (so that Hydra builds it as the option is built alone).
    """
    stages = cfg.stages
    if not isinstance(stages, ListConfig):
        raise ValueError(f"optimizer.stages: expected a list of optimizer options, got {stages!r}")
    options = [o for o in config_options("optimizer") if o != "chain"]
    nodes = []
    for i, stage in enumerate(stages):
        if isinstance(stage, str):
            if stage not in options:
                raise ValueError(f"optimizer.stages.{i}: expected one of {options}, got {stage!r}")
            nodes.append(load_option("optimizer", stage))
        else:
            nodes.append(stage)
    out = cfg.copy()
    out.stages = OmegaConf.create(nodes)
    return out


def instantiate_option(group: str, cfg: DictConfig) -> Any:
    """Build the object of one group's config node and check it is that group's kind.

    Raises ``ValueError``: the constructor's :class:`~activeslam.core.params.ParameterError`
    (it names the argument, ``population``) with ``group`` prefixed, so that it names the config
    key (``optimizer.population: expected an integer >= 2, got 1``); another ``ValueError`` of
    the constructor as it is; or one naming ``group``.
    """
    if group == "optimizer" and isinstance(cfg, DictConfig) and cfg.get("stages") is not None:
        cfg = _with_stages(cfg)
    try:
        obj = instantiate(_current_targets(cfg), _convert_="all")
    except InstantiationException as exc:
        if isinstance(exc.__cause__, ParameterError):  # the class knows the argument only
            raise exc.__cause__.prefixed(group) from None
        if isinstance(exc.__cause__, ValueError):
            raise exc.__cause__ from None
        old = _old_module_imported(exc)
        if old is not None:
            raise ValueError(
                f"{group}: {cfg.get('_target_')} imports {old}, which is now "
                f"{MOVED_MODULES[old]} (one installed name, activeslam); an optimizer is an "
                "ask/tell object: docs/plugins.md"
            ) from None
        raise ValueError(f"{group}: could not build {cfg.get('_target_')}: {exc}") from None
    if group in KINDS and not isinstance(obj, KINDS[group][0]):  # a config error: ValueError
        legacy = " (the previous Optimizer contract, which no longer runs)"
        raise ValueError(
            f"{group}: _target_ {cfg.get('_target_')} built a "
            f"{type(obj).__name__}{legacy if isinstance(obj, Optimizer) else ''}, "
            f"expected {KINDS[group][1]}"
        )
    if group == "cost" and not callable(obj):
        raise ValueError(
            f"cost: _target_ {cfg.get('_target_')} built a "
            f"{type(obj).__name__}, expected a callable cost"
        )
    return obj


def make(group: str, option: str, **overrides: Any) -> Any:
    """Instantiate ``group/option`` from its YAML, with keyword overrides of its values."""
    cfg = load_option(group, option)
    if overrides:
        merged = OmegaConf.merge(cfg, overrides)
        assert isinstance(merged, DictConfig)  # a mapping merged into a mapping
        cfg = merged
    return instantiate_option(group, cfg)


def estimator_options() -> list[str]:
    """Every estimator option in ``conf/estimator/``."""
    return config_options("estimator")


def make_estimator(option: str, **overrides: Any) -> Any:
    """Instantiate the estimator option ``option`` (see :func:`make`)."""
    return make("estimator", option, **overrides)
