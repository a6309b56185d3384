"""Compose the app's config in tests (no ``@hydra.main``), with reduced budgets."""

from __future__ import annotations

from hydra import compose, initialize_config_dir

from activeslam.app import CONF_DIR

#: a reduced single_robot: same geometry (V T = 15.5 m), coarser steps, small budgets
FAST = [
    "scenario.dt=0.25", "scenario.horizon_steps=200",
    "optimizer.population=16", "optimizer.max_iterations=3",
    "evaluation.runs=4", "output.sampled_trajectories=5",
]


def compose_cfg(overrides=(), fast: bool = True):
    """The composed config (``fast`` prepends :data:`FAST`)."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=(FAST if fast else []) + list(overrides))
