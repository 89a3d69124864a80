# drift_monitor: is each earbud's calibration still right? Gyro vs magnetometer
# between unlocks, phone vs earbud at them -> calibration/health per device.
# earmag_drift_core also carries the gyro-agreement tracker (yaw_consistency)
# that lr_fusion uses.
add_library(earmag_drift_core STATIC yaw_consistency.cpp drift_monitor.cpp)
target_include_directories(earmag_drift_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_drift_core PUBLIC earmag_heading_core PRIVATE earmag_warnings)
set_target_properties(earmag_drift_core PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)

earmag_add_plugin(NAME drift_monitor SOURCES drift_monitor_plugin.cpp LIBS earmag_drift_core)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME drift_monitor_test SOURCES drift_monitor_test.cpp
    LIBS earmag_drift_core LABELS unit)
  # The simulator's raw data through the heading stage and the monitor (~2 s).
  earmag_add_gtest(NAME drift_monitor_sim_test SOURCES drift_monitor_sim_test.cpp
    LIBS earmag_drift_core earmag_sim LABELS unit)
endif()
