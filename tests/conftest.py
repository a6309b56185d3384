"""Shared fixtures (every estimator option, ids = option names) and the session's kernel warm-up.

The options are ``conf/estimator/*.yaml`` plus the ``estimator/`` YAMLs of every plug-in folder
named by ``ACTIVESLAM_PLUGIN_DIRS`` (``tests/plugin_dirs.py``), so the estimator suites check a
user's estimator without edits.

The compiled rollout kernels (the EKFs' and the UKF's) are compiled, or loaded from numba's
on-disk cache, once, when the session starts, so that no single test carries the compilation
(tens of seconds on 2 cores with an empty cache, about a second from the cache).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from omegaconf import OmegaConf
from plugin_dirs import group_configs

from activeslam.experiments.registry import instantiate_option

ESTIMATORS = group_configs("estimator")

#: the slow tier, as data: whole modules, and tests (by function name) elsewhere. Full
#: pipelines, Monte Carlo studies, long horizons, the torch backend's equivalence runs and every
#: test that starts a subprocess; ``python -m pytest -q -m "not slow"`` leaves them out (the
#: quick loop), the README's test command runs them all. A new test of this kind is marked with
#: ``@pytest.mark.slow`` where it is written.
SLOW_MODULES = {
    "test_sweeps.py": "Hydra multiruns in subprocesses",
    "test_torch_backend.py": "the torch backend against the reference on every scenario",
    "test_torch_adam.py": "torch autograd planning runs",
    "test_behaviour.py": "full planning pipelines on the paper's scenarios",
    "test_claims.py": "the paper study's claims on real runs",
    "test_casadi_warnings.py": "a CasADi run in a subprocess",
    "test_casadi_opt.py": "IPOPT runs on the CasADi graph",
    "test_gradients.py": "CasADi and torch gradients against finite differences on a preset",
}
#: options whose parametrisations of the conformance suites are slow: the gradient methods build
#: a CasADi graph (or a torch rollout) per run; the quick tier checks the samplers
SLOW_OPTIONS = {"casadi", "scp", "torch_adam", "chain"}
SLOW_TESTS = {
    # subprocesses: the command line, the benchmarks, the paper study end to end
    "test_cli_from_another_directory_prints_summary_and_paths",
    "test_invalid_value_is_named_exits_nonzero_and_writes_no_success",
    "test_unknown_option_gets_hydras_error",
    "test_user_config_dir_plugin_cost",
    "test_readme_plugin_optimizer_runs_from_its_config_dir",
    "test_single_run_failure_of_any_kind_is_one_line_and_a_row",
    "test_two_single_runs_in_the_same_second_get_two_folders",
    "test_quick_benchmark_runs",
    "test_quick_app_benchmark_runs",
    "test_end_to_end_tiny_fig8_10",
    # whole runs and long horizons
    "test_run_writes_row_trajectory_and_figures",
    "test_same_config_and_seed_give_the_same_row",
    "test_covariance_symmetric_psd_over_long_horizon",
    "test_structured_path_equals_dense_path_over_long_horizon",
    "test_parallel_path_matches_reference",
    "test_obstacle_constraints_give_a_feasible_plan",
    "test_samplers_beat_random_at_equal_budget",
    "test_protocol_only_cost_runs_end_to_end",
    # Monte Carlo consistency and the torch rollout (200 runs; torch on every estimator)
    "test_nees_consistent",
    "test_nis_consistent",
    "test_consistency_checks_reject_an_overconfident_filter",
    "test_torch_rollout_matches_reference_or_is_refused",
    # the kernel against the reference on every scenario and filter case (the quick tier keeps
    # the conformance suite's comparison on each estimator: test_compiled_rollout_matches...)
    "test_kernel_matches_reference_on_every_scenario",
    "test_kernel_matches_reference_on_filter_scenarios",
    # the heavier conformance checks (the quick tier keeps the shipped optimizer checks on every
    # option)
    "test_batch_equals_separate_runs",
    "test_update_is_sequential_in_pairs_order",
    "test_converges_on_bounded_rosenbrock",
    "test_survives_nan_and_infinite_costs",
    "test_joseph_ukf_equals_ukf_and_stays_symmetric_psd",
    # whole-config compositions and seeded restarts of the gradient methods
    "test_sweep_plans_from_conf",
    "test_information_gain_runs_at_the_weight_rule_of_every_preset",
    "test_two_concurrent_single_runs_write_two_rows",
    "test_preset_weights_follow_the_rule",
    "test_reduced_profile_composes_to_the_reduced_scale",
    "test_restarts_are_seeded_and_never_worse",
    "test_gradient_planners_refuse_an_estimator_without_a_symbolic_model",
    "test_seeded_restarts_are_reproducible_and_drawn_from_the_initial_distribution",
    "test_compiled_rollout_matches_reference",
    "test_the_tutorial_plugins_pass_their_checks",  # includes a floor check
    "test_report_from_a_sweep_table_with_gaps",  # a sweep's job folders, written and read
    # report.html: a whole report built and read back, and opened in a headless browser (the
    # quick tier keeps the converter's own test)
    "test_the_html_page_is_self_contained_and_has_every_table_and_figure",
    "test_the_report_says_what_it_left_out_and_which_reference_it_used",
    "test_the_html_page_in_a_headless_browser",
    "test_loader_reads_job_folders_and_marks_the_missing_job",
    # symbolic compilations against numpy on every case, and the physics at every dt (the quick
    # tier keeps one comparison each: test_symbolic's and test_physics's other tests)
    "test_clearance_constraints_match_the_numpy_trajectory",
    "test_same_plan_in_seconds_gives_the_same_physics_at_every_dt",
    # the shipped estimator and cost checks on every option, and the symbolic-against-numeric
    # check of every cost (the quick tier keeps the conformance suites' lighter checks on each,
    # and the shipped checks' own negative tests)
    "test_every_estimator_passes_check_estimator",
    "test_every_cost_passes_check_cost",
    "test_symbolic_form_agrees_with_numeric_or_is_refused",
}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark the tests of :data:`SLOW_MODULES`, :data:`SLOW_TESTS` and the conformance
    parametrisations of :data:`SLOW_OPTIONS` ``slow``.
    """
    for item in items:
        name = getattr(item, "originalname", item.name)
        params = getattr(getattr(item, "callspec", None), "params", {})
        option = params.get("option")
        if (
            item.path.name in SLOW_MODULES
            or name in SLOW_TESTS
            or (isinstance(option, str) and option in SLOW_OPTIONS)
        ):
            item.add_marker(pytest.mark.slow)


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile (or load) the numba kernels (the EKFs' and the UKF's) once, before the first test
    runs.
    """
    from filter_scenarios import single_robot_mc

    from activeslam.estimators.ekf import EKF
    from activeslam.estimators.ukf import UKF
    from activeslam.rollout.simulate import simulate

    start = time.perf_counter()
    case = single_robot_mc(K=2, steps=8, seed=0)
    controls = np.ascontiguousarray(np.swapaxes(case.controls, 0, 1))
    for est, rng in ((EKF(), None), (EKF(), np.random.default_rng(0)), (UKF(), None)):
        simulate(
            case.system,
            est,
            case.prior.mean[0],
            case.prior.cov[0],
            controls,
            rng,
            record=rng is not None,
            backend="numba",
        )
    elapsed = time.perf_counter() - start
    if elapsed > 5:
        print(f"\ncompiled the rollout kernels in {elapsed:.0f} s (cached for later sessions)")


@pytest.fixture(params=list(ESTIMATORS), ids=str)
def estimator_option(request) -> str:
    """The name of one estimator option (a YAML stem, ``<folder>/<stem>`` for a plug-in)."""
    return request.param


@pytest.fixture
def estimator(estimator_option):
    """A fresh instance of the estimator option, built from its YAML with Hydra."""
    return instantiate_option("estimator", OmegaConf.load(ESTIMATORS[estimator_option]))
