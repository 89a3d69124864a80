# heading: raw magnetometer + IMU + calibration -> calibrated heading per device.
add_library(earmag_heading_core STATIC attitude.cpp heading_stage.cpp)
target_include_directories(earmag_heading_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_heading_core PUBLIC earmag_sdk_headers earmag_msgs earmag_util_headers earmag_domain earmag_domain_msgs
  Eigen3::Eigen PRIVATE earmag_warnings)
set_target_properties(earmag_heading_core PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)

# The slot's two plugins: the orientation filter, and the per-sample compass as its baseline.
earmag_add_plugin(NAME heading SOURCES heading_plugin.cpp LIBS earmag_heading_core)
earmag_add_plugin(NAME compass_heading SOURCES compass_heading_plugin.cpp LIBS earmag_heading_core)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME heading_stage_test SOURCES heading_stage_test.cpp
    LIBS earmag_heading_core LABELS unit)
  earmag_add_gtest(NAME heading_plugin_test SOURCES heading_plugin_test.cpp
    LIBS earmag::sdk earmag_test_support ${CMAKE_DL_LIBS} LABELS unit)
  add_dependencies(heading_plugin_test earmag_heading earmag_compass_heading)
endif()

if(EARMAG_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  # The orientation filter's cost per sample beside the compass stage's (Google Benchmark).
  add_executable(heading_bench heading_bench.cpp)
  target_link_libraries(heading_bench PRIVATE earmag_heading_core earmag_domain benchmark::benchmark
    earmag_warnings)
endif()
