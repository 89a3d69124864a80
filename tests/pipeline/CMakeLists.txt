# Tests of stages together, in process (no DDS): what one stage feeds another.
# They live here because a plugin's folder holds only that plugin and its own
# unit tests (no plugin includes another plugin's headers: tests/sdk/plugin_boundaries.cmake).
if(EARMAG_BUILD_TESTS)
  # The simulator's raw data through the heading stage and the monitor (~2 s).
  earmag_add_gtest(NAME drift_monitor_sim_test SOURCES drift_monitor_sim_test.cpp
    LIBS earmag_drift_core earmag_heading_core earmag_sim LABELS unit)
  earmag_add_gtest(NAME reference_checks_sim_test SOURCES reference_checks_sim_test.cpp
    LIBS earmag_reference_checks_core earmag_unlock_events_core earmag_glance_events_core earmag_sim
    LABELS unit)
endif()
