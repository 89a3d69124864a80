# Plugins for the host's tests, some deliberately broken. They go to their own
# directory so `earmag plugins` on the real plugin path never lists them.
set(EARMAG_TEST_PLUGIN_DIR "${CMAKE_BINARY_DIR}/test-plugins" CACHE INTERNAL "")

earmag_add_plugin(NAME probe SOURCES probe.cpp OUTPUT_DIR "${EARMAG_TEST_PLUGIN_DIR}" NO_INSTALL)
earmag_add_plugin(NAME throwing_configure SOURCES throwing_configure.cpp OUTPUT_DIR "${EARMAG_TEST_PLUGIN_DIR}" NO_INSTALL)

# Hand-written against the C ABI, without the SDK.
function(earmag_add_c_test_plugin name)
  add_library(earmag_${name} MODULE ${name}.c)
  target_include_directories(earmag_${name} PRIVATE ${PROJECT_SOURCE_DIR}/core/sdk/include)
  set_target_properties(earmag_${name} PROPERTIES PREFIX "lib" OUTPUT_NAME "earmag_${name}"
    LIBRARY_OUTPUT_DIRECTORY "${EARMAG_TEST_PLUGIN_DIR}" C_VISIBILITY_PRESET hidden C_STANDARD 11)
  target_compile_options(earmag_${name} PRIVATE -Wall -Wextra)
endfunction()
earmag_add_c_test_plugin(abi_wrong_version)
earmag_add_c_test_plugin(abi_refuses)
earmag_add_c_test_plugin(abi_older)
earmag_add_c_test_plugin(missing_symbols)
earmag_add_c_test_plugin(not_a_plugin)
earmag_add_c_test_plugin(bad_declarations)
earmag_add_c_test_plugin(unresolved_symbol)  # linked without --no-undefined on purpose

add_custom_target(earmag_test_plugins DEPENDS earmag_probe earmag_throwing_configure
  earmag_abi_wrong_version earmag_abi_refuses earmag_abi_older earmag_bad_declarations earmag_missing_symbols earmag_not_a_plugin
  earmag_unresolved_symbol)
