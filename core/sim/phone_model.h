// The user's phone: its heading, field and gravity at any time, and its
// screen/lock events.
//
// Why: the calibration's references are phone headings at unlocks (paper
// §IV-A: when the user unlocks the phone with their face, head and phone
// point the same way). Here that assumption holds only as well as it does in
// life: the phone faces the head's heading at the unlock plus an alignment
// error, its heading has noise, and the plan's bad unlocks break it (held in
// landscape: heading 90 deg off; in a magnetic anomaly: |B| scaled and north
// turned; head turning away while the phone stays).
//
// Phone frame (PhoneState): x right, y up the screen, z out of the screen.
// Between interactions the phone is upright in a pocket, facing the walking
// direction plus a fixed pocket angle, locked with the screen off. During an
// interaction (screen on -> lock) it is held in front of the face, screen
// tilted back from vertical by the unlock's tilt; its compass heading is the
// direction the top of the device points (so landscape is 90 deg off). The
// field and gravity it reports are the world's, rotated into that attitude,
// plus noise: a calibrated phone (paper §IV-C).
#pragma once

#include "earmag/messages.hpp"
#include "sim/head_motion.h"
#include "sim/rng.h"
#include "sim/scenario.h"
#include "sim/unlock_plan.h"

#include <Eigen/Core>

#include <vector>

namespace earmag::sim {

class PhoneModel {
 public:
  struct Reading {
    double heading_deg;
    double heading_accuracy_deg;
    Eigen::Vector3d field_ut;       // phone frame
    Eigen::Vector3d gravity_mps2;   // phone frame, points up
    bool screen_on;
    bool locked;
  };
  struct Event {
    double time_s;
    msg::PhoneEventKind kind;
  };

  // head must outlive the model. field_world_ut: north-west-up.
  PhoneModel(const PhoneParams& phone, const UnlockParams& unlocks, std::vector<PlannedUnlock> plan,
             const HeadMotion& head, const Eigen::Vector3d& field_world_ut, double pocket_yaw_deg);

  Reading reading(double t_s, Rng& noise) const;
  const std::vector<Event>& events() const { return events_; }
  const std::vector<PlannedUnlock>& plan() const { return plan_; }
  // Where the held phone points at unlock i (head heading + alignment error).
  double facing_heading_deg(size_t i) const { return held_[i].facing_deg; }

 private:
  struct Held {  // the phone's attitude and readings during one interaction, noise-free
    double facing_deg;
    double heading_deg;  // what its compass reports
    Eigen::Matrix3d phone_to_world;
    Eigen::Vector3d field_world_ut;
  };
  const PlannedUnlock* interaction_at(double t_s, size_t* index) const;

  PhoneParams p_;
  std::vector<PlannedUnlock> plan_;
  std::vector<Held> held_;
  std::vector<Event> events_;
  const HeadMotion& head_;
  Eigen::Vector3d field_world_ut_;
  double pocket_yaw_deg_;
};

}  // namespace earmag::sim
