#!/usr/bin/env bash
# The built wheel installs one name: activeslam (with its conf/), and nothing called optimizers,
# estimators or slambase. Checked from a fresh venv, outside the checkout.
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
pip wheel . --no-deps --no-build-isolation -q -w "$tmp/wheel"
# the dependencies come from this environment; the package itself only from the wheel
python -m venv --system-site-packages "$tmp/venv"
"$tmp/venv/bin/pip" install -q --no-deps "$tmp"/wheel/*.whl
cd "$tmp"
"$tmp/venv/bin/python" - "$tmp/venv" <<'PY'
import importlib.util
import sys

venv = sys.argv[1]
import activeslam
import activeslam.estimators.ekf
import activeslam.optimizers.cem
from activeslam.experiments.registry import CONF_DIR, make

for mod in (activeslam, activeslam.optimizers.cem, activeslam.estimators.ekf):
    assert mod.__file__.startswith(venv), f"{mod.__name__} from {mod.__file__}, not the wheel"
assert str(CONF_DIR).startswith(venv) and (CONF_DIR / "config.yaml").is_file(), CONF_DIR
make("optimizer", "cem")
make("estimator", "joseph_ekf")
found = [n for n in ("optimizers", "estimators", "slambase") if importlib.util.find_spec(n)]
assert not found, f"the wheel installs top-level names {found}"
print(f"wheel ok: activeslam from {activeslam.__file__}; no top-level optimizers/estimators")
PY
