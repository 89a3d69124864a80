# Heading error statistics and `earmag eval` (evaluation protocol): a recording
# of pipeline outputs + ground truth -> accuracy metrics, table, JSON and plot.
add_library(earmag_eval STATIC
  heading_errors.cpp
  recording_data.cpp
  baselines.cpp
  recording_metrics.cpp
  eval_report.cpp
  eval_plot.cpp)
target_include_directories(earmag_eval PUBLIC ${PROJECT_SOURCE_DIR}/core)
# earmag_domain: the heading math, sample checks and filter the baselines share
# with the heading stage; earmag_msgs_catalog: the generated types and enum
# names; earmag_util: rsvg-convert. Never a plugin's code.
target_link_libraries(earmag_eval
  PUBLIC earmag_mcap earmag_msgs_catalog earmag_domain earmag_plot earmag_util
         nlohmann_json::nlohmann_json
  PRIVATE earmag_warnings)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME heading_errors_test SOURCES heading_errors_test.cpp LIBS earmag_eval LABELS unit)
  earmag_add_gtest(NAME eval_test
    SOURCES recording_metrics_test.cpp baselines_test.cpp eval_report_test.cpp
    LIBS earmag_eval earmag_recording
    LABELS unit)
endif()
