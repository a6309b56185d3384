"""Type-check the installed namespace ``activeslam`` with mypy, from the source folders.

``optimizers/`` and ``estimators/`` install as ``activeslam.optimizers`` and
``activeslam.estimators`` (``package-dir`` in ``pyproject.toml``), a mapping mypy cannot read
from an editable install. So this builds ``build/typecheck/activeslam``, a tree of symbolic links
laid out as the installed package, and runs mypy on it (settings: ``[tool.mypy]`` in
``pyproject.toml``). Errors name the files under ``build/typecheck``; each links to its source.

    python tools/typecheck.py            # zero errors expected; exit status is mypy's
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TREE = ROOT / "build" / "typecheck"


def build_tree() -> Path:
    """The shadow tree of links: ``activeslam/`` as installed, every mapped folder in place."""
    package_dir = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-dir"
    ]
    if TREE.exists():
        shutil.rmtree(TREE)
    pkg = TREE / "activeslam"
    pkg.mkdir(parents=True)
    for entry in sorted((ROOT / "activeslam").iterdir()):
        if entry.name != "__pycache__":
            (pkg / entry.name).symlink_to(entry)
    for name, folder in package_dir.items():
        if name != "activeslam":
            (TREE / name.replace(".", "/")).symlink_to(ROOT / folder)
    return TREE


def main() -> int:
    """Build the shadow tree and run mypy on ``activeslam`` through it; mypy's exit status."""
    tree = build_tree()
    cmd = [sys.executable, "-m", "mypy", "-p", "activeslam"]
    return subprocess.call(cmd, cwd=ROOT, env={**os.environ, "MYPYPATH": str(tree)})


if __name__ == "__main__":
    sys.exit(main())
