# libFuzzer targets for every parser of outside input (issue 15, item 5).
# Built only in a clang build with -DEARMAG_FUZZ=ON, which compiles the whole
# tree with ASan, UBSan and fuzzer coverage; scripts/fuzz.sh configures it,
# builds these targets and runs each for a bounded time on its committed seed
# corpus (tests/fuzz/corpus/<target>/) and regression inputs
# (tests/fuzz/regressions/<target>/). CI runs scripts/fuzz.sh.
function(earmag_fuzz_target name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/fuzz")
  set_property(GLOBAL APPEND PROPERTY EARMAG_FUZZ_TARGETS ${name})
endfunction()

earmag_fuzz_target(fuzz_host_config earmag_config)
earmag_fuzz_target(fuzz_scenario_yaml earmag_sim)
earmag_fuzz_target(fuzz_mcap_reader earmag_mcap)
earmag_fuzz_target(fuzz_cdr earmag_msgs_catalog)
earmag_fuzz_target(fuzz_cof earmag_wmm)
earmag_fuzz_target(fuzz_broad_csv earmag_broad)

get_property(targets GLOBAL PROPERTY EARMAG_FUZZ_TARGETS)
add_custom_target(earmag_fuzz_targets DEPENDS ${targets})
