"""Constructor constraints declared once per class, checked by one function.

A class that validates its arguments declares them in a class attribute, as scikit-learn's
``_parameter_constraints`` does: each constructor argument maps to a list of constraints, and a
value is valid when it satisfies any one of them (``None`` in the list allows ``None``)::

    class CrossEntropy(GaussianSearch):
        _parameter_constraints = {
            **GaussianSearch._parameter_constraints,
            "rho": [Real(0, 1, closed="neither")],
        }

        @validated
        def __init__(self, rho: float = 0.1, ...) -> None: ...

:func:`validated` wraps an ``__init__``: it binds the call's arguments, checks each one the
class declares, and calls the body with the checked values (an integer given as ``30.0`` arrives
as ``30``, a real as a ``float``). A frozen dataclass calls :func:`validate_fields` in its
``__post_init__`` instead. Both go through :func:`validate_params`.

A violation raises :class:`ParameterError` (a ``ValueError``) naming the *argument*, never a
config path: ``population: expected an integer >= 2, got 1``. The app layer, which knows where
the value came from, prefixes the config group (:meth:`ParameterError.prefixed`), so that the
user reads ``optimizer.population: expected an integer >= 2, got 1``.
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ParamSpec, TypeVar

import numpy as np

from activeslam.core.validation import fmt, fmt_bound

__all__ = [
    "Boolean",
    "Instance",
    "Integer",
    "Interval",
    "Options",
    "ParameterError",
    "Real",
    "validate_fields",
    "validate_params",
    "validated",
]

_NO_VALUE = object()


class ParameterError(ValueError):
    """An argument outside its declared constraint.

    Attributes:
        name: the argument (``population``), or the config key once the app has prefixed it
            (``optimizer.population``).
        expected: what was expected, as a phrase (``an integer >= 2``); or, with ``reason``,
            the whole explanation after the name.
        value: the value given (absent for an error about several values at once).
    """

    def __init__(
        self, name: str, expected: str, value: Any = _NO_VALUE, *, reason: bool = False
    ) -> None:
        self.name, self.expected, self.value, self.reason = name, expected, value, reason
        text = expected if reason else f"expected {expected}"
        if value is not _NO_VALUE and not reason:
            text += f", got {fmt(value)}"
        super().__init__(f"{name}: {text}")

    @classmethod
    def because(cls, name: str, reason: str) -> ParameterError:
        """An error whose message after the name is ``reason`` as written (relations between
        arguments, an uninstalled solver, ...).
        """
        return cls(name, reason, reason=True)

    def renamed(self, name: str) -> ParameterError:
        """The same error naming ``name`` instead."""
        return ParameterError(name, self.expected, self.value, reason=self.reason)

    def prefixed(self, prefix: str) -> ParameterError:
        """The same error naming ``<prefix>.<name>`` (the config key the value came from)."""
        return self.renamed(f"{prefix}.{self.name}" if prefix else self.name)


# ------------------------------------------------------------------ constraints
_CLOSED = ("both", "left", "right", "neither")


@dataclass(frozen=True)
class Interval:
    """A finite number of ``kind`` (``int`` or ``float``) between ``left`` and ``right``.

    ``None`` leaves a side unbounded; ``closed`` says which finite bounds belong to the
    interval (``"both"``, ``"left"``, ``"right"``, ``"neither"``). An integer may be given as an
    integral float (``30.0``, as YAML or a sweep writes it) and is returned as ``int``; a real is
    returned as ``float``. Booleans are never numbers.
    """

    kind: type
    left: float | None = None
    right: float | None = None
    closed: str = "both"

    def __post_init__(self) -> None:
        if self.kind not in (int, float):
            raise TypeError(f"Interval: kind must be int or float, got {self.kind!r}")
        if self.closed not in _CLOSED:
            raise TypeError(f"Interval: closed must be one of {list(_CLOSED)}")

    def convert(self, value: Any) -> Any:
        """The value as ``kind``, or the no-value marker when it is outside the interval."""
        if isinstance(value, bool | np.bool_) or not isinstance(
            value, int | float | np.integer | np.floating
        ):
            return _NO_VALUE
        if not math.isfinite(float(value)):
            return _NO_VALUE
        if self.kind is int:
            if float(value) != int(value):
                return _NO_VALUE
            value = int(value)
        else:
            value = float(value)
        lo_in = self.closed in ("both", "left")
        hi_in = self.closed in ("both", "right")
        if self.left is not None and not (value >= self.left if lo_in else value > self.left):
            return _NO_VALUE
        if self.right is not None and not (value <= self.right if hi_in else value < self.right):
            return _NO_VALUE
        return value

    def describe(self) -> str:
        """``an integer >= 2``, ``a number in (0, 1]``, ..."""
        noun = "an integer" if self.kind is int else "a number"
        lo_in = self.closed in ("both", "left")
        hi_in = self.closed in ("both", "right")
        left, right = self._bound(self.left), self._bound(self.right)
        if self.left is not None and self.right is not None:
            lo, hi = "[" if lo_in else "(", "]" if hi_in else ")"
            return f"{noun} in {lo}{left}, {right}{hi}"
        if self.left is not None:
            return f"{noun} {'>=' if lo_in else '>'} {left}"
        if self.right is not None:
            return f"{noun} {'<=' if hi_in else '<'} {right}"
        return noun

    def _bound(self, bound: float | None) -> str:
        """An integer bound exactly (``9223372036854775807``), a real one to 6 digits."""
        if bound is None:
            return ""
        if isinstance(bound, int) or (self.kind is int and float(bound).is_integer()):
            return str(int(bound))
        return fmt_bound(bound)


def Integer(  # noqa: N802 -- read as a type in a table, like Real
    left: float | None = None, right: float | None = None, closed: str = "both"
) -> Interval:
    """An integer interval: ``Integer(2)`` is ``>= 2``, ``Integer(0, 10)`` is ``[0, 10]``."""
    return Interval(int, left, right, closed)


def Real(  # noqa: N802 -- read as a type in a table, like Integer
    left: float | None = None, right: float | None = None, closed: str = "both"
) -> Interval:
    """A real interval: ``Real(0, closed="neither")`` is ``> 0``; ``Real(0, 1, "right")`` is
    ``(0, 1]``.
    """
    return Interval(float, left, right, closed)


@dataclass(frozen=True)
class Options:
    """One of a fixed set of values, listed in a message in their order (a set: sorted).

    Text matches text only (``1`` is not ``'1'``), and a boolean is never a number.
    """

    values: Collection[Any]

    def convert(self, value: Any) -> Any:
        """The matching option, or the no-value marker."""
        for option in self.values:
            if (
                isinstance(value, str) == isinstance(option, str)
                and isinstance(value, bool) == isinstance(option, bool)
                and value == option
            ):
                return option
        return _NO_VALUE

    def describe(self) -> str:
        """``one of ['a', 'b']``."""
        values = self.values
        listed = sorted(values, key=str) if isinstance(values, set | frozenset) else list(values)
        return f"one of {fmt(listed)}"


@dataclass(frozen=True)
class Boolean:
    """A real boolean (YAML ``true`` / ``false``): ``'false'``, ``0`` or ``'maybe'`` are not
    (``bool('false')`` would silently be True).
    """

    def convert(self, value: Any) -> Any:
        """``bool(value)`` for a boolean, else the no-value marker."""
        return bool(value) if isinstance(value, bool | np.bool_) else _NO_VALUE

    def describe(self) -> str:
        """``a boolean (true or false, unquoted)``."""
        return "a boolean (true or false, unquoted)"


@dataclass(frozen=True)
class Instance:
    """An instance of ``kind`` (e.g. ``dict`` for a mapping of solver options), described as
    ``description`` in a message.
    """

    kind: type | tuple[type, ...]
    description: str

    def convert(self, value: Any) -> Any:
        """The value itself when it is a ``kind``, else the no-value marker."""
        return value if isinstance(value, self.kind) else _NO_VALUE

    def describe(self) -> str:
        """The ``description`` given."""
        return self.description


Constraint = Interval | Options | Boolean | Instance | None
Constraints = Mapping[str, Sequence[Constraint]]


def describe(constraints: Sequence[Constraint]) -> str:
    """What a list of constraints accepts, as a phrase: ``an integer >= 0 or null``."""
    words = [("null" if c is None else c.describe()) for c in constraints]
    return " or ".join(words)


def check(name: str, value: Any, constraints: Sequence[Constraint]) -> Any:
    """``value`` converted by the first of ``constraints`` it satisfies, or
    :class:`ParameterError` naming ``name``.
    """
    for constraint in constraints:
        if constraint is None:
            if value is None:
                return None
            continue
        converted = constraint.convert(value)
        if converted is not _NO_VALUE:
            return converted
    raise ParameterError(name, describe(constraints), value)


# ------------------------------------------------------------------ validation
def validate_params(constraints: Constraints, values: Mapping[str, Any]) -> dict[str, Any]:
    """Check every value of ``values`` that ``constraints`` names; return them converted.

    The one function every declaration goes through. Names in ``values`` without a constraint
    are left alone (they are checked where they are used: arrays, nested configs); the returned
    mapping holds the checked names only.
    """
    return {
        name: check(name, values[name], rules)
        for name, rules in constraints.items()
        if name in values
    }


P = ParamSpec("P")
R = TypeVar("R")


def validated(init: Callable[P, R]) -> Callable[P, R]:
    """Wrap an ``__init__``: check its arguments against ``type(self)._parameter_constraints``
    and call it with the checked values (see the module docstring).

    Only the arguments of this ``__init__``'s own signature are checked; those it passes on in
    ``**kwargs`` are checked by the ``__init__`` that names them.
    """
    signature = inspect.signature(init)

    @functools.wraps(init)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        bound = signature.bind(*args, **kwargs)
        bound.apply_defaults()
        table = getattr(type(bound.args[0]), "_parameter_constraints", {})
        bound.arguments.update(validate_params(table, bound.arguments))
        return init(*bound.args, **bound.kwargs)

    return wrapper


def validate_fields(obj: Any, names: Mapping[str, str] | None = None) -> None:
    """Check a (frozen) dataclass's fields against ``type(obj)._parameter_constraints`` and
    store the converted values; call it first thing in ``__post_init__``.

    ``names`` maps a field to the name an error should give instead (a field that came from
    another config key, as the shared ``budget.*`` ones do).
    """
    table = type(obj)._parameter_constraints
    try:
        checked = validate_params(table, {name: getattr(obj, name) for name in table})
    except ParameterError as exc:
        if names and exc.name in names:
            raise exc.renamed(names[exc.name]) from None
        raise
    for name, value in checked.items():
        object.__setattr__(obj, name, value)
