# unlock_events: phone unlocks -> alignment candidates. The phone-state
# validation and window statistics it shares with glance_events are the domain
# library's (earmag/domain/phone_window.h), so the two detectors stay interchangeable.

add_library(earmag_unlock_events_core STATIC unlock_events_stage.cpp)
target_include_directories(earmag_unlock_events_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_unlock_events_core PUBLIC earmag_sdk_headers earmag_msgs earmag_util_headers
  earmag_domain_msgs PRIVATE earmag_warnings)
set_target_properties(earmag_unlock_events_core PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)

earmag_add_plugin(NAME unlock_events SOURCES unlock_events_plugin.cpp LIBS earmag_unlock_events_core)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME unlock_events_test
    SOURCES unlock_events_stage_test.cpp
    LIBS earmag_unlock_events_core LABELS unit)
endif()
