# drift_monitor: is each earbud's calibration still right? Gyro vs magnetometer
# between unlocks, phone vs earbud at them -> calibration/health per device.
# earmag_drift_core also carries the gyro-agreement tracker (yaw_consistency)
# that lr_fusion uses.
add_library(earmag_drift_core STATIC drift_monitor.cpp)
target_include_directories(earmag_drift_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_drift_core PUBLIC earmag_sdk_headers earmag_msgs earmag_util_headers earmag_domain
  earmag_domain_msgs PRIVATE earmag_warnings)
set_target_properties(earmag_drift_core PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)

earmag_add_plugin(NAME drift_monitor SOURCES drift_monitor_plugin.cpp LIBS earmag_drift_core)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME drift_monitor_test SOURCES drift_monitor_test.cpp
    LIBS earmag_drift_core earmag_test_support LABELS unit)
  earmag_add_gtest(NAME drift_monitor_plugin_test SOURCES drift_monitor_plugin_test.cpp
    LIBS earmag::sdk earmag_test_support ${CMAKE_DL_LIBS} LABELS unit)
  add_dependencies(drift_monitor_plugin_test earmag_drift_monitor)
endif()
