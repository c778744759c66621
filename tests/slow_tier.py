"""Which tests are in the slow tier: `make test-fast` runs every test but these
(`pytest -m "not slow"`), `make test` (what CI runs) runs them all.

An entry is a test file, `file::test` (every parametrisation of it), or a pytest node id in
which `*` stands for any text (`file::test[*-numba]`: that test's numba parametrisations),
relative to the repository root; tests/conftest.py marks what an entry names `slow`. Entries
are the tests measured slowest (`pytest -n 2 --durations=60`; docs/architecture.md "## Tests"
lists them with their seconds); tests/test_slow_tier.py fails on an entry that names no test.
Put a new test here when it takes more than a few seconds; take it out when it gets fast.
"""

from __future__ import annotations

import re

SLOW: tuple[str, ...] = (
    # dense time: the differential run over 2500 formulas an interpolation (18 s and 34 s),
    # and the dense benchmark end to end against its peers (13 s)
    "tests/test_dense_properties.py::test_thousands_of_formulas",
    # the online dense monitor: 2000 formulas an interpolation, and 5000 one-sample pushes
    # re-evaluating the buffer each (~15 s for linear)
    "tests/test_dense_monitor.py::test_thousands_of_formulas",
    "tests/test_dense_monitor.py::test_the_buffer_is_bounded_by_the_windows_span",
    "tests/test_bench_dense_smoke.py",
    # dense time, constant: the numba loops' compile (about 6 s CPU, once a process) and 120
    # drawn formulas on both paths (9 s CPU for 60); 120 formulas against finite differences,
    # each a torch kernel and 42 numpy evaluations (19 s wall at load 7)
    "tests/test_dense_fast.py::test_numba_and_numpy_paths_give_the_same_bits",
    "tests/test_dense_torch.py::test_values_are_numpys_and_gradients_are_finite_differences",
    # numba: each drawn or listed formula compiles its own kernels (seconds each)
    "tests/test_numba_backend.py::test_fused_value_equals_numpy",
    "tests/test_numba_backend.py::test_tiled_signal_equals_numpy",
    "tests/test_numba_backend.py::test_any_formula_equals_numpy",
    "tests/test_numba_until_past.py::test_until_and_past_signals_equal_numpy",
    "tests/test_numba_until_past.py::test_tiled_until_equals_numpy",
    "tests/test_numba_past_tiled.py::test_unbounded_windows_carry_their_state_across_tiles",
    "tests/test_numba_fast_path.py::test_the_split_of_the_numba_time_runs",
    "tests/test_numba_fast_path.py::test_the_call_path_takes_every_array_form",
    "tests/test_numba_until_past.py::test_staged_loop_equals_numpy",
    "tests/test_numba_past_tiled.py::test_bounded_past_buffers_do_not_grow_with_the_trace",
    "tests/test_numba_past_tiled.py::test_finite_fill_shifts_forward_and_back",
    "tests/test_numba_past_tiled.py::test_unbounded_windows_both_ways_are_left_to_the_staged_loop",
    "tests/test_numba_backend.py::test_tiled_signal_keeps_small_tile_buffers_only",
    "tests/test_numba_until_past.py::test_until_kernel_equals_window_until",
    "tests/test_hostile_language.py::test_numba_backend_folds_the_same",
    # the deepest specs the checker accepts, through every backend with 150 frames spent
    # first (issue 30: 4 to 6 s each for `always`, `iff` and `min`, 20 s in all)
    "tests/test_hostile_limits.py::test_every_entry_point_runs_at_the_limit",
    # a child under a 1 GiB address-space limit per huge window (seven, ~1 s each)
    "tests/test_hostile_monitor.py::test_a_huge_window_is_refused_before_it_is_allocated",
    "tests/test_kernels.py::*-numba]",
    "tests/test_bench_numba_operators_smoke.py",
    # every input form or dtype through the compiled torch and numba paths
    "tests/test_input_forms.py::test_every_form_equals_the_reference[torch-*",
    "tests/test_input_forms.py::test_every_form_equals_the_reference[numba-*",
    "tests/test_input_forms.py::test_compiled_paths_take_every_form",
    "tests/test_kernel_properties.py::*[torch]",
    "tests/test_kernel_properties.py::*[numba]",
    # the numpy kernels against the naive reference over 150 drawn formulas: 77 s at load 4
    "tests/test_kernel_properties.py::test_backends_and_reference_agree[numpy]",
    "tests/test_kernels.py::test_every_shipped_spec_compiles_and_matches_reference[*-torch]",
    "tests/test_kernels.py::test_value_at_zero_rewrites_are_exact[*-torch]",
    "tests/test_torch_reverse.py::test_values_and_gradients_equal_autograd",
    "tests/test_torch_backward_saving.py::test_compiled_forward_saves_what_the_torch_forward_did",
    # hypothesis searches and long streams
    "tests/test_explain.py::test_without_ties_or_bools_the_chain_always_reaches_a_predicate",
    "tests/test_explain.py::test_finite_robustness_is_a_predicate_at_a_step",
    "tests/test_monitor.py::test_a_long_stream_keeps_the_state_bounded",
    # end-to-end runs: benchmarks, examples, trained models, killed and rerun processes
    "tests/test_bench_smoke.py::test_quick_benchmark_prints_every_library_and_stlc_agrees_with_the_peers",
    "tests/test_bench_revisions_smoke.py::test_cartpole_model_writes_the_2x64_checkpoint",
    "tests/test_examples.py::test_ppo_on_a_compiled_spec_runs",
    "tests/test_examples.py::test_trajectory_optimisation_through_the_torch_kernel_satisfies_the_spec",
    "tests/mbrl/test_cartpole_feasibility.py::test_milp_bound_refuses_the_known_infeasible_start",
    "tests/mbrl/test_outputs.py::test_collect_killed_mid_write_leaves_no_file_and_the_rerun_cleans_up",
    "tests/mbrl/test_outputs.py::test_a_kill_at_every_write_of_a_run",
    "tests/mbrl/test_outputs.py::test_run_refuses_a_marker_whose_predecessor_is_gone",
    # a killed `mbrl collect` child and its rerun (6 s at load 6); a child importing torch
    # and loading a checkpoint with a 128 MiB extra tensor (7 s at load 6)
    "tests/mbrl/test_hostile_outputs.py::test_a_killed_collect_without_hard_links_reruns",
    "tests/mbrl/test_hostile_memory.py::test_a_checkpoint_with_an_extra_tensor_never_reads_it",
    # collect, train and evaluate on a user's env whose step raises (10 s at load 6)
    "tests/mbrl/test_hostile_envs.py::test_an_env_that_raises_in_evaluate",
    "tests/mbrl/test_cli.py::test_evaluation_is_seeded",
    "tests/mbrl/test_own_task.py::test_stages_one_by_one_and_a_shipped_name_still_works",
    "tests/mbrl/test_extras.py::test_tasks_without_the_envs_extra",
    "tests/mbrl/test_extras.py::test_commands_without_the_mbrl_extra",
    "tests/mbrl/test_reproduce.py",
    "tests/mbrl/test_cli.py::test_run_writes_every_artefact",
    "tests/mbrl/test_cli.py::test_run_refuses_a_used_directory",
    "tests/mbrl/test_tasks_extra.py::test_numpy_parking_observation_equals_the_stock_one",
    "tests/mbrl/test_tasks_extra.py::test_tiny_run_through_the_cli[fetchreach]",
    "tests/mbrl/test_tasks_extra.py::test_tiny_run_through_the_cli[parking]",
    "tests/mbrl/test_outputs.py::test_run_resumes_after_a_kill_and_refuses_other_settings",
    "tests/mbrl/test_outputs.py::test_evaluate_killed_before_its_marker_reruns",
    "tests/mbrl/test_planner_quality.py::"
    "test_gradient_steps_run_through_the_action_map_and_stay_in_the_box",
    "tests/mbrl/test_own_task.py::test_mbrl_run_on_a_users_own_files",
    # 601 simulations of 33 s and the 11 AT requirements scored on them (11 s at load 5)
    "tests/mbrl/test_autotrans.py::test_every_arch_requirement_is_falsifiable_and_gear_range_is_not",
    # mbrl falsify: the AutoTrans runs (numba's compilation, 3001-row traces), the re-scoring
    # through a fresh `stlc eval` process, and the longer toy searches (2-5 s each at load 6)
    "tests/mbrl/test_falsify_autotrans.py",
    "tests/mbrl/test_falsify_bench.py",
    "tests/mbrl/test_falsify.py::test_every_counterexample_rescores_through_stlc_eval",
    "tests/mbrl/test_falsify.py::test_the_batch_and_the_step_loop_simulate_the_same_traces",
    "tests/mbrl/test_falsify.py::test_a_spec_that_holds_is_never_falsified[bounded]",
    "tests/mbrl/test_falsify.py::test_cmaes_goes_beyond_the_corners",
    # a tiny `mbrl run` (collect, train, evaluate) whose MPC is then the controller under test
    "tests/mbrl/test_falsify.py::test_the_learned_mpc_of_a_run_folder_as_the_fixed_controller",
    # mbrl mine on the transmission (numba's compilation and 3001-row traces: 7 s at load 5)
    "tests/mbrl/test_mine_system.py::test_on_the_transmission",
    # real editor clients that install from a registry: pre-commit's own environment for the
    # hooks (a virtualenv and pip install of stlc: 51 s at load, 14 s quiet), `npm ci` + tsc +
    # vsce for the VS Code package (41 s / 15 s), vscode-textmate and vscode-oniguruma from
    # npm (5 s / 1.4 s; skipped without the registry)
    "tests/test_editor_clients.py::test_precommit_runs_the_hooks_of_this_repository",
    "tests/test_editor_clients.py::test_npm_ci_check_and_package_give_a_bundled_vsix_with_a_license",
    "tests/test_editor_clients.py::test_textmate_scopes_under_oniguruma_match_the_lexer",
    # the documentation site: one strict mkdocs build (15-20 s wall at load 6-8), then headless
    # Chromium rendering three pages and a search (about 15 s)
    "tests/test_docs_site.py::test_the_site_builds_strict_with_every_page",
    "tests/test_docs_site.py::test_the_index_renders_in_a_browser",
    "tests/test_docs_site.py::test_an_api_page_renders_in_a_browser",
    "tests/test_docs_site.py::test_the_search_index_loads_and_answers_in_a_browser",
)


def _pattern(entry: str) -> re.Pattern[str]:
    glob = ".*".join(re.escape(part) for part in entry.split("*"))
    return re.compile(glob if "*" in entry else glob + r"(::.*|\[.*)?")


_PATTERNS = [_pattern(entry) for entry in SLOW]


def is_slow(nodeid: str) -> bool:
    """Whether the test with pytest node id `nodeid` is named by an entry of SLOW."""
    return any(pattern.fullmatch(nodeid) for pattern in _PATTERNS)
