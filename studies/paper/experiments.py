"""The paper study's experiments as named Hydra multirun sweeps.

Each experiment of the paper (Figs. 1-11, the cost comparison and the optimizer comparison) is a
list of :class:`Sweep` s. A sweep is one ``python -m activeslam -m ...`` call over the seeds, with
one experiment preset from ``conf/experiment/`` (the preset holds the weights; the study never
sets a weight) and, where the experiment compares options, a retargeted group
(``cost=information_gain``, ``optimizer=pi2``, ...).

Why one sweep per preset and option, not one big grid: a preset may set keys of its own cost or
optimizer (``cost.w_trace``) that another option does not have; switching the group therefore
also deletes those keys (``~cost.w_trace``), and which keys to delete depends on the preset and
the option. The reduced profile's horizon also depends on the preset's scenario.

Profiles:

* ``paper`` (default): no scale overrides; the scenario YAMLs hold the paper's ``dt = 0.05`` and
  horizons.
* ``reduced``: the repository's ``profile=reduced`` group when it exists; otherwise
  ``scenario.dt = 0.25`` with ``horizon_steps`` = paper steps / 5 (the same horizon in seconds).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, OmegaConf

REPO = Path(__file__).resolve().parents[2]
CONF_DIR = REPO / "conf"

#: the reduced profile's time step and its ratio to the paper's 0.05 s (same horizon in seconds)
REDUCED_DT = 0.25
REDUCED_FACTOR = 5

#: rollout budget per run of the optimizer comparison, by profile: 3000 is the cross-entropy
#: default's compute (100 samples x 30 iterations) and PI2's (30 x 100); the reduced profile is a
#: quick check, so it uses a third of it. ``--budget`` overrides it.
DEFAULT_BUDGET = {"paper": 3000, "reduced": 1000}
#: the reference runs that define the "best known" plan get this multiple of the budget (issue 8)
REFERENCE_FACTOR = 10

#: the optimizers compared at equal budget (``random`` is the floor; ``cem_paper`` the paper's
#: plain cross-entropy; ``icem``, ``cmaes`` and ``chain`` (cem then casadi) the sample-efficient
#: planners of issue 19; ``torch_adam`` the batched gradient planner on autograd; an option without
#: a YAML on this checkout is skipped with a note) and those run at the reference budget
COMPARED_OPTIMIZERS = (
    "cem",
    "cem_paper",
    "pi2",
    "icem",
    "cmaes",
    "chain",
    "casadi",
    "scp",
    "torch_adam",
    "random",
)
REFERENCE_OPTIMIZERS = ("cem", "pi2", "casadi", "scp")

#: the trace-weighted preset of each paper scenario: the cost and optimizer comparisons run on these
SCENARIO_PRESETS = (
    "fig1_trace",
    "fig2_meet",
    "fig5_7_no_landmarks_trace",
    "fig9_10_landmarks_trace",
    "fig11_obstacle",
)


@dataclass(frozen=True)
class Experiment:
    """A paper experiment. ``base``/``treat``: the presets compared (without / with the trace)."""

    name: str
    title: str
    presets: tuple[str, ...]
    base: str | None = None
    treat: str | None = None
    kind: str = "figure"  # figure | costs | optimizers
    #: the treated preset also runs cem at REFERENCE_FACTOR x its own budget (variant
    #: ``cem_x10``): the best goal-reaching plan found, that Fig. 1's strength is measured against
    reference: bool = False


EXPERIMENTS = {
    e.name: e
    for e in (
        Experiment(
            "fig1",
            "Fig. 1: single robot, without and with the trace term",
            ("fig1_no_trace", "fig1_trace"),
            "fig1_no_trace",
            "fig1_trace",
            reference=True,
        ),
        Experiment(
            "fig1_left",
            "Fig. 1, second layout: the start arc bows toward the line (conf/scenario/"
            "single_robot_left.yaml)",
            ("fig1_left_no_trace", "fig1_left_trace"),
            "fig1_left_no_trace",
            "fig1_left_trace",
            reference=True,
        ),
        Experiment("fig2_3", "Figs. 2-3: two robots meet", ("fig2_meet",)),
        Experiment(
            "fig4_7",
            "Figs. 4-7: two robots, no landmarks, without and with the trace term",
            ("fig4_6_no_landmarks_no_trace", "fig5_7_no_landmarks_trace"),
            "fig4_6_no_landmarks_no_trace",
            "fig5_7_no_landmarks_trace",
        ),
        Experiment(
            "fig8_10",
            "Figs. 8-10: two robots through landmarks, without and with the trace term",
            ("fig8_landmarks_no_trace", "fig9_10_landmarks_trace"),
            "fig8_landmarks_no_trace",
            "fig9_10_landmarks_trace",
        ),
        Experiment("fig11", "Fig. 11: two robots around an obstacle", ("fig11_obstacle",)),
        Experiment(
            "costs",
            "Terminal trace against information gain on the same scenarios",
            SCENARIO_PRESETS,
            kind="costs",
        ),
        Experiment(
            "optimizers",
            "Optimizers against random search at equal budget",
            SCENARIO_PRESETS,
            kind="optimizers",
        ),
    )
}


@dataclass(frozen=True)
class Control:
    """A negative control (issue 21): ``experiments`` rerun with ``overrides``, a condition that
    should break the claims whose text contains one of ``targets``. Each claim it targets must
    come out "does not hold" under it; one that still holds cannot discriminate that condition.
    """

    name: str
    condition: str
    experiments: tuple[str, ...]
    overrides: dict
    targets: tuple[str, ...]
    #: a placebo: variant -> the variant whose runs it gets instead (under its own label), so
    #: that two "different" conditions are the same one
    placebo: dict = field(default_factory=dict)
    #: the optimizer comparison's reference optimizers under this control (None: all)
    references: tuple[str, ...] | None = None


#: the negative controls, one condition each (``studies/paper/run.py controls``)
CONTROLS = {
    c.name: c
    for c in (
        Control(
            "no_trace",
            "the trace term off in the traced presets (cost.w_trace = 0)",
            ("fig1", "fig1_left", "fig4_7", "fig8_10"),
            {"cost.w_trace": 0.0},
            ("with the trace term", "line landmarks", "best plan found"),
        ),
        Control(
            "no_goal",
            "the goal term off (cost.goal_weight = 0): the planner is not asked to reach the "
            "target",
            ("fig1", "fig1_left", "fig2_3", "fig4_7", "fig8_10", "fig11"),
            {"cost.goal_weight": 0.0},
            ("reaches its target", "noise-free plan ends closer"),
        ),
        Control(
            "wheel_noise_x2",
            "the true wheel noise twice what the filter assumes (evaluation.wheel_noise_scale = 2)",
            ("fig1", "fig1_left", "fig2_3", "fig4_7", "fig8_10", "fig11"),
            {"evaluation.wheel_noise_scale": 2.0},
            ("consistent", "drift the noise model predicts"),
        ),
        Control(
            "no_robot_sensing",
            "no robot-robot measurements (scenario.robot_sensing = false); the contact is the "
            "first step the robots are within sensing range of each other",
            ("fig8_10",),
            {"scenario.robot_sensing": False},
            ("robot-robot sighting", "first mutual sighting", "after the contact"),
        ),
        Control(
            "same_cost",
            "a placebo: the information-gain runs are terminal-trace runs (same seeds), so the "
            "two costs cannot differ",
            ("costs",),
            {},
            ("information gain",),
            placebo={"information_gain": "terminal_trace"},
        ),
        Control(
            "random_as_method",
            "a placebo: every optimizer's runs are random's (same seeds), so none can beat it or "
            "close any of the gap",
            ("optimizers",),
            {},
            ("beats random", "closes >="),
            placebo={o: "random" for o in COMPARED_OPTIMIZERS if o != "random"},
            references=("cem",),
        ),
        Control(
            "obstacle_ignored",
            "the planner does not see the obstacle (planning.obstacles = false); the executions "
            "still meet it",
            ("fig11",),
            {"planning.obstacles": False},
            ("safety circle",),
        ),
    )
}


def control_sweeps(control: Control, profile: str, seeds, extra: dict | None = None) -> list:
    """The sweeps of ``control``: its experiments under its overrides (then ``extra``)."""
    out = []
    refs = {} if control.references is None else {"reference_optimizers": control.references}
    for name in control.experiments:
        treated = plan_sweeps(
            name, profile, seeds, extra={**control.overrides, **(extra or {})}, **refs
        )
        plain = {s.folder: s for s in plan_sweeps(name, profile, seeds, extra=extra, **refs)}
        # a reference run (the best plan found at 10x the budget) is the yardstick, not the
        # planner under test: it runs without the control's condition
        treated = [plain[s.folder] if (s.budget_factor or 1) > 1 else s for s in treated]
        by_variant = {(s.preset, s.variant): s for s in treated}
        for s in treated:
            if s.variant in control.placebo:
                s.overrides = dict(by_variant[(s.preset, control.placebo[s.variant])].overrides)
        out += treated
    return out


@dataclass
class Sweep:
    """One multirun: a preset, a variant label, and the constant overrides of every job."""

    experiment: str
    preset: str
    variant: str  # "" | cost option | optimizer option (+ "_x10" for references)
    overrides: dict  # key -> value (constant over the jobs); "~key" -> None deletes
    seeds: list[int]
    budget: int | None = None
    budget_factor: int | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def folder(self) -> str:
        return self.preset if not self.variant else f"{self.preset}/{self.variant}"

    def spec(self) -> dict:
        return {
            "experiment": self.experiment,
            "preset": self.preset,
            "variant": self.variant,
            "overrides": self.override_list(),
            "seeds": list(self.seeds),
            "budget": self.budget,
            "budget_factor": self.budget_factor,
        }

    def override_list(self) -> list[str]:
        out = []
        for key, value in self.overrides.items():
            deletion = key.startswith("~") and value is None
            out.append(key if deletion else f"{key}={hydra_value(value)}")
        return out


def hydra_value(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def compose_config(overrides) -> DictConfig:
    """The composed config for ``overrides`` (cached: planning composes the same ones often;
    callers only read it).
    """
    return _compose(tuple(overrides))


@lru_cache(maxsize=256)
def _compose(overrides: tuple) -> DictConfig:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=list(overrides))


def supports_resume() -> bool:
    """Whether the app's config has the ``resume`` key (rerun only missing / failed jobs)."""
    return "resume" in compose_config([])


def available_options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def _has_profile_group() -> bool:
    return (CONF_DIR / "profile" / "reduced.yaml").exists()


def profile_overrides(preset: str, profile: str) -> dict:
    """Scale overrides of a profile for one preset (see the module docstring)."""
    if profile == "paper":
        return {}
    if profile != "reduced":
        raise ValueError(f"--profile: expected paper or reduced, got {profile!r}")
    if _has_profile_group():
        defaults = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "config.yaml")).get(
            "defaults", []
        )
        in_defaults = any(isinstance(d, dict) and "profile" in d for d in defaults)
        return {("profile" if in_defaults else "+profile"): "reduced"}
    scenario = compose_config([f"experiment={preset}"]).scenario
    out = {"scenario.dt": REDUCED_DT}
    if scenario.get("horizon_steps") is not None:
        steps = int(scenario.horizon_steps)
        if steps % REDUCED_FACTOR:
            raise ValueError(
                f"experiment={preset}: scenario.horizon_steps = {steps} is not a "
                f"multiple of {REDUCED_FACTOR}; the reduced profile needs one"
            )
        out["scenario.horizon_steps"] = steps // REDUCED_FACTOR
    return out


def profile_list(preset: str, profile: str) -> list[str]:
    """:func:`profile_overrides` as Hydra override strings."""
    return [f"{k}={hydra_value(v)}" for k, v in profile_overrides(preset, profile).items()]


def retarget(preset: str, group: str, option: str) -> dict:
    """Overrides that switch ``group`` of a preset to ``option``.

    Keys the preset sets in the group that the option's own YAML lacks are deleted, so the option
    is built from its YAML plus the preset's values for the keys both share (e.g. the control and
    goal weights of a cost).
    """
    if option not in available_options(group):
        raise ValueError(f"{group}={option}: no conf/{group}/{option}.yaml")
    merged = compose_config([f"experiment={preset}", f"{group}={option}"])[group]
    own = OmegaConf.load(CONF_DIR / group / f"{option}.yaml")
    out = {f"{group}": option}
    for key in merged:
        if key not in own:
            out[f"~{group}.{key}"] = None
    if group == "cost":
        for key, source in RULE_EQUAL.items():
            if key in own:
                out[f"cost.{key}"] = rule_weight(preset, source)
    return out


#: cost keys that the weight rule (studies/paper/weights.py) sets equal to another: an option
#: switched in by :func:`retarget` takes the preset's value of the source key, so information
#: gain runs at ``w_info = w_trace`` of its scenario, not at the YAML's single-robot value
RULE_EQUAL = {"w_info": "w_trace"}


def rule_weight(preset: str, key: str) -> float:
    """The preset's cost ``key`` under the weight rule: its own value, or, for a preset that
    sets it to 0 (the paper's w = 0 runs), the value of the traced preset of the same scenario.
    """
    value = float(compose_config([f"experiment={preset}"]).cost[key])
    if value > 0:
        return value
    scenario = compose_config([f"experiment={preset}"]).scenario.name
    for other in sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml")):
        cfg = compose_config([f"experiment={other}"])
        if cfg.scenario.name == scenario and float(cfg.cost.get(key, 0.0)) > 0:
            return float(cfg.cost[key])
    raise ValueError(f"experiment={preset}: no preset of its scenario sets cost.{key} > 0")


def budget_overrides(preset: str, option: str, budget: int) -> dict:
    """A rollout budget for ``optimizer=option``: the top-level ``budget.max_rollouts`` when this
    checkout has it, and the optimizer's own ``max_rollouts`` (both the same number, so either
    precedence rule gives it); the optimizer's iteration cap is lifted so the rollouts bind.
    """
    cfg = compose_config([f"experiment={preset}", f"optimizer={option}"])
    out = {}
    if "budget" in cfg and cfg.budget is not None:
        out["budget.max_rollouts"] = budget
    if "max_rollouts" in cfg.optimizer or "budget" not in cfg:
        out["optimizer.max_rollouts"] = budget
    if "max_iterations" in cfg.optimizer:
        out["optimizer.max_iterations"] = None
    return out


def plan_sweeps(
    name: str,
    profile: str = "paper",
    seeds=range(10),
    budget: int | None = None,
    optimizers=COMPARED_OPTIMIZERS,
    reference_optimizers=REFERENCE_OPTIMIZERS,
    extra: dict | None = None,
    presets=None,
    tuned: dict | None = None,
) -> list[Sweep]:
    """The sweeps of one experiment. ``extra``: overrides applied to every job, last;
    ``presets``: run only these of the experiment's presets (``None``: all); ``tuned``: the
    optimizer comparison also runs each compared option it names with those values (variant
    ``<option>_tuned``; :func:`read_tuned`).
    """
    if name not in EXPERIMENTS:
        raise ValueError(
            f"experiment: expected one of {', '.join(EXPERIMENTS)} or all, got {name!r}"
        )
    exp = EXPERIMENTS[name]
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("--seeds: expected at least 1 seed")
    extra = dict(extra or {})
    chosen_presets = exp.presets
    if presets is not None:
        unknown = [p for p in presets if p not in exp.presets]
        if unknown:
            raise ValueError(
                f"--presets: {', '.join(unknown)} not in experiment {name} "
                f"({', '.join(exp.presets)})"
            )
        chosen_presets = tuple(p for p in exp.presets if p in presets)
    sweeps = []

    def add(preset, variant="", group_overrides=None, budget_value=None, factor=None, notes=()):
        overrides = {
            "experiment": preset,
            **profile_overrides(preset, profile),
            **(group_overrides or {}),
            **extra,
        }
        sweeps.append(
            Sweep(name, preset, variant, overrides, seeds, budget_value, factor, list(notes))
        )

    if exp.kind == "figure":
        for preset in chosen_presets:
            add(preset)
            if exp.reference and preset == exp.treat:
                cfg = compose_config([f"experiment={preset}", *profile_list(preset, profile)])
                b = (
                    REFERENCE_FACTOR
                    * int(cfg.optimizer.population)
                    * int(cfg.optimizer.max_iterations)
                )
                group = {
                    **retarget(preset, "optimizer", "cem"),
                    **budget_overrides(preset, "cem", b),
                }
                add(preset, f"cem_x{REFERENCE_FACTOR}", group, b, REFERENCE_FACTOR)
    elif exp.kind == "costs":
        for preset in chosen_presets:
            for cost in ("terminal_trace", "information_gain"):
                add(preset, cost, retarget(preset, "cost", cost))
    else:
        budget = int(budget if budget is not None else DEFAULT_BUDGET[profile])
        if budget < 1:
            raise ValueError(f"--budget: expected >= 1 rollouts, got {budget}")
        have = set(available_options("optimizer"))
        for preset in chosen_presets:
            for factor, chosen in ((1, optimizers), (REFERENCE_FACTOR, reference_optimizers)):
                for option in chosen:
                    if option not in have:
                        continue
                    b = budget * factor
                    variant = option if factor == 1 else f"{option}_x{factor}"
                    add(
                        preset,
                        variant,
                        {
                            **retarget(preset, "optimizer", option),
                            **budget_overrides(preset, option, b),
                        },
                        b,
                        factor,
                    )
            for option, values in (tuned or {}).items():
                if option not in have or option not in optimizers:
                    continue
                add(
                    preset,
                    f"{option}_tuned",
                    {
                        **retarget(preset, "optimizer", option),
                        **budget_overrides(preset, option, budget),
                        **{f"optimizer.{k}": v for k, v in values.items()},
                    },
                    budget,
                    1,
                    ["tuned values: studies/tuning/run.py"],
                )
    return sweeps


def read_tuned(path: Path | str) -> dict:
    """``{option: {key: value}}`` from a ``tuned.yaml`` of ``studies/tuning/run.py``; an error
    naming ``--tuned`` when it is not that.
    """
    if not Path(path).is_file():
        raise ValueError(f"--tuned: no such file: {path}")
    data = OmegaConf.to_container(OmegaConf.load(path))
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ValueError(f"--tuned: expected a mapping of option -> {{key: value}}, got {path}")
    return data


def missing_optimizers(optimizers) -> list[str]:
    have = set(available_options("optimizer"))
    return [o for o in optimizers if o not in have]


def write_spec(sweep: Sweep, folder: Path, code: str | None = None) -> Path:
    """``folder/sweep.json``: the sweep's spec, plus ``code`` (the commit it ran on) if given."""
    path = Path(folder) / "sweep.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    spec = sweep.spec() if code is None else {**sweep.spec(), "code": code}
    path.write_text(json.dumps(spec, indent=1))
    return path
