"""One source of defaults: no YAML in ``conf/`` may disagree with a default of its class.

A config-exposed constructor argument either has no default (the YAML is the only source, as for
every cost) or its default equals the YAML's value. Otherwise a user who builds the class in
code, and every test that does, silently runs a different configuration from the one the
command line runs (as happened: ``TerminalTrace.control_weight`` 0 vs 10, SCP's ``candidates``
1 vs 4). Defaults are looked up along the class's MRO, so an argument forwarded with
``**kwargs`` to a base class is checked against the base's default. Plug-in folders
(``ACTIVESLAM_PLUGIN_DIRS``) are checked too. Where several YAMLs target one class, the one
named after the class's ``name`` holds its defaults and the others are presets.
"""

from __future__ import annotations

import importlib
import inspect
import math

import pytest
from omegaconf import OmegaConf
from plugin_dirs import plugin_dirs

from activeslam.experiments.registry import CONF_DIR

#: drifts known to remain, as data: (option YAML, key) -> where the other default lives. Each
#: entry must still be a drift (the test fails once it is fixed, so the entry gets removed).
KNOWN_DRIFT: dict[tuple[str, str], str] = {}


def _primary(paths) -> set:
    """Of several YAMLs with one ``_target_``, the class's own option -- the one named after its
    ``name`` attribute -- holds its defaults; the others are presets that override them. A
    target with one YAML: that YAML.
    """
    by_target = {}
    for path in paths:
        by_target.setdefault(OmegaConf.load(path)["_target_"], []).append(path)
    keep = set()
    for target, group in by_target.items():
        if len(group) == 1:
            keep |= set(group)
            continue
        module, _, name = target.rpartition(".")
        own = getattr(getattr(importlib.import_module(module), name), "name", None)
        named = [p for p in group if p.stem == own]
        assert named, f"{target}: several YAMLs {[p.name for p in group]}, none named {own!r}"
        keep |= set(named)
    return keep


def _yamls(primary_only: bool = False):
    folders = [CONF_DIR, *plugin_dirs()]
    out = []
    for folder in folders:
        for path in sorted(folder.glob("*/*.yaml")):
            cfg = OmegaConf.to_container(OmegaConf.load(path))
            if isinstance(cfg, dict) and "_target_" in cfg:
                out.append(path)
    if primary_only:
        keep = _primary(out)
        out = [p for p in out if p in keep]
    return out


def _class_defaults(target: str) -> dict:
    module, _, name = target.rpartition(".")
    obj = getattr(importlib.import_module(module), name)
    defaults = {}
    for cls in obj.__mro__ if inspect.isclass(obj) else [obj]:
        init = cls.__init__ if inspect.isclass(cls) else cls
        if init is object.__init__:
            continue
        for key, param in inspect.signature(init).parameters.items():
            if param.kind in (param.VAR_KEYWORD, param.VAR_POSITIONAL) or key == "self":
                continue
            defaults.setdefault(key, param.default)
    return defaults


def _same(a, b) -> bool:
    if (
        isinstance(a, (int, float))
        and isinstance(b, (int, float))
        and not isinstance(a, bool)
        and not isinstance(b, bool)
    ):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)
    if a in (None, {}, []) and b in (None, {}, []):
        return repr(a) == repr(b) or {repr(a), repr(b)} <= {"{}", "[]", "None"}
    return a == b


def _label(path) -> str:
    return f"{path.parent.parent.name}/{path.parent.name}/{path.stem}"


@pytest.mark.parametrize("path", _yamls(primary_only=True), ids=_label)
def test_yaml_values_equal_class_defaults(path):
    cfg = OmegaConf.to_container(OmegaConf.load(path))
    defaults = _class_defaults(cfg["_target_"])
    label = f"{path.parent.name}/{path.stem}"
    drift = {}
    for key, value in cfg.items():
        if key.startswith("_") or key not in defaults:
            continue
        default = defaults[key]
        if default is inspect.Parameter.empty or _same(default, value):
            continue
        drift[key] = (value, default)
    expected = {key for (option, key) in KNOWN_DRIFT if option == label}
    unexpected = {k: v for k, v in drift.items() if k not in expected}
    assert not unexpected, f"{path}: YAML value vs class default " + ", ".join(
        f"{k} = {v[0]!r} vs {v[1]!r}" for k, v in unexpected.items()
    )
    assert expected <= set(drift), (
        f"{path}: fixed drift still listed in KNOWN_DRIFT: {sorted(expected - set(drift))}"
    )


def test_every_config_exposed_key_is_a_constructor_argument():
    for path in _yamls():
        cfg = OmegaConf.to_container(OmegaConf.load(path))
        defaults = _class_defaults(cfg["_target_"])
        unknown = [k for k in cfg if not k.startswith("_") and k not in defaults]
        assert not unknown, f"{path}: keys the class does not take: {unknown}"
