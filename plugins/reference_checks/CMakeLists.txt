# reference_checks: alignment candidates + raw earbud data -> calibration
# references, accepted or rejected with the reason (paper §IV-C data checks).
add_library(earmag_reference_checks_core STATIC earbud_window.cpp window_gravity.cpp reference_checks_stage.cpp)
target_include_directories(earmag_reference_checks_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_reference_checks_core PUBLIC earmag_sdk_headers earmag_msgs earmag_wmm earmag_util_headers earmag_domain earmag_domain_msgs Eigen3::Eigen
  PRIVATE earmag_warnings)
set_target_properties(earmag_reference_checks_core PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)

earmag_add_plugin(NAME reference_checks SOURCES reference_checks_plugin.cpp
  LIBS earmag_reference_checks_core)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME reference_checks_test SOURCES reference_checks_stage_test.cpp window_gravity_test.cpp
    LIBS earmag_reference_checks_core LABELS unit)
  # Both detectors and the checks on simulated sessions, against the simulator's answer key.
endif()
