// One simulated user, assembled: head, earbuds, phone, radio/audio and vibration timelines.
//
// Why a separate assembly step: the parts depend on each other in one
// direction only (the unlock plan shapes the head motion; the buds and the
// phone observe the head; the buds also see the radio and vibration
// timelines), and every part draws from its own named random stream
// ("u0/head", "u0/left/spec", ...), so a user is a pure function of
// (scenario, seed, user index, duration, Earth field). The message streams
// (simulator.cpp) only sample it.
#pragma once

#include "sim/head_motion.h"
#include "sim/phone_model.h"
#include "sim/radio_audio.h"
#include "sim/scenario.h"
#include "sim/sensor_model.h"
#include "sim/vibration.h"

#include <Eigen/Core>

#include <array>
#include <memory>
#include <string>

namespace earmag::sim {

struct UserWorld {
  std::string user_id;                     // "u0", "u1", ...
  std::array<std::string, 2> device_ids;   // "<user>/left", "<user>/right"
  std::string head_id;                     // "<user>/head" (ground truth entity)
  std::unique_ptr<HeadMotion> head;
  std::unique_ptr<RadioAudio> radio;
  std::unique_ptr<VibrationTimeline> vibration;  // vehicle rides, shared by both buds
  std::unique_ptr<PhoneModel> phone;
  std::array<std::unique_ptr<BudSensor>, 2> buds;  // [0] left, [1] right
};

// field_world_ut: the Earth's field, north-west-up, uT.
std::unique_ptr<UserWorld> build_user(const Scenario& scenario, uint64_t seed, int index, double duration_s,
                                      const Eigen::Vector3d& field_world_ut);

}  // namespace earmag::sim
