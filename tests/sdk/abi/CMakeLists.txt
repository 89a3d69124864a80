# Builds abi_probe_plugin.cpp against another commit's SDK and message types
# (PREV_SRC: that commit's core/sdk and idl), the way earmag_add_plugin builds a
# plugin, without anything of this tree. Used by tests/sdk/sdk_abi_test.sh.
cmake_minimum_required(VERSION 3.25)
project(earmag_abi_probe CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT PREV_SRC)
  message(FATAL_ERROR "pass -DPREV_SRC=<a commit's tree with core/sdk and idl>")
endif()
find_package(fastcdr REQUIRED)
find_package(fastrtps REQUIRED)  # header-only fixed_string of the generated types
find_program(FASTDDSGEN fastddsgen REQUIRED)

file(GLOB idl_files "${PREV_SRC}/idl/*.idl")
set(gen "${CMAKE_BINARY_DIR}/gen/earmag/msg")
set(type_sources "")
foreach(f IN LISTS idl_files)
  get_filename_component(n "${f}" NAME_WE)
  list(APPEND type_sources "${gen}/${n}.cxx")
endforeach()
add_custom_command(OUTPUT ${type_sources}
  COMMAND ${CMAKE_COMMAND} -E make_directory "${gen}"
  COMMAND ${FASTDDSGEN} -replace -d "${gen}" -I "${PREV_SRC}/idl" ${idl_files}
  DEPENDS ${idl_files} WORKING_DIRECTORY "${PREV_SRC}/idl" VERBATIM)

add_library(earmag_abi_probe MODULE abi_probe_plugin.cpp "${PREV_SRC}/core/sdk/src/plugin_sdk.cpp" ${type_sources})
# Both layouts of the generated headers: <earmag/msg/x.h> (1.0.0 on) and <x.h> (before).
target_include_directories(earmag_abi_probe PRIVATE "${PREV_SRC}/core/sdk/include" "${CMAKE_BINARY_DIR}/gen" "${gen}")
target_link_libraries(earmag_abi_probe PRIVATE fastcdr)
target_include_directories(earmag_abi_probe SYSTEM PRIVATE $<TARGET_PROPERTY:fastrtps,INTERFACE_INCLUDE_DIRECTORIES>)
set_target_properties(earmag_abi_probe PROPERTIES PREFIX "lib" OUTPUT_NAME "earmag_abi_probe"
  LIBRARY_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/plugins" CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_link_options(earmag_abi_probe PRIVATE -Wl,--no-undefined -Wl,--exclude-libs,ALL)
