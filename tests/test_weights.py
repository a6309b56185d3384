"""Every preset's cost weights follow the rule of ``studies/paper/weights.py``.

The rule is recomputed from the scenario YAMLs (a noise-free rollout of each scenario's initial
mean plan) and compared with the values written in ``conf/experiment/*.yaml``, to the rounding the
script writes. A change of physics or layout that moves ``trace_init`` fails here until
``python studies/paper/weights.py --write`` is rerun.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest
import yaml
from compose_helpers import compose_cfg

ROOT = Path(__file__).resolve().parents[1]


def _load_weights():
    spec = importlib.util.spec_from_file_location(
        "paper_weights", ROOT / "studies" / "paper" / "weights.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


weights = _load_weights()
PRESETS = weights.presets()
#: relative tolerance of DIGITS significant digits (half a unit in the last place, and a bit)
RTOL = 10.0 ** (1 - weights.DIGITS)


@pytest.fixture(scope="module")
def terms():
    return {sc: weights.initial_plan_terms(sc) for sc in {s for s, _ in PRESETS.values()}}


def test_every_paper_scenario_has_a_preset():
    assert {s for s, _ in PRESETS.values()} == {
        "single_robot",
        "single_robot_left",  # Fig. 1's second layout (issue 21)
        "two_robot_meet",
        "two_robot_no_landmarks",
        "two_robot_landmarks",
        "two_robot_obstacle",
    }
    # the w = 0 comparison of the paper is kept (Fig. 1 in both layouts)
    assert sum(not traced for _, traced in PRESETS.values()) == 4


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_preset_weights_follow_the_rule(preset, terms):
    scenario, traced = PRESETS[preset]
    cfg = compose_cfg([f"experiment={preset}"], fast=False)
    want = weights.rule(terms[scenario])
    assert cfg.scenario.name == scenario
    if traced:
        assert cfg.cost.w_trace == pytest.approx(want["w_trace"], rel=RTOL)
    else:
        assert cfg.cost.w_trace == 0
    assert cfg.cost.control_weight == pytest.approx(want["control_weight"], rel=RTOL)


def test_rule_bounds_what_the_trace_term_can_buy(terms):
    """w_trace * trace_init = D_REF^2, and one full turn over the horizon costs D_REF^2."""
    for t in terms.values():
        w = weights.rule(t)
        assert w["w_trace"] * t["trace_init"] == pytest.approx(weights.D_REF**2)
        omega = 2 * math.pi / t["horizon"]
        assert 0.5 * w["control_weight"] * omega**2 * t["horizon"] == pytest.approx(
            weights.D_REF**2
        )
        assert w["w_info"] == w["w_trace"]


def test_cost_defaults_follow_the_rule_for_the_default_scenario(terms):
    """conf/cost/*.yaml defaults are the rule's values for conf/config.yaml's default scenario."""
    default = compose_cfg([], fast=False).scenario.name
    want = weights.rule(terms[default])
    for name, key in (("terminal_trace", "w_trace"), ("information_gain", "w_info")):
        data = yaml.safe_load((ROOT / "conf" / "cost" / f"{name}.yaml").read_text())
        assert data[key] == pytest.approx(want[key], rel=RTOL), f"conf/cost/{name}.yaml: {key}"
        assert data["control_weight"] == pytest.approx(want["control_weight"], rel=RTOL)


def test_write_reproduces_the_presets(tmp_path, monkeypatch, terms):
    """--write regenerates exactly the committed cost blocks (nothing hand-edited)."""
    for path in weights.EXPERIMENT_DIR.glob("*.yaml"):
        (tmp_path / path.name).write_text(path.read_text())
    monkeypatch.setattr(weights, "EXPERIMENT_DIR", tmp_path)
    weights.write(weights.preset_weights(terms))
    for path in sorted(tmp_path.glob("*.yaml")):
        committed = (ROOT / "conf" / "experiment" / path.name).read_text()
        assert yaml.safe_load(path.read_text()) == yaml.safe_load(committed), path.name
