# earmag_domain: the code stages share (Eigen and the WMM, no I/O): ids, units
# and angles, heading and field math, the expected field, the orientation
# filter, the interference model.
# Static and position independent, hidden symbols: plugins link it into their .so.
add_library(earmag_domain STATIC src/ids.cpp src/units.cpp src/heading_math.cpp
  src/yaw_consistency.cpp src/sample_checks.cpp src/expected_field.cpp src/orientation_filter.cpp src/interference_edge_fit.cpp)
target_include_directories(earmag_domain PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(earmag_domain PUBLIC Eigen3::Eigen earmag_wmm earmag_util_headers
  PRIVATE $<BUILD_INTERFACE:earmag_warnings>)
target_compile_features(earmag_domain PUBLIC cxx_std_17)
set_target_properties(earmag_domain PROPERTIES POSITION_INDEPENDENT_CODE ON
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON EXPORT_NAME domain)
add_library(earmag::domain ALIAS earmag_domain)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME heading_math_test SOURCES src/heading_math_test.cpp src/ids_test.cpp
    LIBS earmag_domain LABELS unit)
  earmag_add_gtest(NAME orientation_filter_test SOURCES src/orientation_filter_test.cpp
    LIBS earmag_domain LABELS unit)
  # Its cost per sample, beside the compass stage's: plugins/heading/heading_bench.cpp.
endif()

if(EARMAG_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  # What one audio edge's interference fit costs (interference_fit runs one per edge per bud).
  add_executable(interference_edge_fit_bench src/interference_edge_fit_bench.cpp)
  target_link_libraries(interference_edge_fit_bench PRIVATE earmag_domain benchmark::benchmark earmag_warnings)
endif()

# earmag_domain_msgs: what published messages mean to the domain code (needs the message types).
add_library(earmag_domain_msgs STATIC msgs/src/calibration_message.cpp msgs/src/interference_message.cpp
  msgs/src/phone_window.cpp)
target_include_directories(earmag_domain_msgs PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/msgs/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(earmag_domain_msgs PUBLIC earmag_domain earmag_msgs earmag_sdk_headers PRIVATE
  $<BUILD_INTERFACE:earmag_warnings>)
set_target_properties(earmag_domain_msgs PROPERTIES POSITION_INDEPENDENT_CODE ON
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON EXPORT_NAME domain_msgs)
add_library(earmag::domain_msgs ALIAS earmag_domain_msgs)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME phone_window_test SOURCES msgs/src/phone_window_test.cpp
    LIBS earmag_domain_msgs LABELS unit)
endif()

# Part of the installed SDK (cmake/EarmagInstall.cmake exports the targets).
install(DIRECTORY include/earmag msgs/include/earmag DESTINATION include COMPONENT dev)
