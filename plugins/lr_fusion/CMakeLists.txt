# lr_fusion: left and right headings + calibration health (+ raw IMU for the
# gyro-agreement check) -> one fused heading per user.
add_library(earmag_lr_fusion_core STATIC lr_fusion.cpp)
target_include_directories(earmag_lr_fusion_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# earmag_drift_core: the gyro-agreement tracker and, through it, the heading math.
target_link_libraries(earmag_lr_fusion_core PUBLIC earmag_sdk_headers earmag_msgs earmag_util_headers earmag_domain
  PRIVATE earmag_warnings)
set_target_properties(earmag_lr_fusion_core PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)

earmag_add_plugin(NAME lr_fusion SOURCES lr_fusion_plugin.cpp LIBS earmag_lr_fusion_core)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME lr_fusion_test SOURCES lr_fusion_test.cpp
    LIBS earmag_lr_fusion_core earmag_test_support LABELS unit)
  earmag_add_gtest(NAME lr_fusion_plugin_test SOURCES lr_fusion_plugin_test.cpp
    LIBS earmag::sdk earmag_test_support ${CMAKE_DL_LIBS} LABELS unit)
  add_dependencies(lr_fusion_plugin_test earmag_lr_fusion)
endif()
