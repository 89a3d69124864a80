# An out-of-tree earmag plugin: the whole project a partner starts from.
#
#   cmake -S . -B build -G Ninja -DCMAKE_PREFIX_PATH=<earmag prefix>
#   cmake --build build && ctest --test-dir build
#   <earmag prefix>/bin/earmag plugins --dir build/plugins        # what a host will see
#   <earmag prefix>/bin/earmag run --config build/host.yaml        # a host with it and the pipeline
#
# Only find_package(earmag): nothing from the earmag source tree is needed.
cmake_minimum_required(VERSION 3.25)
project(earmag_plugin_template VERSION 1.0.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(earmag 2 REQUIRED)

# The stage's logic, a plain library the unit test can also reach directly.
add_library(heading_smoother_core STATIC src/heading_smoother.cpp)
target_include_directories(heading_smoother_core PUBLIC src)
# earmag::domain: the ids and angle rules every in-tree stage uses.
target_link_libraries(heading_smoother_core PUBLIC earmag::sdk earmag::domain)
set_target_properties(heading_smoother_core PROPERTIES POSITION_INDEPENDENT_CODE ON
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_compile_options(heading_smoother_core PRIVATE -Wall -Wextra -Werror)

# libearmag_heading_smoother.so, built the way the host requires (hidden symbols,
# --no-undefined), into build/plugins; `cmake --install` puts it in
# <prefix>/lib/earmag/plugins, where an installed host finds it by name.
earmag_add_plugin(NAME heading_smoother SOURCES src/heading_smoother_plugin.cpp
  LIBS heading_smoother_core OUTPUT_DIR "${CMAKE_BINARY_DIR}/plugins")
target_compile_options(earmag_heading_smoother PRIVATE -Wall -Wextra -Werror)

# A host config that runs the stage behind the installed calibration pipeline.
set(EARMAG_PROFILE_FILE "${earmag_PROFILES_DIR}/udp_loopback.xml")
set(TEMPLATE_PLUGIN_DIR "${CMAKE_BINARY_DIR}/plugins")
configure_file(config/host.yaml.in "${CMAKE_BINARY_DIR}/host.yaml" @ONLY)

# The unit test: the built plugin driven through the SDK's stage harness.
include(CTest)
if(BUILD_TESTING)
  find_package(GTest REQUIRED)
  add_executable(heading_smoother_test test/heading_smoother_test.cpp)
  target_link_libraries(heading_smoother_test PRIVATE earmag::sdk GTest::gtest GTest::gtest_main
    ${CMAKE_DL_LIBS})
  target_compile_definitions(heading_smoother_test PRIVATE
    PLUGIN_FILE="$<TARGET_FILE:earmag_heading_smoother>")
  add_dependencies(heading_smoother_test earmag_heading_smoother)
  add_test(NAME heading_smoother_test COMMAND heading_smoother_test)
endif()
