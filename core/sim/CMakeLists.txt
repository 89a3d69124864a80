# earmag_sim: the physics of `earmag sim` (docs/simulation.md) — scenarios,
# head motion, earbud and phone sensor models, radio/audio interference,
# vehicle vibration and drift, merged into a deterministic stream of CDR-encoded messages.
add_library(earmag_sim STATIC
  drift.cpp
  head_motion.cpp
  message_streams.cpp
  phone_model.cpp
  radio_audio.cpp
  scenario.cpp
  scenario_yaml.cpp
  sensor_model.cpp
  simulator.cpp
  unlock_plan.cpp
  user_world.cpp
  vibration.cpp)
target_include_directories(earmag_sim PUBLIC ${PROJECT_SOURCE_DIR}/core)
# earmag_sdk_headers: earmag/messages.hpp (the message traits and cdr_encode);
# earmag_config (private): the strict YAML value readers that name file:line.
target_link_libraries(earmag_sim
  PUBLIC earmag_sdk_headers earmag_msgs earmag_wmm yaml-cpp Eigen3::Eigen
  PRIVATE earmag_config earmag_regular_file earmag_warnings)
target_compile_features(earmag_sim PUBLIC cxx_std_17)

if(EARMAG_BUILD_TESTS)
  earmag_add_gtest(NAME sim_test
    SOURCES sim_test.cpp scenario_test.cpp head_motion_test.cpp
    LIBS earmag_sim
    LABELS unit)
endif()
