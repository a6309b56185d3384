"""Every built-in satisfies its interface, written as a ``typing.Protocol``.

Each YAML of ``conf/estimator``, ``conf/cost`` and ``conf/optimizer`` is built through the
registry and checked against its Protocol twice: ``isinstance`` (the Protocols are
``runtime_checkable``: every member is present) and, with ``inspect``, every method's signature
(the Protocol's parameters in the same order, names and kinds; any extra parameter optional; an
annotation, where the implementation writes one, no wider than the Protocol's). The problems an
optimizer sees (the planning problem, the test functions) are checked
against :class:`~activeslam.optimizers.base.Problem` the same way.
"""

from __future__ import annotations

import inspect
import types
import typing
from typing import Any

import numpy as np
import pytest
from compose_helpers import compose_cfg

from activeslam.estimators.base import Estimator, EstimatorProtocol
from activeslam.experiments.app import build
from activeslam.experiments.registry import config_options, make
from activeslam.optimizers.base import Problem, SymbolicProblem
from activeslam.optimizers.problems import quadratic, rosenbrock
from activeslam.optimizers.runner import AskTell, Descent
from activeslam.planning.costs import (
    Cost,
    CostProtocol,
    SymbolicCostProtocol,
    symbolic_uncertainty_of,
)

PROTOCOLS = {"estimator": EstimatorProtocol, "cost": CostProtocol, "optimizer": AskTell}
BASES = {"estimator": Estimator, "cost": Cost}
OPTIONS = [(group, option) for group in PROTOCOLS for option in config_options(group)]


def _methods(protocol: type) -> list[str]:
    """The methods a Protocol declares (its own and its Protocol bases'), not its attributes."""
    names = {
        name
        for cls in protocol.__mro__
        if cls not in (object, typing.Protocol, typing.Generic)
        for name in vars(cls)
        if not name.startswith("_") or name == "__call__"
    }
    return sorted(n for n in names if inspect.isfunction(inspect.getattr_static(protocol, n)))


def _hints(fn: Any) -> dict[str, Any]:
    return typing.get_type_hints(fn)


def _members(tp: Any) -> set[Any]:
    """The alternatives of a union type (``X | Y``, ``Optional[X]``), or ``{tp}``."""
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        return set(typing.get_args(tp))
    return {tp}


def _no_wider(impl: Any, proto: Any, *, covariant: bool) -> bool:
    """Whether an annotation ``impl`` fits the Protocol's ``proto``: a return type may be
    narrower (``covariant``); a parameter type the same or wider.
    """
    if impl is Any or proto is Any or impl == proto:
        return True
    narrow, wide = (impl, proto) if covariant else (proto, impl)
    wide_members = _members(wide)
    for tp in _members(narrow):
        origin = typing.get_origin(tp) or tp
        ok = any(
            tp == w
            or w is Any
            or (
                isinstance(origin, type)
                and isinstance(typing.get_origin(w) or w, type)
                and issubclass(origin, typing.get_origin(w) or w)
            )
            for w in wide_members
        )
        if not ok:
            return False
    return True


def check_signature(impl: Any, proto: Any, where: str) -> None:
    """``impl`` accepts every call the Protocol's method ``proto`` allows, with its types."""
    got = list(inspect.signature(impl).parameters.values())
    want = list(inspect.signature(proto).parameters.values())
    if inspect.ismethod(impl):  # bound: compare without the Protocol's ``self``
        want = want[1:]
    assert len(got) >= len(want), f"{where}: {inspect.signature(impl)} lacks parameters"
    for g, w in zip(got, want, strict=False):
        assert (g.name, g.kind) == (w.name, w.kind), (
            f"{where}: parameter {g.name!r} ({g.kind.description}), the Protocol has "
            f"{w.name!r} ({w.kind.description})"
        )
        if w.default is not inspect.Parameter.empty:
            assert g.default is not inspect.Parameter.empty, f"{where}: {g.name} needs a default"
    for extra in got[len(want) :]:
        optional = extra.default is not inspect.Parameter.empty or extra.kind in (
            inspect.Parameter.VAR_POSITIONAL,
            inspect.Parameter.VAR_KEYWORD,
        )
        assert optional, f"{where}: extra parameter {extra.name!r} without a default"
    got_hints, want_hints = _hints(impl), _hints(proto)
    for name, tp in want_hints.items():
        if name in got_hints:
            assert _no_wider(got_hints[name], tp, covariant=name == "return"), (
                f"{where}: {name} is annotated {got_hints[name]}, the Protocol says {tp}"
            )


def check_protocol(obj: object, protocol: type, where: str) -> None:
    assert isinstance(obj, protocol), f"{where}: {obj!r} does not satisfy {protocol.__name__}"
    for name in _methods(protocol):
        check_signature(getattr(obj, name), getattr(protocol, name), f"{where}.{name}")


def test_the_protocols_declare_their_methods():
    assert _methods(EstimatorProtocol) == ["innovation", "predict", "step", "update"]
    assert _methods(CostProtocol) == ["__call__"]
    assert _methods(SymbolicCostProtocol) == ["__call__", "symbolic_uncertainty"]
    assert _methods(Descent) == ["descend"]
    assert _methods(AskTell) == ["ask", "start", "tell"]
    assert _methods(Problem) == ["evaluate"]
    assert _methods(SymbolicProblem) == ["evaluate", "symbolic"]


@pytest.mark.parametrize(("group", "option"), OPTIONS, ids=[f"{g}/{o}" for g, o in OPTIONS])
def test_every_built_in_satisfies_its_protocol(group, option):
    obj = make(group, option)
    # an optimizer is an ask/tell sampler or a gradient method's Descent
    protocol = Descent if isinstance(obj, Descent) else PROTOCOLS[group]
    check_protocol(obj, protocol, f"{group}/{option}")
    # the base classes satisfy their Protocol too, so a plug-in subclass starts from it
    base = BASES.get(group)
    for name in _methods(protocol) if base is not None else []:
        check_signature(getattr(base, name), getattr(protocol, name), base.__name__)
    if group == "cost" and symbolic_uncertainty_of(obj) is not None:
        check_protocol(obj, SymbolicCostProtocol, f"{group}/{option}")


def test_an_object_without_the_methods_satisfies_none():
    for protocol in (*PROTOCOLS.values(), Descent, Problem, SymbolicProblem):
        assert not isinstance(object(), protocol)


def test_the_problems_an_optimizer_sees_satisfy_the_problem_protocol():
    problem = build(compose_cfg())[1]
    problems = {
        "planning": problem,
        "quadratic": quadratic(),
        "rosenbrock": rosenbrock(),
    }
    for where, p in problems.items():
        check_protocol(p, SymbolicProblem, where)
        terms = p.evaluate(np.asarray(p.init_mean, float)[None], np.random.default_rng(0))
        assert terms.total.shape == (1,)
        assert p.lower.shape == p.upper.shape == p.init_mean.shape == (p.dim,)
