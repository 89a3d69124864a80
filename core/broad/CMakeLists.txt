# earmag_broad: BROAD dataset trial (CSV) -> earmag recording, by the
# evaluation protocol (shared/design/evaluation-protocol.md, docs/broad-import.md).
# One job per file: the strict CSV reader, the trial's facts, the unlock plan,
# the earbud / phone / truth streams, and the import with its summary.
add_library(earmag_broad STATIC
  trial_csv.cpp
  trial_stats.cpp
  import_options.cpp
  unlock_plan.cpp
  earbud_streams.cpp
  phone_streams.cpp
  truth_stream.cpp
  import.cpp
  filter_score.cpp)
# PROJECT_SOURCE_DIR/core: "broad/...", and the simulator's header-only
# conventions (sim/frames.h, sim/rng.h) that the phone mirrors.
target_include_directories(earmag_broad PUBLIC ${PROJECT_SOURCE_DIR}/core)
target_link_libraries(earmag_broad
  PUBLIC earmag_sdk_headers earmag_msgs earmag_recording earmag_domain Eigen3::Eigen
  PRIVATE earmag_regular_file earmag_warnings)
target_compile_features(earmag_broad PUBLIC cxx_std_17)

if(EARMAG_BUILD_TESTS)
  # Runs on tests/fixtures/broad (no /work/shared needed); the full-trial case
  # skips, saying so, when the shared trials are absent. data_checks_test runs
  # the pipeline's own detector and data checks on imported recordings.
  earmag_add_gtest(NAME broad_import_test
    SOURCES trial_csv_test.cpp frames_test.cpp import_options_test.cpp unlock_plan_test.cpp
            import_test.cpp data_checks_test.cpp full_trials_test.cpp broad_test_support.cpp
    LIBS earmag_broad earmag_mcap earmag_unlock_events_core earmag_reference_checks_core earmag_test_support
    LABELS unit)
  # earmag's orientation filter against the VQF anchor on the shared trials.
  earmag_add_gtest(NAME filter_score_test SOURCES filter_score_test.cpp broad_test_support.cpp
    LIBS earmag_broad earmag_mcap earmag_test_support LABELS unit)
endif()

# broad_filter_eval TRIAL.csv...: the filter over BROAD trials, one line per trial.
add_executable(broad_filter_eval tools/broad_filter_eval.cpp)
target_link_libraries(broad_filter_eval PRIVATE earmag_broad earmag_warnings)
