# Cross-process and host-level tests (unit tests live next to their code).
add_subdirectory(plugins)

add_library(earmag_test_support INTERFACE)
target_include_directories(earmag_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
add_subdirectory(replay)
add_subdirectory(pipeline)
add_subdirectory(bench)

earmag_add_gtest(NAME cdr_decode_test SOURCES sdk/cdr_decode_test.cpp
  LIBS earmag_sdk_headers earmag_msgs LABELS unit)
earmag_add_gtest(NAME param_schema_test SOURCES sdk/param_schema_test.cpp
  LIBS earmag::sdk LABELS unit)
earmag_add_gtest(NAME stage_harness_test SOURCES sdk/stage_harness_test.cpp
  LIBS earmag::sdk earmag_test_support ${CMAKE_DL_LIBS} LABELS unit)
earmag_add_gtest(NAME plugin_contract_test SOURCES sdk/plugin_contract_test.cpp
  LIBS earmag::sdk earmag::domain_msgs earmag_test_support ${CMAKE_DL_LIBS} LABELS unit)
earmag_add_gtest(NAME config_errors_test SOURCES config/config_errors_test.cpp
  LIBS earmag_host earmag_test_support LABELS unit)
earmag_add_gtest(NAME plugin_loader_test SOURCES host/plugin_loader_test.cpp
  LIBS earmag_host earmag_test_support LABELS unit)
earmag_add_gtest(NAME lifecycle_test SOURCES host/lifecycle_test.cpp
  LIBS earmag_host earmag_test_support LABELS dds)
earmag_add_gtest(NAME host_process_test SOURCES integration/host_process_test.cpp
  LIBS earmag_host earmag_util earmag_test_support Eigen3::Eigen LABELS "dds;process")
earmag_add_gtest(NAME cli_test SOURCES cli/cli_test.cpp
  LIBS earmag_host earmag_util earmag_test_support LABELS "dds;process")

earmag_add_gtest(NAME distributed_replay_test SOURCES integration/distributed_replay_test.cpp
  LIBS earmag_replay earmag_eval earmag_sim earmag_recording earmag_util earmag_test_support LABELS "dds;process")

earmag_add_gtest(NAME pipeline_cli_test SOURCES cli/pipeline_cli_test.cpp
  LIBS earmag_util earmag_test_support nlohmann_json::nlohmann_json LABELS process)

earmag_add_gtest(NAME sim_record_test SOURCES cli/sim_record_test.cpp
  LIBS earmag_mcap earmag_msgs_catalog earmag_util earmag_test_support LABELS "dds;process")

earmag_add_gtest(NAME gateway_capacity_test SOURCES scale/gateway_capacity_test.cpp
  LIBS earmag_mcap earmag_msgs earmag_sdk_headers earmag_util earmag_test_support nlohmann_json::nlohmann_json
  LABELS "dds;process;scale")

# Three hosts, a discovery server and 60 users; loads both cores, so it runs alone.
earmag_add_gtest(NAME scale_out_test SOURCES scale/scale_out_test.cpp
  LIBS earmag_dds earmag_mcap earmag_msgs earmag_sdk_headers earmag_util earmag_test_support nlohmann_json::nlohmann_json
  LABELS "dds;process;scale")
set_tests_properties(scale_out_test PROPERTIES RUN_SERIAL TRUE)

# DDS Security by role: the gateway, the simulator and this test's probes in a
# network namespace of their own, where the test may capture lo.
earmag_add_gtest(NAME security_process_test SOURCES security/security_process_test.cpp
  LIBS earmag_dds earmag_util earmag_test_support LABELS "dds;process;security"
  WRAPPER unshare -rn)

# The tests load the test plugins and run the earmag binary: build them first.
add_subdirectory(interop)

foreach(t stage_harness_test plugin_contract_test config_errors_test plugin_loader_test lifecycle_test host_process_test cli_test sim_record_test
    distributed_replay_test pipeline_cli_test gateway_capacity_test security_process_test)
  add_dependencies(${t} earmag_test_plugins earmag_all_plugins earmag)
endforeach()

# The partner SDK from an install: examples/plugin-template built out of tree
# against it, tested, loaded and run in an installed host over DDS.
earmag_add_dds_script_test(NAME sdk_install_test SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/sdk/sdk_install_test.sh
  ARGS ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR} TIMEOUT 600 LABELS "process;sdk;dds")

# The shipped systemd unit: valid, and hardened to at most 3.0 by `systemd-analyze security`.
find_program(SYSTEMD_ANALYZE systemd-analyze REQUIRED)  # Debian package systemd (scripts/deps.txt)
add_test(NAME systemd_unit_test
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deploy/systemd_unit_test.sh
    ${PROJECT_SOURCE_DIR}/deploy/systemd/earmag.service $<TARGET_FILE:earmag>)
set_tests_properties(systemd_unit_test PROPERTIES TIMEOUT 60 LABELS "unit;deploy")

# The .deb packages (cmake/EarmagPackage.cmake): their contents, and the packaged
# binary, plugins and service config run unpacked (scripts/package-check.sh, in CI,
# installs them with dpkg -i).
find_program(DPKG_SHLIBDEPS dpkg-shlibdeps REQUIRED)  # Debian package dpkg-dev (scripts/deps.txt)
earmag_add_dds_script_test(NAME package_test SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/deploy/package_test.sh
  ARGS ${CMAKE_BINARY_DIR} TIMEOUT 300 LABELS "process;deploy;dds")

# The discovery-server profile: a gateway, simulated users and a reader, all
# clients of a Fast DDS discovery server (issue 12, item 5 in part).
find_program(FAST_DISCOVERY_SERVER fast-discovery-server REQUIRED)  # Debian package fastdds-tools (scripts/deps.txt)
earmag_add_dds_script_test(NAME discovery_server_test SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/deploy/discovery_server_test.sh
  ARGS $<TARGET_FILE:earmag> ${PROJECT_SOURCE_DIR} TIMEOUT 180 LABELS "process;deploy;dds")

# kill -9 of the gateway at five points of a live run: no committed calibration,
# no accepted reference lost, versions never back (issue 15, item 8).
earmag_add_dds_script_test(NAME crash_restart_test SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/host/crash_restart_test.sh
  ARGS $<TARGET_FILE:earmag> ${PROJECT_SOURCE_DIR} TIMEOUT 300 LABELS "process;dds")
# Run alone: a reference counts as in flight (not yet the fitter's to persist)
# for 1 s after reference_checks published it; acceptance tests loading both
# cores beside it stretched that hand-over past a second once in CI (eb94ba8).
set_tests_properties(crash_restart_test PROPERTIES RUN_SERIAL TRUE)

# The dependency rule: no plugin includes another plugin's headers, core includes none.
add_test(NAME plugin_boundaries_test
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/sdk/plugin_boundaries.cmake)
set_tests_properties(plugin_boundaries_test PROPERTIES TIMEOUT 60 LABELS "unit;sdk")

# A plugin built against the previous commit's SDK loads and runs in this host (docs/plugins.md, "Compatibility").
add_test(NAME sdk_abi_test
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sdk/sdk_abi_test.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(sdk_abi_test PROPERTIES TIMEOUT 600 LABELS "process;sdk")
