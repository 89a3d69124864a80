# glance_events: the phone held still in front of the face -> alignment
# candidates, without unlock events (a drop-in alternative to unlock_events).
# Shares the domain library's phone window (earmag/domain/phone_window.h) with
# unlock_events, so both detectors validate phone states and average headings the same way.
add_library(earmag_glance_events_core STATIC glance_events_stage.cpp)
target_include_directories(earmag_glance_events_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_glance_events_core PUBLIC earmag_sdk_headers earmag_msgs earmag_util_headers
  earmag_domain_msgs PRIVATE earmag_warnings)
set_target_properties(earmag_glance_events_core PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)

earmag_add_plugin(NAME glance_events SOURCES glance_events_plugin.cpp LIBS earmag_glance_events_core)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME glance_events_test SOURCES glance_events_stage_test.cpp
    LIBS earmag_glance_events_core LABELS unit)
endif()
