"""Test-wide settings, and the list of slow tests that the fast tier leaves out.

The fast tier is ``python -m pytest -m "not slow"`` (docs/contributing.md, "Tests"); the README's
``python -m pytest`` (and CI) runs everything. A test is slow here when it takes seconds even with a warm numba
cache (a study at a few runs, Ray, a subprocess that imports and compiles, long training), or is the one test
that compiles a loop of its own (minutes with a cold cache); measured with ``--durations=0``. The list is kept here,
not as decorators in the files, so that it is one place to read and edit; a test may also carry
``@pytest.mark.slow`` itself.
"""

import os

import pytest

# numba's compile notice (amrls.utils.jit.COMPILE_NOTICE) goes to stderr whenever the cache is cold, which
# depends on what ran before; tests that check stderr line by line must not depend on it. The notice's own
# test (tests/test_progress.py) switches it on; subprocesses inherit the variable.
os.environ["AMRLS_QUIET"] = "1"

# Whole files (every test slow), then single tests (a function: all its parameter cases) by file.
SLOW_FILES = frozenset({
    "tests/test_altitude_experiments.py",
    "tests/test_cartpole_experiments.py",
    "tests/test_hybrid_experiments.py",
    "tests/test_league.py",
    "tests/test_mountain_car_experiments.py",
    "tests/test_pitch_experiments.py",
    "tests/test_pursuit_experiments.py",
    "tests/test_ray.py",
})
SLOW_TESTS: dict[str, frozenset[str]] = {
    "tests/test_agent.py": frozenset({
        "test_lambda_ensemble_learns_a_near_shortest_path",
    }),
    "tests/test_api.py": frozenset({
        "test_csv_log_and_amrls_plot",
    }),
    "tests/test_chunks.py": frozenset({
        "test_a_damaged_or_edited_chunk_is_recomputed_with_one_warning",
        "test_a_killed_local_run_resumes_computing_only_the_missing_chunks",
    }),
    "tests/test_cli.py": frozenset({
        "test_console_script",
    }),
    "tests/test_control.py": frozenset({
        "test_cartpole_episodes_get_longer_and_some_runs_balance_100k_steps",
        "test_mountain_car_learns_to_reach_the_goal_quickly",
    }),
    "tests/test_evolution_bench.py": frozenset({
        "test_altitude_garl_line_measures_long_episodes",
        "test_benchmark_policies_balance",
    }),
    "tests/test_evolution_cli.py": frozenset({
        "test_garl_settings_at_two_runs_reports_every_cell",
        "test_table_4_1_at_a_few_runs",
    }),
    "tests/test_evolution_evaluate.py": frozenset({
        "test_a_user_fitness_and_another_task",
    }),
    "tests/test_experiments.py": frozenset({
        "test_all_runs_each_study_once",
    }),
    "tests/test_hostile.py": frozenset({
        "test_a_corrupt_cache_entry_is_recompiled_with_one_warning",
        "test_a_read_only_numba_cache_dir_with_a_shipped_cache_is_read",
        "test_kill_9_during_saves_leaves_a_loadable_agent",
    }),
    "tests/test_jit.py": frozenset({
        "test_the_pure_python_kernels_make_the_compiled_records",
    }),
    "tests/test_pages.py": frozenset({
        "test_fuzzed_summaries_render_or_are_one_error_line",
    }),
    "tests/test_pitch.py": frozenset({
        "test_a_short_seeded_sarsa_lambda_run_brings_theta_within_1_degree",
    }),
    "tests/test_protocol.py": frozenset({
        "test_the_compiled_loop_learns_the_new_task",
    }),
    "tests/test_static_functions.py": frozenset({
        "test_a_second_process_loads_the_evaluator_from_the_cache",
    }),
    "tests/test_store.py": frozenset({
        "test_a_records_bomb_is_refused_from_its_header",
    }),
}


def _defines(module, name: str) -> bool:
    classes = [value for value in vars(module).values() if isinstance(value, type)]
    return hasattr(module, name) or any(hasattr(kind, name) for kind in classes)


def pytest_collection_modifyitems(config, items):
    """Mark the listed tests ``slow``. A listed test that its file does not define is an error (renamed or
    removed: the list must follow, or the fast tier silently grows)."""
    modules = {}
    for item in items:
        path = item.nodeid.split("::", 1)[0]
        name = getattr(item, "originalname", None) or item.name.split("[", 1)[0]
        if getattr(item, "module", None) is not None:
            modules[path] = item.module
        if path in SLOW_FILES or name in SLOW_TESTS.get(path, ()):
            item.add_marker(pytest.mark.slow)
    stale = [f"{path}::{name}" for path, names in SLOW_TESTS.items() if path in modules
             for name in sorted(names) if not _defines(modules[path], name)]
    if stale:
        raise pytest.UsageError(f"tests/conftest.py lists slow tests that do not exist: {', '.join(stale)}; "
                                "update SLOW_TESTS")
