"""The import layering of ``docs/layout.md``, checked on the source (every import, lazy ones too).

Each layer of the one installed namespace ``activeslam`` imports only the layers below it, and
no module imports another that imports it back, directly or around a loop: there is no import
cycle, so no lazy import exists to dodge one.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: layer -> its source folder (the namespace maps optimizers/ and estimators/ into activeslam)
FOLDERS = {
    "core": ROOT / "activeslam" / "core",
    "estimators": ROOT / "estimators",
    "model": ROOT / "activeslam" / "model",
    "rollout": ROOT / "activeslam" / "rollout",
    "planning": ROOT / "activeslam" / "planning",
    "optimizers": ROOT / "optimizers",
    "reporting": ROOT / "activeslam" / "reporting",
    "experiments": ROOT / "activeslam" / "experiments",
    "testing": ROOT / "activeslam" / "testing",
}
#: layer -> the layers it may import (besides itself); one direction only
ALLOWED = {
    "core": set(),
    "estimators": {"core"},
    "model": {"core"},
    "rollout": {"core", "estimators", "model"},
    "planning": {"core", "estimators", "model", "rollout"},
    "optimizers": {"core", "estimators", "model", "rollout", "planning"},
    "reporting": {"core"},
    "experiments": {
        "core",
        "estimators",
        "model",
        "rollout",
        "planning",
        "optimizers",
        "reporting",
        "conf",
    },
    # the shipped checks build real problems from the YAMLs, as the app does
    "testing": {
        "core",
        "estimators",
        "model",
        "rollout",
        "planning",
        "optimizers",
        "reporting",
        "experiments",
        "conf",
    },
    # the package itself: __init__, __main__ and the two command-line modules
    "top": {"experiments", "reporting"},
}
#: the only modules directly in activeslam/ (besides __init__ and __main__): command lines
TOP_MODULES = {"__init__", "__main__", "report", "collect"}
#: what any module may import from the package root
ROOT_NAMES = {"activeslam", "activeslam.__version__"}


def _module_name(path: Path) -> str:
    for layer, folder in FOLDERS.items():
        if path.parent == folder:
            return f"activeslam.{layer}.{path.stem}".removesuffix(".__init__")
    return f"activeslam.{path.stem}".removesuffix(".__init__")


def _files() -> list[Path]:
    files = sorted((ROOT / "activeslam").glob("*.py"))
    for folder in FOLDERS.values():
        files += sorted(folder.glob("*.py"))
    return files


def _imports(path: Path) -> set[str]:
    """Every ``activeslam...`` module or name ``path`` imports, at any depth of the code."""
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out |= {f"{node.module}.{a.name}" for a in node.names} | {node.module}
    return {m for m in out if m.split(".")[0] == "activeslam"}


def _layer(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1 or parts[1] not in {*FOLDERS, "conf"}:
        return "top"
    return parts[1]


MODULES = {_module_name(p): p for p in _files()}


@pytest.mark.parametrize("path", _files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_follow_the_layering(path):
    module = _module_name(path)
    layer = _layer(module)
    allowed = ALLOWED[layer] | {layer}
    bad = sorted(m for m in _imports(path) if _layer(m) not in allowed and m not in ROOT_NAMES)
    assert not bad, f"{module} imports {bad}; {layer} may import {sorted(allowed)}"


def test_no_import_cycle_between_modules():
    graph = {
        name: {m for m in _imports(path) if m in MODULES and m != name}
        for name, path in MODULES.items()
    }
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle = stack[stack.index(nxt) :] + [nxt] if nxt in stack else [node, nxt]
                pytest.fail(f"import cycle: {' -> '.join(cycle)}")
            if nxt not in state:
                visit(nxt, [*stack, nxt])
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])


def test_the_package_root_holds_only_its_entry_points():
    found = {p.stem for p in (ROOT / "activeslam").glob("*.py")}
    assert found <= TOP_MODULES, f"modules directly in activeslam/: {sorted(found - TOP_MODULES)}"


def test_one_definition_of_the_shared_helpers():
    names = (
        "def wrap_angle",
        "def psd_sqrt",
        "def sym(",
        "CONF_DIR =",
        "def config_options",
        "def covariance_root",
        "def relative_error",
    )
    for name in names:
        hits = [str(p.relative_to(ROOT)) for p in _files() if name in p.read_text()]
        assert len(hits) == 1, f"{name!r} defined in {hits}"


def test_only_activeslam_is_installed_as_a_top_level_name(tmp_path):
    """Outside the checkout, the old top-level names do not import: nothing can collide."""
    code = (
        "import importlib.util, sys\n"
        "names = ['optimizers', 'estimators', 'slambase']\n"
        "found = [n for n in names if importlib.util.find_spec(n) is not None]\n"
        "import activeslam.optimizers.cem, activeslam.estimators.ekf, activeslam.core.types\n"
        "sys.exit(f'importable: {found}' if found else 0)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr + done.stdout


def test_a_missing_plugin_folder_is_an_error_not_dropped_tests(tmp_path):
    from plugin_dirs import DEFAULT, group_configs, plugin_dirs

    assert plugin_dirs("") == [] and plugin_dirs(str(DEFAULT)) == [DEFAULT]
    with pytest.raises(FileNotFoundError, match=r"^ACTIVESLAM_PLUGIN_DIRS: folder .*no_such"):
        plugin_dirs(f"{DEFAULT}:{tmp_path / 'no_such'}")
    (tmp_path / "mine" / "cost").mkdir(parents=True)
    (tmp_path / "mine" / "cost" / "c.yaml").write_text("_target_: x.C\n")
    found = group_configs("cost", str(tmp_path / "mine"))
    assert "mine/c" in found and "terminal_trace" in found


def test_an_old_target_path_builds_with_one_deprecation_warning():
    from omegaconf import OmegaConf

    from activeslam.experiments import registry

    cfg = OmegaConf.load(registry.CONF_DIR / "estimator" / "ekf.yaml")
    cfg._target_ = "estimators.ekf.EKF"  # the previous release's top-level path
    registry._WARNED.discard(cfg._target_)
    with pytest.warns(
        DeprecationWarning,
        match=r"estimators\.ekf\.EKF has moved to "
        r"activeslam\.estimators\.ekf\.EKF",
    ):
        first = registry.instantiate_option("estimator", cfg)
    assert type(first).__module__ == "activeslam.estimators.ekf"
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # the second use does not warn
        registry.instantiate_option("estimator", cfg)
    assert registry.current_target("activeslam.costs.TerminalTrace").startswith(
        "activeslam.planning.costs."
    )
    assert registry.current_target("activeslam.model.system.System") == (
        "activeslam.model.system.System"  # a current path is left alone
    )


def test_the_models_trigonometry_is_written_once():
    """No equation of the paper is written out a second time: every ``cos`` / ``sin`` of the
    rollouts and filters is in ``model/equations.py``, but for the circular mean of the UKF's
    headings (the estimator's, in its numpy form and in the kernel's fused form). The kernel's
    use of the equations themselves is checked in ``tests/test_kernel.py``
    (``test_the_kernel_runs_the_models_equations``).
    """
    folders = ("model", "rollout", "estimators", "planning")
    found = {}
    for path in _files():
        if path.parent not in {FOLDERS[f] for f in folders} or path.name == "equations.py":
            continue
        calls = [
            node
            for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr in {"cos", "sin", "tan", "arctan2", "atan2"}
        ]
        if calls:
            found[str(path.relative_to(ROOT))] = sorted(c.func.attr for c in calls)
    circular_mean = ["arctan2", "cos", "sin"]
    assert found == {
        "activeslam/rollout/kernel.py": circular_mean,
        "estimators/ukf.py": ["atan2", "cos", "sin"],
    }
