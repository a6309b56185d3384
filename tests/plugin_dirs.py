"""Plug-in folders for every conformance suite (estimators, costs, optimizers): one variable.

``ACTIVESLAM_PLUGIN_DIRS`` names config folders (``os.pathsep``-separated), the same folders a
user passes to the app with ``--config-dir``: each may hold ``estimator/``, ``cost/`` and
``optimizer/`` YAMLs whose ``_target_`` modules sit in the folder itself. Unset, it is the
README's example folder, ``examples/plugins``. A named folder that does not exist is an error
(raised while the suites are collected), so a misspelled path never silently drops tests::

    ACTIVESLAM_PLUGIN_DIRS=~/my_conf python -m pytest tests/test_*_conformance.py
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from activeslam.experiments.registry import CONF_DIR

#: the environment variable every suite reads (through :func:`plugin_dirs` only)
ENV = "ACTIVESLAM_PLUGIN_DIRS"
#: its value when unset
DEFAULT = CONF_DIR.parent / "examples" / "plugins"


def plugin_dirs(value: str | None = None) -> list[Path]:
    """The plug-in folders named by ``value`` (default: the environment variable).

    Raises ``FileNotFoundError`` naming the variable for a folder that does not exist.
    """
    value = os.environ.get(ENV, str(DEFAULT)) if value is None else value
    folders = [Path(p).expanduser() for p in value.split(os.pathsep) if p.strip()]
    for folder in folders:
        if not folder.is_dir():
            raise FileNotFoundError(
                f"{ENV}: folder {str(folder)!r} does not exist (value "
                f"{value!r}; separate folders with {os.pathsep!r})"
            )
    return folders


def group_configs(group: str, value: str | None = None) -> dict[str, Path]:
    """Option name -> YAML for ``conf/<group>/`` and every plug-in folder's ``<group>/``.

    Plug-in options are named ``<folder>/<option>``; each folder is put on ``sys.path`` (as the
    app does for ``--config-dir``) so that its ``_target_`` modules import.
    """
    found = {p.stem: p for p in sorted((CONF_DIR / group).glob("*.yaml"))}
    for folder in plugin_dirs(value):
        for path in sorted((folder / group).glob("*.yaml")):
            found[f"{folder.name}/{path.stem}"] = path
        if str(folder.resolve()) not in sys.path:
            sys.path.insert(0, str(folder.resolve()))
    return found
