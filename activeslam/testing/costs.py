"""``check_cost``: the behaviour every cost must show, built-in or a user's.

A cost is a callable ``cost(batch, scenario) -> CostTerms`` (the protocol of
:class:`activeslam.planning.costs.Cost`). Each check fails with an ``AssertionError`` naming it:

* ``protocol``: on rollouts of the paper's single-robot problem it returns a ``CostTerms`` whose
  ``total`` and terms ``goal``, ``uncertainty``, ``control`` have shape ``(K,)``, finite for
  feasible plans, and the total is the sum of the three terms (the report splits it so);
* ``poisoned``: a NaN or infinite covariance gives a total of ``+inf`` or the clean value once the
  problem scores it (never NaN, which no optimizer could rank);
* ``plans``: the planning problem runs with it end to end (``evaluate`` on a batch of plans).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from activeslam.core.types import Belief, CostTerms
from activeslam.planning.costs import REQUIRED_TERMS
from activeslam.planning.problem import PlanningProblem

__all__ = ["check_cost"]


def _fail(name: str, message: str) -> AssertionError:
    return AssertionError(f"check_cost: {name}: {message}")


def check_cost(cost: Any) -> None:
    """Run every check of the module docstring on ``cost``."""
    from activeslam.testing.optimizers import floor_problem

    base = floor_problem()
    problem = PlanningProblem(base.scenario, base.estimator, cost, backend=base.backend)
    k = 6
    z = np.random.default_rng(0).standard_normal((k, problem.dim))
    batch = problem.simulate(problem.space.to_plan(z), None)
    raw = cost(batch, problem.scenario)
    if not isinstance(raw, CostTerms):
        raise _fail("protocol", f"returned a {type(raw).__name__}, expected a CostTerms")
    shapes = {"total": np.shape(raw.total)} | {
        t: np.shape(raw.terms[t]) if t in raw.terms else None for t in REQUIRED_TERMS
    }
    if any(s != (k,) for s in shapes.values()):
        raise _fail(
            "protocol",
            f"expected shape ({k},) for the total and the terms "
            f"{list(REQUIRED_TERMS)}; got {shapes}",
        )
    scored = problem.score(batch)
    if not np.all(np.isfinite(scored.total[scored.feasible])):
        raise _fail("protocol", "a feasible plan got a non-finite total")
    parts = sum(np.asarray(raw.terms[t], float) for t in REQUIRED_TERMS)
    if not np.allclose(np.asarray(raw.total, float), parts, rtol=1e-10, atol=1e-12):
        raise _fail("protocol", "the total is not the sum of goal, uncertainty and control")
    cov = batch.final_belief.cov.copy()
    cov[0] = np.nan
    cov[1, 0, 0] = np.inf
    poisoned = dataclasses.replace(batch, final_belief=Belief(batch.final_belief.mean, cov))
    total = problem.score(poisoned).total
    if np.any(np.isnan(total)):
        raise _fail("poisoned", "a NaN or infinite covariance gave a NaN total")
    for i in (0, 1):
        if not (total[i] == np.inf or np.isclose(total[i], scored.total[i], rtol=1e-12)):
            raise _fail("poisoned", f"sample {i}: {total[i]} (expected +inf or the clean value)")
    out = problem.evaluate(problem.space.to_plan(z[:3]))
    if np.shape(out.total) != (3,):
        raise _fail("plans", f"evaluate returned total of shape {np.shape(out.total)}")
