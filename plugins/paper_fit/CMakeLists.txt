# paper_fit: the paper's exact calibration (eq. 2: x/y offsets, R = 1, level,
# linear least squares, sanity check) as the baseline fitter.
add_library(earmag_paper_fit_core STATIC paper_fit_stage.cpp)
target_include_directories(earmag_paper_fit_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_paper_fit_core PUBLIC earmag_fit_common PRIVATE earmag_warnings)
set_target_properties(earmag_paper_fit_core PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)

earmag_add_plugin(NAME paper_fit SOURCES paper_fit_plugin.cpp LIBS earmag_paper_fit_core)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME paper_fit_test SOURCES paper_fit_test.cpp
    LIBS earmag_paper_fit_core LABELS unit)
endif()
