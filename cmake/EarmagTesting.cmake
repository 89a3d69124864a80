# earmag_add_gtest(NAME <name> SOURCES <files...> [LIBS <targets...>] [LABELS <labels...>]
#                  [WRAPPER <command...>])
# Builds one GoogleTest binary and registers it with CTest under its own name.
# Every test gets a distinct DDS domain id (EARMAG_TEST_DOMAIN) so tests that run
# in parallel never discover each other.
set_property(GLOBAL PROPERTY EARMAG_NEXT_TEST_DOMAIN 10)
# The next free test domain, into var.
function(earmag_take_test_domain var)
  get_property(domain GLOBAL PROPERTY EARMAG_NEXT_TEST_DOMAIN)
  math(EXPR next "${domain} + 1")
  set_property(GLOBAL PROPERTY EARMAG_NEXT_TEST_DOMAIN ${next})
  set(${var} ${domain} PARENT_SCOPE)
endfunction()

# A shell-script test that joins DDS: `bash SCRIPT ARGS... DOMAIN`, its own
# domain appended as the last argument.
function(earmag_add_dds_script_test)
  cmake_parse_arguments(T "" "NAME;SCRIPT;TIMEOUT" "ARGS;LABELS" ${ARGN})
  earmag_take_test_domain(domain)
  add_test(NAME ${T_NAME} COMMAND bash ${T_SCRIPT} ${T_ARGS} ${domain})
  set_tests_properties(${T_NAME} PROPERTIES TIMEOUT ${T_TIMEOUT} LABELS "${T_LABELS}")
endfunction()

function(earmag_add_gtest)
  cmake_parse_arguments(T "" "NAME;TIMEOUT" "SOURCES;LIBS;LABELS;WRAPPER" ${ARGN})
  find_package(GTest REQUIRED)
  add_executable(${T_NAME} ${T_SOURCES})
  earmag_take_test_domain(domain)
  target_compile_definitions(${T_NAME} PRIVATE
    EARMAG_TEST_DOMAIN=${domain}
    EARMAG_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    EARMAG_BINARY_DIR="${PROJECT_BINARY_DIR}"
    EARMAG_PLUGIN_BUILD_DIR="${EARMAG_PLUGIN_DIR}")
  target_link_libraries(${T_NAME} PRIVATE GTest::gtest GTest::gtest_main GTest::gmock
    earmag_warnings ${T_LIBS})
  # WRAPPER: what runs the binary (e.g. `unshare -rn` for a test that needs a network namespace of its own).
  add_test(NAME ${T_NAME} COMMAND ${T_WRAPPER} $<TARGET_FILE:${T_NAME}>)
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  set_tests_properties(${T_NAME} PROPERTIES TIMEOUT ${T_TIMEOUT} LABELS "${T_LABELS}")
endfunction()
