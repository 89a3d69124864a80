# interference_fit: each earbud's radio/audio interference (paper §III-B),
# learnt at audio on/off edges with the gyro removing the head's rotation ->
# calibration/interference per device (the heading stage subtracts it).
add_library(earmag_interference_fit_core STATIC interference_fit_stage.cpp interference_state_file.cpp)
target_include_directories(earmag_interference_fit_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_interference_fit_core PUBLIC earmag_sdk_headers earmag_msgs earmag_util_headers
  earmag_domain earmag_domain_msgs earmag_state_files
  nlohmann_json::nlohmann_json PRIVATE earmag_warnings)
set_target_properties(earmag_interference_fit_core PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)

earmag_add_plugin(NAME interference_fit SOURCES interference_fit_plugin.cpp LIBS earmag_interference_fit_core)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME interference_fit_test SOURCES interference_fit_test.cpp
    LIBS earmag_interference_fit_core earmag_sim LABELS unit)
endif()
