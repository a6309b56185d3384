"""The restart policy: how many starts a run makes, and when a start ends.

Configuration (the ``restarts:`` block of ``conf/optimizer/cem.yaml`` and ``pi2.yaml``, the
restart keys of ``scp.yaml`` and ``casadi.yaml``), validated here once, naming the offending key,
before any rollout is spent; the runner (:mod:`activeslam.optimizers.runner`) obeys it.

* **Budget split** (``starts``): start ``i`` of ``n`` gets ``left / (n - i)`` of the budget, so
  what a start leaves unspent passes to the following ones.
* **Restart on stall** (``restart_on_stall``, ``stall_iterations``, ``stall_fraction``): a start
  that goes :meth:`RestartPolicy.stall_limit` iterations without a new best plan (or converges)
  is ended, and the search restarts from the runner's screen with what is left.
* **Restarts of a local method** (``restart_from: initial``, ``restart_limit``,
  ``stall_iterations: null``; :meth:`RestartPolicy.local`): each restart screens the start
  distribution (a new basin), once the previous start has ended by itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from activeslam.core.params import (
    Boolean,
    Integer,
    Options,
    ParameterError,
    Real,
    validate_fields,
)
from activeslam.optimizers.budget import Budget

#: the keys of a ``restarts:`` block
POLICY_KEYS = tuple(
    "starts screen screen_scales restart_on_stall stall_iterations stall_fraction restart_from "
    "restart_limit".split()
)
#: where a restart's screen draws from: around the best plan so far, or the initial distribution
RESTART_FROM = ("best", "initial")
#: the restart policy of the default sampling searches (``conf/optimizer/cem.yaml``, ``pi2.yaml``)
RESTARTS = {
    "starts": 1,
    "screen": 100,
    "screen_scales": 5,
    "restart_on_stall": True,
    "stall_iterations": 10,
    "stall_fraction": 0.6,
}


@dataclass(frozen=True)
class RestartPolicy:
    """How a run's budget is split across starts (see the module docstring).

    Args:
        starts: planned starts (>= 1).
        screen: draws screened before each restart, the best taken (0: one draw).
        screen_scales: the screen's draws are split over the spreads ``3^-j``, ``j = 0 ..
            screen_scales - 1``, in the standardized space; the restart takes the largest
            spread at which a draw beat the centre.
        restart_on_stall: end a start that stalls or converges and restart while budget is left.
        stall_iterations: the stall test's length (>= 1; ``None``: a start ends only by
            itself) ...
        stall_fraction: ... or this fraction of the iterations the start's share allows,
            whichever is longer (>= 0).
        restart_from: ``"best"`` (the screen draws around the best point so far, itself a
            candidate) or ``"initial"`` (from the start distribution, the best draw taken even
            when worse than the best so far).
        restart_limit: the most restarts (``None``: as many as the budget allows).

    Raises:
        ParameterError: naming the field; from :meth:`from_config`, the block's key as well.
    """

    starts: int = 1
    screen: int = 0
    screen_scales: int = 1
    restart_on_stall: bool = False
    stall_iterations: int | None = 5
    stall_fraction: float = 0.0
    restart_from: str = "best"
    restart_limit: int | None = None

    _parameter_constraints: ClassVar[dict] = {
        "starts": [Integer(1)],
        "screen": [Integer(0)],
        "screen_scales": [Integer(1)],
        "restart_on_stall": [Boolean()],
        "stall_iterations": [Integer(1), None],
        "stall_fraction": [Real(0)],
        "restart_from": [Options(RESTART_FROM)],
        "restart_limit": [Integer(0), None],
    }

    def __post_init__(self) -> None:
        validate_fields(self)

    @classmethod
    def from_config(
        cls, block: RestartPolicy | Mapping[str, Any] | None, key: str = "restarts"
    ) -> RestartPolicy | None:
        """A policy from a YAML block (a mapping of :data:`POLICY_KEYS`), ``None`` for null;
        errors name ``<key>.<field>`` (the block's argument, ``restarts``).
        """
        if block is None or isinstance(block, RestartPolicy):
            return block
        try:
            items = dict(block)
        except (TypeError, ValueError):
            raise ParameterError(key, f"a mapping of {list(POLICY_KEYS)} or null", block) from None
        unknown = sorted(set(items) - set(POLICY_KEYS))
        if unknown:
            raise ParameterError.because(
                f"{key}.{unknown[0]}", f"unknown key (expected one of {list(POLICY_KEYS)})"
            )
        try:
            return cls(**items)
        except ParameterError as exc:
            raise exc.prefixed(key) from None

    @classmethod
    def local(cls, screen: int, limit: int | None) -> RestartPolicy:
        """A local method's: up to ``limit`` restarts (``None``: until the budget is spent),
        each the best of ``screen`` draws of the start distribution, with all that is left.
        """
        return cls(
            screen=screen,
            restart_on_stall=limit != 0,
            stall_iterations=None,
            restart_from="initial",
            restart_limit=limit,
        )

    def stall_limit(self, budget: Budget, per_iteration: int) -> float | None:
        """The stall test's length for a start granted ``budget`` (``None``: no stall test)."""
        if self.stall_iterations is None:
            return None
        return max(
            self.stall_iterations, self.stall_fraction * budget_iterations(budget, per_iteration)
        )


def budget_iterations(budget: Budget, per_iteration: int) -> float:
    """The iterations a start's budget allows (0 when only the wall time bounds it)."""
    n = min(
        budget.max_iterations or np.inf, (budget.max_rollouts or np.inf) / max(1, per_iteration)
    )
    return 0.0 if not np.isfinite(n) else float(n)
