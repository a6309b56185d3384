"""The tuning study's ranking: within each (preset, seed), across presets of different scale,
the first configuration in the grid's order on a tie, a failed job last.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from studies.tuning import run as T


def _table(costs):
    rows = []
    for (preset, seed, population, rho), cost in costs.items():
        rows.append(
            {
                "preset": preset,
                "seed": seed,
                "cfg.optimizer.population": float(population),  # as parquet gives it back
                "cfg.optimizer.rho": rho,
                "plan_cost": cost,
                "status": "ok" if np.isfinite(cost) else "failed",
            }
        )
    return pd.DataFrame(rows)


GRID = {"population": [20, 30], "rho": [0.2, 0.3]}


def test_the_configuration_best_on_every_problem_wins_whatever_the_scale():
    """(30, 0.2) is best on both problems; problem b's costs are 100x a's, and on b another
    configuration is far worse than on a: a mean of costs would be swayed, ranks are not.
    """
    costs = {}
    for preset, scale in (("a", 1.0), ("b", 100.0)):
        for seed in (0, 1):
            for i, c in enumerate(T.configurations(GRID)):
                p, r = c["population"], c["rho"]
                costs[preset, seed, p, r] = scale * (1.0 if (p, r) == (30, 0.2) else 1.1 + i)
    ranked = T.rank(_table(costs), GRID)
    best = int(ranked["mean_rank"].to_numpy().argmin())
    assert T.configurations(GRID)[best] == {"population": 30, "rho": 0.2}
    assert ranked["mean_rank"].iloc[best] == 1.0
    assert (ranked["n"] == 4).all()


def test_a_failed_job_ranks_last_and_a_tie_goes_to_the_first():
    costs = {("a", 0, p, r): 1.0 for p in (20, 30) for r in (0.2, 0.3)}
    costs["a", 0, 20, 0.2] = np.inf  # failed
    ranked = T.rank(_table(costs), GRID)
    assert ranked["mean_rank"].iloc[0] == 4.0
    assert int(ranked["mean_rank"].fillna(np.inf).to_numpy().argmin()) == 1
