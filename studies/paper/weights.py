"""The rule behind every cost weight in ``conf/experiment/*.yaml``, and the script that writes them.

The paper's cost (section VI-A) adds three terms of different units::

    L = sum_r ||p*_r - p_r(T)||^2  +  w_trace trace(Sigma_T)  +  1/2 R sum_k omega_k^2 dt

and gives one weight (``w_Sigma = 1e5``) for its own, unstated, noise levels. Weights only mean
something relative to the scale of the terms they multiply, so each weight here is fixed by what
it is *worth in goal error*, with one goal scale ``D_REF`` for all scenarios:

``w_trace = D_REF^2 / trace_init``
    ``trace_init`` is ``trace(Sigma_T)`` of the noise-free rollout of the initial mean plan (all
    angular accelerations zero, equal segment durations). Every scenario starts its robots on
    their least-turning arcs to the targets (``initial_omega``, see conf/scenario/*.yaml), so that
    plan reaches the targets and is (close to) the ``w_trace = 0`` optimum: ``trace_init`` is the
    terminal uncertainty of the plan that ignores it. Removing *all* of that plan's terminal
    uncertainty is worth as much as missing the target by ``D_REF``. Because the trace term can
    never gain more than ``w_trace * trace_init = D_REF^2``, it can never buy a goal error larger
    than ``D_REF`` (the goal term is the squared error): the robots reach their targets, and
    among the plans that do, the trace term decides.

``w_info = w_trace``
    the information gain ``sum_k [trace(Sigma_k|k) - trace(Sigma_k|k-1)]`` is a sum of trace
    changes, in the units of ``trace(Sigma_T)``, and ``trace(Sigma_T) = trace(Sigma_0) +
    (growth of the predictions) + (information gain)``. With the same weight the two costs
    differ only in the prediction growth, so they compare on the same scale (the paper's
    Discussion contrasts them). (Normalising by the initial plan's gain instead breaks down
    where the initial plan sees nothing: its gain is zero.)

``control_weight = R = 2 D_REF^2 T / (2 pi)^2``
    turning through one full circle, spread evenly over the horizon ``T`` (``omega = 2 pi / T``,
    so ``1/2 R omega^2 T = D_REF^2``), is worth missing the target by ``D_REF``. A plan that
    reaches its target turns by well under a circle, so the control term is a tie-breaker: it
    picks the least-turning plan when nothing else matters (the ``w_trace = 0`` plans, Fig. 1
    blue) and leaves the trace term room to pay for a detour (a 1 rad turn made in 10 s costs
    ``R / 20``, a few per cent of ``D_REF^2``).

``D_REF = 0.5 m``: the target tolerance of the paper's figures (and of the claims in issue 8:
a Monte Carlo mean final goal error below 0.5 m).

The ``w = 0`` presets (the paper's comparison, Figs. 1, 4, 6, 8) keep ``w_trace = 0`` and get the
same ``control_weight`` as their ``w > 0`` twin, so the two differ in the trace term only.

Run ``python studies/paper/weights.py`` to print the table, ``--write`` to rewrite the ``cost:``
block of every preset (``tests/test_weights.py`` checks the presets against this rule, so a
change of the physics or of a layout that moves ``trace_init`` fails until the script is rerun).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# ruff: noqa: E402 -- run as a script: the repository goes on sys.path before activeslam is imported
from activeslam.experiments.app import CONF_DIR, build

#: goal scale, m: every weight is worth a goal error of D_REF (see the module docstring)
D_REF = 0.5
#: significant digits written into the presets (the test allows this rounding)
DIGITS = 3
EXPERIMENT_DIR = CONF_DIR / "experiment"


def round_sig(x: float, digits: int = DIGITS) -> float:
    """``x`` rounded to ``digits`` significant digits (0 stays 0)."""
    if x == 0:
        return 0.0
    return float(f"{x:.{digits - 1}e}")


def compose(overrides):
    """The app config composed from ``conf/`` with ``overrides``."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return hydra_compose("config", overrides=list(overrides))


def initial_plan_terms(scenario_name: str, estimator: str | None = None) -> dict:
    """``trace_init``, ``info_gain_init`` and the horizon ``T`` of a scenario's initial mean plan
    (noise-free rollout with the configured estimator).
    """
    overrides = [f"scenario={scenario_name}"] + ([f"estimator={estimator}"] if estimator else [])
    scenario, problem, _, _ = build(compose(overrides))
    batch = problem.simulate(problem.init_mean[None], None)
    return {
        "trace_init": float(np.trace(batch.final_belief.cov[0])),
        "info_gain_init": float(batch.information_gain[0]),
        "horizon": float(scenario.horizon),
    }


def rule(terms: dict, d_ref: float = D_REF) -> dict:
    """The weights of the rule (unrounded) from :func:`initial_plan_terms`."""
    return {
        "w_trace": d_ref**2 / terms["trace_init"],
        "w_info": d_ref**2 / terms["trace_init"],
        "control_weight": 2 * d_ref**2 * terms["horizon"] / (2 * math.pi) ** 2,
    }


def presets() -> dict:
    """``{preset name: (scenario name, uses the trace term)}`` for conf/experiment/*.yaml; the
    ``*no_trace*`` presets are the paper's w = 0 runs.
    """
    out = {}
    for path in sorted(EXPERIMENT_DIR.glob("*.yaml")):
        data = yaml.safe_load(path.read_text())
        scenario = next(
            d["override /scenario"]
            for d in data["defaults"]
            if isinstance(d, dict) and "override /scenario" in d
        )
        out[path.stem] = (scenario, "no_trace" not in path.stem)
    return out


def preset_weights(cache: dict | None = None) -> dict:
    """``{preset: {"w_trace", "control_weight", "trace_init", ...}}``, rounded as written
    (``cache``: ``{scenario: initial_plan_terms(scenario)}`` already computed).
    """
    cache, out = dict(cache or {}), {}
    for name, (scenario, traced) in presets().items():
        if scenario not in cache:
            cache[scenario] = initial_plan_terms(scenario)
        terms = cache[scenario]
        w = rule(terms)
        out[name] = {
            "scenario": scenario,
            **terms,
            "w_trace": round_sig(w["w_trace"]) if traced else 0.0,
            "w_info": round_sig(w["w_info"]),
            "control_weight": round_sig(w["control_weight"]),
        }
    return out


def cost_block(p: dict) -> str:
    """The ``cost:`` block of a preset, each value with its rule."""
    trace = (
        f"  w_trace: {p['w_trace']:g}   # D_REF^2 / trace_init = 0.25 / {p['trace_init']:.4g}"
        if p["w_trace"]
        else "  w_trace: 0   # the paper's w = 0 comparison"
    )
    return (
        "cost:\n"
        "  # Written by studies/paper/weights.py (the rule is in its docstring; "
        f"D_REF = {D_REF} m,\n"
        f"  # trace_init = trace(Sigma_T) of the initial mean plan = {p['trace_init']:.4g},\n"
        f"  # T = {p['horizon']:g} s). Rerun it after a change of layout or physics.\n"
        f"{trace}\n"
        f"  control_weight: {p['control_weight']:g}   # 2 D_REF^2 T / (2 pi)^2: one full turn "
        "over T = D_REF^2\n"
    )


def write(table: dict) -> None:
    """Replace the ``cost:`` block (the last block) of every preset with :func:`cost_block`."""
    for name, p in table.items():
        path = EXPERIMENT_DIR / f"{name}.yaml"
        text = path.read_text()
        head = text[: text.index("\ncost:") + 1]
        path.write_text(head + cost_block(p))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--write", action="store_true", help="rewrite the cost block of conf/experiment/*.yaml"
    )
    args = parser.parse_args(argv)
    table = preset_weights()
    print(
        f"{'preset':32s} {'scenario':24s} {'trace_init':>10s} {'info_init':>10s} "
        f"{'w_trace':>9s} {'w_info':>9s} {'R':>7s}"
    )
    for name, p in table.items():
        print(
            f"{name:32s} {p['scenario']:24s} {p['trace_init']:10.4g} "
            f"{p['info_gain_init']:10.4g} {p['w_trace']:9.4g} {p['w_info']:9.4g} "
            f"{p['control_weight']:7.4g}"
        )
    if args.write:
        write(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
