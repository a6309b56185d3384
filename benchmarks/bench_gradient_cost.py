"""The gradient's price in rollout-equivalents: the measurement behind ``GRADIENT_COST``.

Run from the repository root::

    python benchmarks/bench_gradient_cost.py            # every scenario, reduced profile
    python benchmarks/bench_gradient_cost.py --quick    # one scenario, few repeats

The gradient optimizers (``optimizers/scp.py``, ``optimizers/casadi_opt.py``) are charged
:data:`activeslam.optimizers.casadi_tools.GRADIENT_COST` rollout-equivalents per symbolic gradient,
so that "equal budget" compares them with the sampling methods at equal compute. This script
measures what that constant stands for, on each scenario's planning problem
(``profile=reduced``, its start plan): the time of one symbolic cost evaluation and of one
cost-and-gradient evaluation (reverse mode, the Functions the CasADi baseline calls), their
ratio, and the constraint
values' and Jacobian's time as a fraction of one cost (they are not charged: a pose-only
rollout). Each time is the best of ``--repeats`` calls. Other processes on the machine slow
every number down, the gradient (the longer call, preempted more often) more than the cost, so
a loaded machine inflates the ratio: the load average is recorded with the table, and only a
quiet machine's numbers are a measurement of the constant.

Writes ``benchmarks/results/gradient_cost.csv`` and prints the table.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pandas as pd
from hydra import compose, initialize_config_dir

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from activeslam.experiments.app import build
from activeslam.experiments.registry import CONF_DIR
from activeslam.optimizers.casadi_tools import GRADIENT_COST, compiled_functions

RESULTS = Path(__file__).resolve().parent / "results"


def best_time(fn, repeats: int) -> float:
    """The fastest of ``repeats`` calls of ``fn()``, in seconds."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def measure(scenario: str, repeats: int) -> dict:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=[f"scenario={scenario}", "profile=reduced"])
    _, problem, _, _ = build(cfg)
    sym = problem.symbolic()
    f_fn, fg_fn, g_fn, lbg, _ = compiled_functions(sym, int(problem.dim))
    theta = np.asarray(problem.init_mean, float)
    t_cost = best_time(lambda: f_fn(theta), repeats)
    t_grad = best_time(lambda: fg_fn(theta), repeats)
    row = {
        "scenario": scenario,
        "dim": int(problem.dim),
        "steps": int(problem.scenario.horizon_steps),
        "cost_ms": 1e3 * t_cost,
        "gradient_ms": 1e3 * t_grad,
        "gradient_per_cost": t_grad / t_cost,
        "constraints": int(lbg.size),
    }
    if lbg.size:
        x = ca.MX.sym("theta", int(problem.dim))
        jac = ca.Function("constraint_jacobian", [x], [ca.jacobian(g_fn(x), x)])
        row["constraint_values_per_cost"] = best_time(lambda: g_fn(theta), repeats) / t_cost
        row["constraint_jacobian_per_cost"] = best_time(lambda: jac(theta), repeats) / t_cost
    return row


def main(argv=None) -> pd.DataFrame:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="one scenario, 3 repeats")
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args(argv)
    scenarios = (
        ["single_robot"]
        if args.quick
        else sorted(p.stem for p in (CONF_DIR / "scenario").glob("*.yaml"))
    )
    repeats = 3 if args.quick else args.repeats
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    table = pd.DataFrame([measure(s, repeats) for s in scenarios])
    # other processes preempt the longer gradient call more often: a loaded machine inflates
    # the ratio, so the load is part of the record
    table["load_average"] = os.getloadavg()[0]
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    print(
        f"GRADIENT_COST = {GRADIENT_COST}; measured gradient/cost: mean "
        f"{table['gradient_per_cost'].mean():.2f}, range {table['gradient_per_cost'].min():.2f}"
        f"-{table['gradient_per_cost'].max():.2f}"
    )
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    if not args.quick:
        RESULTS.mkdir(exist_ok=True)
        table.to_csv(RESULTS / "gradient_cost.csv", index=False)
    return table


if __name__ == "__main__":
    main()
