# fixed_heading_fit: one phone reference + the WMM field -> offsets
# (ArduPilot's fixed-yaw calibration), confirmed by a second reference.
add_library(earmag_fixed_heading_fit_core STATIC fixed_heading_stage.cpp)
target_include_directories(earmag_fixed_heading_fit_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_fixed_heading_fit_core PUBLIC earmag_fit_common PRIVATE earmag_warnings)
set_target_properties(earmag_fixed_heading_fit_core PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)

earmag_add_plugin(NAME fixed_heading_fit SOURCES fixed_heading_plugin.cpp
  LIBS earmag_fixed_heading_fit_core)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME fixed_heading_test SOURCES fixed_heading_test.cpp
    LIBS earmag_fixed_heading_fit_core LABELS unit)
endif()
