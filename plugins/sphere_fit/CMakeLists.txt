# sphere_fit: no phone — raw magnetometer samples -> sphere / ellipsoid fit
# (linear, then Levenberg-Marquardt with Ceres) with a coverage check.
if(NOT TARGET Ceres::ceres)
  find_package(Ceres 2.1 REQUIRED)
endif()

add_library(earmag_sphere_fit_core STATIC sphere_solver.cpp sphere_fit_stage.cpp)
target_include_directories(earmag_sphere_fit_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_sphere_fit_core PUBLIC earmag_fit_common
  PRIVATE Ceres::ceres earmag_warnings)
set_target_properties(earmag_sphere_fit_core PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)

earmag_add_plugin(NAME sphere_fit SOURCES sphere_fit_plugin.cpp LIBS earmag_sphere_fit_core)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME sphere_fit_test SOURCES sphere_fit_test.cpp
    LIBS earmag_sphere_fit_core LABELS unit)
endif()
