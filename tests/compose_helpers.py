"""Compose the app's config in tests (no ``@hydra.main``), with reduced budgets."""

from __future__ import annotations

from hydra import compose, initialize_config_dir

from activeslam.experiments.registry import CONF_DIR

#: reduced scale: the scenario's own horizon in seconds (so the same geometry), steps of 0.25 s
#: (horizon_steps derived, e.g. 200 for single_robot), small budgets
FAST = [
    "scenario.dt=0.25",
    "optimizer.population=16",
    "optimizer.max_iterations=3",
    "evaluation.runs=4",
    "output.sampled_trajectories=5",
]


def compose_cfg(overrides=(), fast: bool = True):
    """The composed config (``fast`` prepends :data:`FAST`)."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=(FAST if fast else []) + list(overrides))
