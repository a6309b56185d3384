"""``check_optimizer``: the behaviour every optimizer must show, built-in or a user's.

Run it from a user's own pytest (``check_optimizer(MySampler(population=20))``) as the
repository's conformance suite runs it over every ``conf/optimizer/*.yaml``. Each check runs the
optimizer through :func:`activeslam.optimizers.runner.minimize`, the app's own entry point, with a
shared budget (the optimizer's own budget keys do not matter), and fails with an
``AssertionError`` naming the check:

* ``budget``: never more rollouts than ``budget.max_rollouts`` (an ask/tell optimizer spends
  exactly that, unless it converged); the history's ``rollouts`` rise
  (to the result's, for an ask/tell optimizer; a gradient method may score its iterates after
  its last row) and its ``iteration`` counts the rows;
* ``history``: the common columns (:data:`~activeslam.optimizers.runner.HISTORY_COLUMNS`);
* ``deterministic``: the same seed gives the same plan;
* ``never_worse_than_start``: the result is no worse than the start plan;
* ``improves``: on a quadratic whose optimum is four start deviations away, the best plan and
  the last batch go where the costs are low (an optimizer that keeps the worst plans fails it);
* ``survives_infeasible``: a problem on which every plan is infeasible returns the start plan;
* ``floor``: on a real planning problem (``experiment=fig1_trace``, ``profile=reduced``: the
  shaped start and the end-point chart), at an equal budget over several seeds, the best cost is
  not worse than ``random``'s beyond noise (see :func:`check_floor`). A sampler that ignores the
  standardized space (draws where the plan's own coordinates suggest) fails it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from activeslam.core.types import CostTerms
from activeslam.optimizers.problems import quadratic
from activeslam.optimizers.runner import (
    HISTORY_COLUMNS,
    AskTell,
    Descent,
    OptimizeResult,
    minimize,
)

__all__ = ["FLOOR_OVERRIDES", "check_floor", "check_optimizer", "floor_problem"]

#: the real planning problem of the floor check: the main job's experiment, reduced scale
FLOOR_OVERRIDES = ("experiment=fig1_trace", "profile=reduced")
#: the floor check's budget per run (rollouts) and seeds
FLOOR_ROLLOUTS = 300
FLOOR_SEEDS = (0, 1, 2, 3, 4)
#: how much worse than ``random`` the floor check tolerates, as a fraction of its mean cost,
#: besides noise (the one-sided 95% bound of the paired difference must stay below it)
FLOOR_TOLERANCE = 0.02


def _run(opt: Any, problem: Any, seed: int, rollouts: int) -> OptimizeResult:
    budget = {"max_rollouts": rollouts, "max_iterations": None, "max_wall_time_s": None}
    return minimize(opt, problem, np.random.default_rng(seed), budget=budget)


def _check(name: str, ok: bool, message: str) -> None:
    if not ok:
        raise AssertionError(f"check_optimizer: {name}: {message}")


class _Infeasible:
    """A problem on which every plan is infeasible (``+inf``)."""

    def __init__(self, dim: int = 4) -> None:
        self.dim, self.lower, self.upper = dim, -np.ones(dim), np.ones(dim)
        self.init_mean, self.init_std = np.zeros(dim), 0.3 * np.ones(dim)
        self.rollouts = 0

    def evaluate(self, thetas: NDArray[np.float64], rng: Any = None) -> CostTerms:
        k = np.atleast_2d(thetas).shape[0]
        self.rollouts += k
        inf = np.full(k, np.inf)
        return CostTerms(inf, {"goal": inf, "uncertainty": inf, "control": inf}, inf < 0)


def floor_problem() -> Any:
    """The floor check's planning problem, built from the shipped YAMLs."""
    from hydra import compose, initialize_config_dir

    from activeslam.experiments.app import build
    from activeslam.experiments.registry import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=list(FLOOR_OVERRIDES))
    return build(cfg)[1]


def check_floor(
    optimizer: Any,
    problem: Any = None,
    rollouts: int = FLOOR_ROLLOUTS,
    seeds: Sequence[int] = FLOOR_SEEDS,
    reference: Any = None,
) -> dict[str, float]:
    """Compare ``optimizer`` with ``random`` (``reference``) at ``rollouts`` over ``seeds``.

    The unit is the seed: ``d_s = best(optimizer) - best(random)``. The check fails when the
    one-sided 95% lower bound of ``mean(d)`` (Student t) exceeds
    :data:`FLOOR_TOLERANCE` of random's mean cost, i.e. when the optimizer is worse than
    ``random`` beyond noise. Returns the means and the bound.
    """
    from activeslam.experiments.registry import make

    problem = floor_problem() if problem is None else problem
    reference = make("optimizer", "random") if reference is None else reference
    mine = np.array([_run(optimizer, problem, s, rollouts).cost for s in seeds])
    base = np.array([_run(reference, problem, s, rollouts).cost for s in seeds])
    d = mine - base
    n = len(d)
    spread = float(d.std(ddof=1) / np.sqrt(n)) if n > 1 else 0.0
    lower = float(d.mean() - stats.t.ppf(0.95, max(n - 1, 1)) * spread)
    allowed = FLOOR_TOLERANCE * abs(float(base.mean()))
    _check(
        "floor",
        bool(np.all(np.isfinite(mine))) and lower <= allowed,
        f"at {rollouts} rollouts over seeds {list(seeds)} the best cost is {mine.mean():.4g} "
        f"against random's {base.mean():.4g} (paired difference {d.mean():+.4g}, one-sided 95% "
        f"lower bound {lower:+.4g} > {allowed:.3g}): worse than random draws from the start "
        "distribution N(0, I) of the standardized space (docs/plugins.md)",
    )
    return {"mean": float(mine.mean()), "random": float(base.mean()), "lower": lower}


def _check_improves(optimizer: Any, rollouts: int = 800) -> None:
    """On a quadratic whose optimum lies four start deviations away, the search must go where
    the costs are low: its best plan below 0.1 of the start's cost and its last batch's median
    below 0.25 (a baseline that declares ``converges = False``, such as ``random``: a best plan
    below half the start's). Draws around the start alone reach about 0.1; a search that
    weights the worst plans walks away, and its last batch shows it.
    """
    problem = quadratic(4)
    problem.init_mean = np.full(4, 1.8)
    start = problem.value(problem.init_mean)
    result = _run(optimizer, problem, 20, rollouts)
    best = problem.value(result.theta)
    if not getattr(optimizer, "converges", True):
        _check(
            "improves",
            best < 0.5 * start,
            f"best cost {best:.4g}, not below half the start's {start:.4g}",
        )
        return
    _check(
        "improves",
        best < 0.1 * start,
        f"best cost {best:.4g} after {rollouts} rollouts, not below 0.1 of the start's {start:.4g}",
    )
    if result.population is not None and len(result.population) > 1:
        last = float(np.median([problem.value(t) for t in result.population]))
        _check(
            "improves",
            last < 0.25 * start,
            f"the last batch's median cost {last:.4g} is not below 0.25 of the start's "
            f"{start:.4g}: the search does not move towards low costs",
        )


def check_optimizer(
    optimizer: Any,
    floor: bool = True,
    rollouts: int = 400,
    make_problem: Callable[[], Any] | None = None,
) -> None:
    """Run every check of the module docstring on ``optimizer`` (``floor=False`` skips the
    planning-problem check, which takes some seconds).
    """
    make_problem = make_problem or (lambda: quadratic(6))
    problem = make_problem()
    start_cost = float(problem.evaluate(problem.init_mean[None]).total[0])
    result = _run(optimizer, make_problem(), 0, rollouts)
    history = result.history
    _check(
        "budget",
        result.rollouts <= rollouts,
        f"{result.rollouts} rollouts spent of a budget of {rollouts}",
    )
    if isinstance(optimizer, AskTell):  # the runner spends a budget exactly, or converged
        _check(
            "budget",
            result.rollouts == rollouts or result.status == "converged",
            f"{result.rollouts} rollouts spent of {rollouts}, status {result.status}",
        )
    missing = [c for c in HISTORY_COLUMNS if c not in history.columns]
    _check("history", not missing, f"history lacks the columns {missing}")
    _check(
        "history",
        len(history) == result.iterations
        and list(history["iteration"]) == list(range(1, len(history) + 1)),
        "the history's iteration column must count its rows 1, 2, ...",
    )
    _check(
        "budget",
        bool(history["rollouts"].is_monotonic_increasing)
        and int(history["rollouts"].iloc[-1]) <= result.rollouts,
        "the history's rollouts must rise, up to the result's",
    )
    again = _run(optimizer, make_problem(), 0, rollouts)
    _check(
        "deterministic",
        bool(np.array_equal(again.theta, result.theta)),
        "two runs with the same seed returned different plans",
    )
    _check(
        "never_worse_than_start",
        result.cost <= start_cost,
        f"returned cost {result.cost:.6g}, worse than the start plan's {start_cost:.6g}",
    )
    _check_improves(optimizer)
    if not isinstance(optimizer, Descent):  # gradient methods need symbolic()
        stuck = _run(optimizer, _Infeasible(), 0, 60)
        _check(
            "survives_infeasible",
            not np.isfinite(stuck.cost) and stuck.rollouts <= 60,
            f"on an all-infeasible problem: cost {stuck.cost}, {stuck.rollouts} rollouts",
        )
    if floor:
        check_floor(optimizer)
