"""The meter: the runner's books as a gradient method (a ``Descent``) sees them during one start.

It is the only way a ``descend(meter, rng)`` spends the budget (``docs/plugins.md``): plans cost
1 each, symbolic work what :meth:`Meter.charge` is told (a gradient
:data:`~activeslam.optimizers.budget.GRADIENT_COST`). Nothing it does raises for the budget:
what cannot be paid is refused (``charge`` returns ``False``, ``evaluate`` ``+inf`` rows).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray


class Meter:
    """The runner's books during one start; the problem's other attributes (``dim``,
    ``lower``, ``upper``, ``symbolic``, ...) are forwarded.

    Attributes:
        space: this start's standardized space (its origin is the start plan).
        start_plan, start_cost: the plan ``(m,)`` the start begins at, and its cost.
        index: the start's number in the run (0: the first; a method resets its run state).
    """

    # books, start: the runner's (runner._Books, runner._Start; imported, the modules would loop)
    def __init__(self, books: Any, start: Any, owner: Any) -> None:
        self._books, self._start, self._owner = books, start, owner
        self.problem, self.index, self.start_cost = books.problem, start.index, start.cost
        self.space = books.space.around(start.offset, start.scale)
        self.start_plan = self.space.to_plan(np.zeros((1, books.space.dim)))[0]

    def __getattr__(self, name: str) -> Any:
        return getattr(self.__dict__["problem"], name)

    def draws(self, k: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """``k`` plans ``(k, m)`` from the start distribution (``N(0, I)`` in :attr:`space`)."""
        return self.space.to_plan(rng.standard_normal((k, self.space.dim)))

    def evaluate(self, thetas: NDArray[np.float64], rng: Any = None) -> NDArray[np.float64]:
        """Costs ``(K,)`` of plans, charged 1 each; ``+inf`` for the rows the budget left could
        not pay (not evaluated).

        Raises:
            RuntimeError: no rollout was left (the method ignored :meth:`exhausted`).
        """
        if self.left() < 1:
            raise RuntimeError(
                f"optimizer: {type(self._owner).__name__}.descend evaluated plans after the "
                "budget was spent; a Descent checks meter.exhausted() before each iteration "
                "(docs/plugins.md)"
            )
        return self._books.evaluate(None, self._start, np.asarray(thetas, float))

    def charge(self, n: int) -> bool:
        """Spend ``n`` rollout-equivalents of symbolic work; ``False`` (nothing spent) when the
        rollouts left cannot pay for it.
        """
        if n > self._books.left(self._start):
            return False
        self._books.rollouts += int(n)
        self._books.charged += int(n)
        return True

    @property
    def rollouts(self) -> int:
        """Rollout-equivalents the run has spent (plans and symbolic work)."""
        return self._books.rollouts

    @property
    def charged(self) -> int:
        """The part of :attr:`rollouts` that :meth:`charge` spent (symbolic work)."""
        return self._books.charged

    def left(self) -> float:
        """Rollouts left to this start (``inf``: unlimited)."""
        return self._books.left(self._start)

    def iterations_left(self) -> float:
        """Iterations left to this start (``inf``: unlimited)."""
        return self._books.left(self._start, iterations=True)

    def spent(self) -> int:
        """Rollout-equivalents this start has spent."""
        return self._books.rollouts - self._start.begin[0]

    def exhausted(self, need: int = 1, seconds: float = 0.0, iterations: bool = True) -> str | None:
        """What forbids spending ``need`` more rollouts (and ``seconds``), or ``None``: a budget
        status or ``interrupted``; ``iterations=False`` leaves the iteration count out.
        """
        reason = self._books.stop_reason(self._start, need, seconds)
        if reason == "max_iterations" and not iterations:
            reason = None if need <= self.left() else "max_rollouts"
        return reason

    def record(self, row: Mapping[str, Any]) -> None:
        """One iteration's history row (the method's own columns)."""
        self._books.record(self._start, row)

    def run_stage(
        self,
        optimizer: Any,
        rng: np.random.Generator,
        stage: int,
        rollouts: int | None = None,
        iterations: int | None = None,
    ) -> Mapping[str, Any]:
        """Run ``optimizer`` (ask/tell or ``Descent``) from the best point so far on the same
        books, within ``rollouts`` and ``iterations`` (``None``: all this start has left): a
        chain's stage. Returns ``{"status": ...}`` and a ``Descent``'s result scalars.
        """
        return self._books.stage(self._start, optimizer, rng, stage, rollouts, iterations)
