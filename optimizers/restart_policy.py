"""The restart policy: how many starts a run makes, and when a start ends.

It is configuration, read from the ``restarts:`` block of ``conf/optimizer/cem.yaml`` and
``pi2.yaml`` and from the restart keys of ``scp.yaml`` and ``casadi.yaml``, so it lives apart
from the run loop that obeys it (:mod:`activeslam.optimizers.runner`): every optimizer that
builds a policy validates its keys here, once, naming the offending key, before any rollout is
spent.

* **Budget split** (``starts``). ``starts`` runs of the inner search share the run's budget:
  start ``i`` of ``n`` gets ``left / (n - i)``, so what a start leaves unspent (it converged)
  passes to the following ones. A planned start is the plain search from the initial
  distribution, with its own draws: whether one run reaches a distant basin is a matter of
  luck, so two independent tries fail together far less often than one.
* **Restart on stall** (``restart_on_stall``, ``stall_iterations``, ``stall_fraction``). A
  start that goes ``stall_iterations`` iterations in a row without a new best plan (or that
  converges) is ended, and the search restarts with what is left from a screen
  (the runner's screen). :meth:`RestartPolicy.stall_limit` lengthens the test
  with the start's share: a larger budget affords a full-spread start a longer way to a distant
  basin.
* **Restarts of a local method** (``restart_from: initial``, ``restart_limit``,
  ``stall_iterations: null``). A deterministic local search (SCP, IPOPT) that has converged
  would converge again from the best plan, so its restarts screen the initial distribution
  instead (a new basin), at most ``restart_limit`` times, each once the previous start has
  ended by itself (its own convergence test says when).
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
POLICY_KEYS = (
    "starts",
    "screen",
    "screen_scales",
    "restart_on_stall",
    "stall_iterations",
    "stall_fraction",
    "restart_from",
    "restart_limit",
)
#: where a restart's screen draws from: around the best plan so far, or the initial distribution
RESTART_FROM = ("best", "initial")
#: the restart policy of the default sampling searches (``conf/optimizer/cem.yaml`` and
#: ``pi2.yaml``, where each value's reason is written; the classes default to it so that code
#: and command line run the same search)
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
        screen: plans drawn around the best plan so far before each restart on stall, the
            restart's mean being the best of them (0: one draw).
        screen_scales: the screen's draws are split over this many spreads ``init_std *
            3^-j``, ``j = 0 .. screen_scales - 1``, around ``init_mean``, and the start takes the
            spread of the draw it starts from (1: the initial spread only).
        restart_on_stall: end a start that stalls (``stall_iterations`` iterations in a row
            without a new best plan, or the inner search's own convergence) and restart, while
            budget is left: a screen around the best-so-far (at the same spreads) picks the
            restart's mean and spread.
        stall_iterations: the stall test's length (>= 1; ``None``: no stall test, a start ends
            only by itself) ...
        stall_fraction: ... or this fraction of the iterations the start's budget share allows,
            whichever is longer (>= 0; 0: ``stall_iterations`` alone): a larger budget affords
            a full-spread start a longer way to a distant basin.
        restart_from: ``"best"`` (a restart's screen draws around the best plan so far, which
            is among the candidates) or ``"initial"`` (from ``N(init_mean, init_std^2)``, the
            best draw taken even when it is worse than the best so far).
        restart_limit: the most restarts (``None``: as many as the budget allows).

    Raises:
        ParameterError: naming the field (``starts: expected an integer >= 1, got 0``); built
            from a YAML block by :meth:`from_config`, naming the block's key as well.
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

    @property
    def trivial(self) -> bool:
        """One start from ``init_mean``, no restart: the inner search alone."""
        return self.starts == 1 and self.screen == 0 and not self.restart_on_stall

    def stall_limit(self, budget: Budget, per_iteration: int) -> float | None:
        """The stall test's length for a start granted ``budget`` (``None``: no stall test):
        ``stall_iterations``, or ``stall_fraction`` of the iterations the budget allows,
        whichever is longer.
        """
        if self.stall_iterations is None:
            return None
        return max(
            self.stall_iterations, self.stall_fraction * budget_iterations(budget, per_iteration)
        )


def budget_iterations(budget: Budget, per_iteration: int) -> float:
    """The iterations a start's budget allows (0 when only the wall time bounds it: a wall
    time says nothing of the number of iterations, so the stall test keeps its fixed length).
    """
    counts = [
        budget.max_iterations or np.inf,
        (budget.max_rollouts or np.inf) / max(1, per_iteration),
    ]
    n = min(counts)
    return 0.0 if not np.isfinite(n) else float(n)


def too_small(share: dict, per_iteration: int) -> bool:
    """Whether a budget share allows less than one iteration (of ``per_iteration`` rollouts):
    a planned start with such a share takes all that is left instead, since splitting it
    further would leave every start too little to search.
    """
    return (share["max_rollouts"] is not None and share["max_rollouts"] < per_iteration + 1) or (
        share["max_iterations"] is not None and share["max_iterations"] < 1
    )
