# Heading error statistics against ground truth (evaluation protocol).
add_library(earmag_eval STATIC heading_errors.cpp)
target_include_directories(earmag_eval PUBLIC ${PROJECT_SOURCE_DIR}/core)
target_link_libraries(earmag_eval PRIVATE earmag_warnings)
if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME heading_errors_test SOURCES heading_errors_test.cpp LIBS earmag_eval LABELS unit)
endif()
