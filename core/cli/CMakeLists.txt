# The earmag command-line tool.
add_library(earmag_util STATIC ../util/subprocess.cpp ../util/process_usage.cpp)
target_include_directories(earmag_util PUBLIC ${PROJECT_SOURCE_DIR}/core)
target_link_libraries(earmag_util PRIVATE earmag_warnings)

add_library(earmag_demo_world STATIC ../demo/demo_world.cpp)
target_include_directories(earmag_demo_world PUBLIC ${PROJECT_SOURCE_DIR}/core)
target_link_libraries(earmag_demo_world PUBLIC earmag_sdk_headers earmag_msgs_dds Eigen3::Eigen PRIVATE earmag_warnings)

add_executable(earmag
  main.cpp
  common.cpp
  signals.cpp
  cmd_run.cpp
  cmd_plugins.cpp
  cmd_echo.cpp
  cmd_status.cpp
  cmd_demo.cpp
  cmd_field.cpp
  cmd_sim.cpp
  cmd_record.cpp
  cmd_replay.cpp
  replay_lockstep.cpp
  cmd_eval.cpp
  cmd_import.cpp
  cmd_bench.cpp
  cmd_security.cpp
  batch_latency.cpp
  sim_plot.cpp
  demo_pipeline.cpp
  demo_host.cpp)
target_link_libraries(earmag PRIVATE earmag_host earmag_wmm earmag_util earmag_demo_world
  earmag_sim earmag_recording earmag_plot earmag_domain earmag_domain_msgs earmag_plugin_sdk earmag_eval
  earmag_broad earmag_replay earmag_security
  CLI11::CLI11 earmag_warnings)
target_compile_definitions(earmag PRIVATE
  EARMAG_VERSION="${PROJECT_VERSION}"
  EARMAG_SOURCE_DEPLOY_DIR="${PROJECT_SOURCE_DIR}/deploy")
install(TARGETS earmag RUNTIME DESTINATION bin COMPONENT runtime)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/deploy/profiles DESTINATION share/earmag COMPONENT runtime)
