cmake_minimum_required(VERSION 3.25)
project(earmag VERSION 2.0.0 LANGUAGES C CXX)

# earmag: automatic, user-transparent earbud magnetometer calibration over DDS.
# Layout and decisions: docs/architecture.md. Dependencies come from Debian 12
# packages only (scripts/install-deps.sh); nothing is fetched at build time.

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

option(EARMAG_BUILD_TESTS "Build the test suite" ON)
option(EARMAG_BUILD_BENCHMARKS "Build the benchmarks" ON)
option(EARMAG_WERROR "Treat warnings as errors" OFF)
# The libFuzzer build (scripts/fuzz.sh): clang, every target with ASan, UBSan
# and fuzzer coverage, tests/fuzz's targets added.
option(EARMAG_FUZZ "Build the libFuzzer targets (clang only)" OFF)
if(EARMAG_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "EARMAG_FUZZ needs clang (CXX=clang++): libFuzzer is clang's")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Where plugins are installed and looked up by default (relative to the binary).
set(EARMAG_PLUGIN_DIR "${CMAKE_BINARY_DIR}/plugins" CACHE PATH "Build-tree plugin directory")
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/bin")

find_package(fastcdr REQUIRED)
find_package(fastrtps REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(OpenSSL 3 REQUIRED)

include(cmake/EarmagWarnings.cmake)
include(cmake/EarmagPlugin.cmake)
include(cmake/EarmagTesting.cmake)

if(EARMAG_BUILD_TESTS)
  enable_testing()
endif()

add_subdirectory(idl)
add_subdirectory(core)
add_subdirectory(plugins)
include(cmake/EarmagInstall.cmake)
include(cmake/EarmagPackage.cmake)

if(EARMAG_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(EARMAG_FUZZ)
  add_subdirectory(tests/fuzz "${CMAKE_BINARY_DIR}/fuzz-targets")
endif()
