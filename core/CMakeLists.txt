# core/: the SDK, the DDS context, the plugin host, configuration and the CLI.

# Header-only helpers of core/util/ that plugins may use (util/result.h, util/idle_table.h).
add_library(earmag_util_headers INTERFACE)
target_include_directories(earmag_util_headers INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:include/earmag>)
set_target_properties(earmag_util_headers PROPERTIES EXPORT_NAME util_headers)
install(FILES util/result.h util/idle_table.h DESTINATION include/earmag/util COMPONENT dev)
# Input files only if regular, read with bounds (util/regular_file.h).
add_library(earmag_regular_file STATIC util/regular_file.cpp)
target_include_directories(earmag_regular_file PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_regular_file PRIVATE earmag_warnings)
set_target_properties(earmag_regular_file PROPERTIES POSITION_INDEPENDENT_CODE ON
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
# State files of stages that persist (util/state_files.h), linked into their plugins.
add_library(earmag_state_files STATIC util/state_files.cpp)
target_include_directories(earmag_state_files PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_state_files PUBLIC earmag_regular_file PRIVATE earmag_warnings)
set_target_properties(earmag_state_files PROPERTIES POSITION_INDEPENDENT_CODE ON
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
add_subdirectory(sdk)
add_subdirectory(domain)
add_subdirectory(wmm)
add_subdirectory(mcap)
add_subdirectory(sim)
# The fitter plugins' shared code (references in, Calibration out): offset_fit, paper_fit, sphere_fit, fixed_heading_fit.
add_subdirectory(fit)

# Message catalogue and JSON views (host side: needs the DDS type supports).
add_library(earmag_msgs_catalog STATIC
  msgs/message_catalog.cpp
  msgs/message_json.cpp)
target_include_directories(earmag_msgs_catalog PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_msgs_catalog PUBLIC earmag_sdk_headers earmag_msgs_dds
  nlohmann_json::nlohmann_json PRIVATE earmag_warnings)

add_library(earmag_dds STATIC
  dds/capacity.cpp
  dds/cdr_header.cpp
  dds/cdr_passthrough_type.cpp
  dds/user_shard.cpp
  dds/dds_context.cpp
  dds/qos.cpp
  dds/topic_names.cpp
  dds/writer_tags.cpp)
target_include_directories(earmag_dds PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_dds PUBLIC earmag_msgs_catalog fastrtps PRIVATE earmag_security earmag_warnings)

# DDS Security: the CA, identities by role, and what a participant loads (security/identity_store.h).
add_library(earmag_security STATIC
  security/documents.cpp
  security/identity_store.cpp
  security/pki.cpp
  security/roles.cpp)
target_include_directories(earmag_security PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_security PUBLIC earmag_sdk_headers PRIVATE OpenSSL::Crypto earmag_state_files
  earmag_regular_file earmag_warnings)

add_library(earmag_config STATIC
  config/host_config.cpp
  config/yaml_check.cpp)
target_include_directories(earmag_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_config PUBLIC earmag_sdk_headers yaml-cpp PRIVATE earmag_domain_msgs earmag_plugin_sdk
  earmag_regular_file earmag_warnings)
target_compile_definitions(earmag_config PRIVATE EARMAG_BUILD_PLUGIN_DIR="${EARMAG_PLUGIN_DIR}"
  EARMAG_BUILD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")

add_library(earmag_host STATIC
  host/capacity_gate.cpp
  host/diagnostics_message.cpp
  host/dds_transport.cpp
  host/executor.cpp
  host/ingress_report.cpp
  host/sequence_tracker.cpp
  host/topic_ingress.cpp
  host/host.cpp
  host/plugin_instance.cpp
  host/plugin_library.cpp
  host/strand.cpp
  host/timer_service.cpp
  host/sample_time_timers.cpp)
target_include_directories(earmag_host PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_host PUBLIC earmag_dds earmag_config spdlog::spdlog fmt::fmt
  Threads::Threads ${CMAKE_DL_LIBS} PRIVATE earmag_warnings)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME ingress_test SOURCES host/ingress_test.cpp LIBS earmag_host LABELS unit)
  earmag_add_gtest(NAME executor_test SOURCES host/executor_test.cpp LIBS earmag_host LABELS unit)
  earmag_add_gtest(NAME writer_tags_test SOURCES dds/writer_tags_test.cpp LIBS earmag_dds LABELS unit)
  earmag_add_gtest(NAME user_shard_test SOURCES dds/user_shard_test.cpp LIBS earmag_dds earmag_msgs earmag_sdk_headers LABELS unit)
  earmag_add_gtest(NAME security_test SOURCES security/security_test.cpp LIBS earmag_security LABELS unit)
endif()

add_subdirectory(cli)

# Recordings: earmag topics onto MCAP channels with omgidl schemas.
add_library(earmag_recording STATIC recording/recording_writer.cpp)
target_include_directories(earmag_recording PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_recording PUBLIC earmag_mcap earmag_msgs_catalog earmag_idl_text
  PRIVATE earmag_warnings)

# SVG charts for docs and reports.
add_library(earmag_plot STATIC plot/svg_plot.cpp)
target_include_directories(earmag_plot PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_plot PRIVATE earmag_warnings)

# Heading error statistics and `earmag eval` (evaluation protocol).
add_subdirectory(eval)
# BROAD dataset import (evaluation protocol, real data).
add_subdirectory(broad)

# Lockstep replay: a recording through a host's plugins in process, deterministically.
add_library(earmag_replay STATIC replay/lockstep_transport.cpp replay/lockstep_replay.cpp)
target_include_directories(earmag_replay PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(earmag_replay PUBLIC earmag_host earmag_recording earmag_mcap PRIVATE earmag_warnings)
if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME lockstep_transport_test SOURCES replay/lockstep_transport_test.cpp LIBS earmag_replay LABELS unit)
endif()
