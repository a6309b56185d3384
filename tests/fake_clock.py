"""A fake clock for the optimizers' wall-time budget: deterministic tests of ``max_wall_time_s``.

The optimizer core reads the time as ``time.perf_counter()`` through its modules' ``time``
name (``optimizers/runner.py``, ``optimizers/ipopt_callbacks.py``, ...). :func:`install`
replaces that name, in every loaded module of ``activeslam.optimizers``, by a
:class:`FakeClock` whose ``perf_counter`` stands still until a test advances it (e.g. a fixed
amount per evaluated batch: :class:`Ticking`); every other ``time`` function is the real one.
No test then depends on how fast the machine is.
"""

from __future__ import annotations

import inspect
import sys
import time

import numpy as np

from activeslam.core.types import CostTerms


class FakeClock:
    """``perf_counter()`` returns :attr:`now`, which :meth:`advance` moves, and which each
    reading moves on by ``per_read`` seconds (0: it stands still between advances).
    """

    def __init__(self, start: float = 1000.0, per_read: float = 0.0):
        self.now, self.per_read, self.reads = float(start), float(per_read), 0

    def perf_counter(self) -> float:
        now = self.now
        self.now += self.per_read
        self.reads += 1
        return now

    def advance(self, seconds: float) -> None:
        self.now += float(seconds)

    def __getattr__(self, name):  # the rest of the time module is the real one
        return getattr(time, name)


def _is_clock(value) -> bool:
    return value is time.perf_counter or (
        getattr(value, "__name__", None) == "perf_counter"
        and isinstance(getattr(value, "__self__", None), FakeClock)
    )


def install(monkeypatch, per_read: float = 0.0) -> FakeClock:
    """Patch the clock of every loaded ``activeslam.optimizers`` module; returns the clock.

    Both ways the modules read it are patched: the module's ``time`` name (``time.perf_counter()``
    at call time) and a function default bound to ``time.perf_counter`` at import (``def
    run(..., clock=time.perf_counter)``).
    """
    import activeslam.optimizers.runner  # noqa: F401 (the module that reads the clock)

    clock = FakeClock(per_read=per_read)
    patched = []
    for name, module in list(sys.modules.items()):
        if not name.startswith("activeslam.optimizers") or module is None:
            continue
        clock_name = getattr(module, "time", None)
        if clock_name is time or isinstance(clock_name, FakeClock):
            monkeypatch.setattr(module, "time", clock)
            patched.append(name)
        for attr, func in list(vars(module).items()):
            defaults = getattr(func, "__defaults__", None)
            if inspect.isfunction(func) and defaults and any(_is_clock(d) for d in defaults):
                fake = tuple(clock.perf_counter if _is_clock(d) else d for d in defaults)
                monkeypatch.setattr(func, "__defaults__", fake)
                patched.append(f"{name}.{attr}")
    assert "activeslam.optimizers.runner.minimize" in patched, patched
    return clock


class Ticking:
    """A problem whose every ``evaluate`` call takes ``seconds`` on ``clock`` (and is recorded)."""

    def __init__(self, problem, clock: FakeClock, seconds: float):
        self.inner, self.clock, self.seconds, self.seen = problem, clock, seconds, []
        for key in ("lower", "upper", "init_mean", "init_std", "dim"):
            setattr(self, key, getattr(problem, key))

    def __getattr__(self, name):
        return getattr(self.__dict__["inner"], name)

    def evaluate(self, thetas, rng=None) -> CostTerms:
        self.seen.append(np.array(np.atleast_2d(thetas), copy=True))
        self.clock.advance(self.seconds)
        return self.inner.evaluate(thetas, rng)
