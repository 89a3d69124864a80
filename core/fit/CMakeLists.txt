# fit_common: what the calibration fitters share — reference checks and
# geometry, the paper's eq. (2) as linear least squares, per-device
# publication bookkeeping with persisted state (the Earth's field is the
# domain library's, earmag/domain/expected_field.h).
add_library(earmag_fit_common STATIC
  fit_reference.cpp
  linear_heading_fit.cpp
  calibration_book.cpp
  one_reference.cpp)
target_include_directories(earmag_fit_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_fit_common
  PUBLIC earmag_domain earmag_domain_msgs earmag_util_headers earmag_sdk_headers earmag_msgs earmag_wmm Eigen3::Eigen
         nlohmann_json::nlohmann_json earmag_state_files
  PRIVATE earmag_warnings)
set_target_properties(earmag_fit_common PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME fit_common_test SOURCES fit_common_test.cpp
    LIBS earmag_fit_common LABELS unit)
endif()
