# offset_fit: phone references -> robust, tilt-aware Ceres fit of the offsets
# (z, R and the bud's facing offset when observable) -> calibration.
if(NOT TARGET Ceres::ceres)
  find_package(Ceres 2.1 REQUIRED)
endif()

add_library(earmag_offset_fit_core STATIC offset_solver.cpp offset_fit_stage.cpp fit_judgement.cpp first_calibration.cpp
  calibration_checks.cpp)
target_include_directories(earmag_offset_fit_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_offset_fit_core PUBLIC earmag_fit_common
  PRIVATE Ceres::ceres earmag_warnings)
set_target_properties(earmag_offset_fit_core PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)

earmag_add_plugin(NAME offset_fit SOURCES offset_fit_plugin.cpp LIBS earmag_offset_fit_core)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME offset_solver_test SOURCES offset_solver_test.cpp
    LIBS earmag_offset_fit_core LABELS unit)
  earmag_add_gtest(NAME offset_fit_stage_test SOURCES offset_fit_stage_test.cpp
    LIBS earmag_offset_fit_core LABELS unit)
  # Through the built plugin, as a host runs it (the SDK's stage harness).
  earmag_add_gtest(NAME offset_fit_plugin_test SOURCES offset_fit_plugin_test.cpp
    LIBS earmag::sdk earmag_fit_common earmag_test_support ${CMAKE_DL_LIBS} LABELS unit)
  add_dependencies(offset_fit_plugin_test earmag_offset_fit)
endif()
