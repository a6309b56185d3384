"""A chain of optimizers on one budget: a sampler's best plan polished by a gradient method.

``optimizer=chain optimizer.stages=[cem,casadi]`` runs its stages in turn, each from the best
plan found so far (the runner's books: one budget, one best plan, one history whose rows carry a
``stage`` column). Stage ``i`` of all but the last gets ``shares[i]`` of the rollouts (and
iterations) the chain began with; the last gets what is left. In a config a stage is the name of
a ``conf/optimizer/`` option, built from its YAML so that it runs as that option runs alone
(:func:`activeslam.experiments.registry.instantiate_option`). Within a chain a stage runs once:
the chain's restarts are the chain's own (none by default), not its stages'.

Why: a sampler finds the basin cheaply and a gradient method descends it far faster than a
sampler refines it; each alone spends its budget on the part it is poor at.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from activeslam.core.params import ParameterError
from activeslam.optimizers.budget import Budget
from activeslam.optimizers.runner import AskTell, Descent, Meter

#: the default budget fractions: half to the first stage, the rest to the second (a list, as
#: the YAML writes it; the constructor copies it)
SHARES = [0.5]


class Chain:
    """Optimizers run in turn on one budget (see the module docstring).

    Args:
        stages: two or more optimizers (in a YAML or on the command line, ``conf/optimizer``
            option names: the registry builds each from its YAML).
        shares: for every stage but the last, its fraction of the budget the chain starts
            with (each in (0, 1), summing to less than 1).
        max_iterations, max_rollouts, max_wall_time_s: the chain's budget (the runner's).
        restarts: the runner's restart policy for the whole chain (``None``: one pass).
    """

    name = "chain"

    def __init__(
        self,
        stages: Sequence[Any],
        shares: Sequence[float] = SHARES,
        max_iterations: int | None = None,
        max_rollouts: int | None = 1000,
        max_wall_time_s: float | None = None,
        restarts: Any = None,
    ) -> None:
        stages, shares = list(stages), [float(s) for s in shares]
        if len(stages) < 2:
            raise ParameterError("stages", "a list of two or more optimizers", stages)
        if len(shares) != len(stages) - 1:
            raise ParameterError(
                "shares", f"{len(stages) - 1} fractions (one per stage but the last)", shares
            )
        if any(not 0 < s < 1 for s in shares) or sum(shares) >= 1:
            raise ParameterError("shares", "fractions in (0, 1) summing to less than 1", shares)
        for i, stage in enumerate(stages):
            if not isinstance(stage, (AskTell, Descent)):
                raise ParameterError(f"stages[{i}]", "an ask/tell optimizer or a Descent", stage)
        self.stages = stages
        self.shares = shares
        self.budget = Budget(max_iterations, max_rollouts, max_wall_time_s)
        self.restarts = restarts

    def descend(self, meter: Meter, rng: np.random.Generator) -> dict[str, Any]:
        """Each stage from the best plan so far, within its share; why the last one ended."""
        rollouts, iterations = meter.left(), meter.iterations_left()
        info: dict[str, Any] = {"status": None}
        for i, stage in enumerate(self.stages):
            share_r = share_i = None
            if i < len(self.shares):
                if np.isfinite(rollouts):
                    share_r = max(1, int(self.shares[i] * rollouts))
                if np.isfinite(iterations):
                    share_i = max(1, int(self.shares[i] * iterations))
            out = dict(meter.run_stage(stage, rng, i, share_r, share_i))
            info = {**info, **{f"stage{i}_{k}": v for k, v in out.items() if k != "population"}}
            info["status"] = out.get("status")
            if info["status"] == "interrupted":
                break
        return info
