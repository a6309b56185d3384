"""The import layering of ``docs/layout.md``, checked on the source (every import, lazy ones too).

    slambase    imports nothing of the project (numpy only)
    estimators  imports slambase
    optimizers  imports slambase (and optimizers)
    activeslam  imports slambase, estimators, and -- only in its app layer -- optimizers

So there is no import cycle between packages, and nothing below ``activeslam`` imports it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("slambase", "estimators", "optimizers", "activeslam")
#: package -> the project packages it may import
ALLOWED = {
    "slambase": set(),
    "estimators": {"slambase"},
    "optimizers": {"slambase"},
    "activeslam": {"slambase", "estimators", "optimizers"},
}
#: modules of ``activeslam`` that may import ``optimizers`` (the app layer, which runs them)
APP_LAYER = {"app", "registry"}
#: imports still to be moved at merge (files another branch is editing), as data
PENDING: set[tuple[str, str]] = set()


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module.split(".")[0])
    return out & set(PACKAGES)


def _files():
    return [p for pkg in PACKAGES for p in sorted((ROOT / pkg).glob("*.py"))]


@pytest.mark.parametrize("path", _files(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_imports_follow_the_layering(path):
    pkg = path.parent.name
    allowed = ALLOWED[pkg] | {pkg}
    if pkg == "activeslam" and path.stem not in APP_LAYER:
        allowed = allowed - {"optimizers"}
    rel = f"{pkg}/{path.name}"
    bad = {m for m in _imports(path) - allowed if (rel, m) not in PENDING}
    assert not bad, f"{rel} imports {sorted(bad)}; allowed: {sorted(allowed)} (docs/layout.md)"


def test_pending_exceptions_are_still_needed():
    for rel, module in PENDING:
        assert module in _imports(ROOT / rel), f"{rel} no longer imports {module}: drop it"


def test_one_definition_of_the_shared_helpers():
    names = ("def wrap_angle", "def psd_sqrt", "def sym(", "CONF_DIR =", "def config_options")
    for name in names:
        hits = [str(p.relative_to(ROOT)) for p in _files() if name in p.read_text()]
        assert len(hits) == 1, f"{name!r} defined in {hits}"


def test_a_missing_plugin_folder_is_an_error_not_dropped_tests(tmp_path):
    from plugin_dirs import DEFAULT, group_configs, plugin_dirs

    assert plugin_dirs("") == [] and plugin_dirs(str(DEFAULT)) == [DEFAULT]
    with pytest.raises(FileNotFoundError, match=r"^ACTIVESLAM_PLUGIN_DIRS: folder .*no_such"):
        plugin_dirs(f"{DEFAULT}:{tmp_path / 'no_such'}")
    (tmp_path / "mine" / "cost").mkdir(parents=True)
    (tmp_path / "mine" / "cost" / "c.yaml").write_text("_target_: x.C\n")
    found = group_configs("cost", str(tmp_path / "mine"))
    assert "mine/c" in found and "terminal_trace" in found
