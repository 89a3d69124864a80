#include "sim/phone_model.h"

#include "sim/frames.h"

#include <algorithm>
#include <cmath>

namespace earmag::sim {

PhoneModel::PhoneModel(const PhoneParams& phone, const UnlockParams& unlocks, std::vector<PlannedUnlock> plan,
                       const HeadMotion& head, const Eigen::Vector3d& field_world_ut, double pocket_yaw_deg)
    : p_(phone), plan_(std::move(plan)), head_(head), field_world_ut_(field_world_ut), pocket_yaw_deg_(pocket_yaw_deg) {
  for (const PlannedUnlock& u : plan_) {
    // A head turn starts while the phone is already held: the phone faces
    // where the head was before it turned.
    const double reference_s = u.kind == UnlockKind::kHeadTurn ? u.turn_start_s : u.time_s;
    Held h;
    h.facing_deg = wrap360(head_.heading_deg(reference_s) + u.alignment_error_deg);
    h.heading_deg = h.facing_deg;
    h.phone_to_world = rotation_hpr(h.facing_deg, 0.0, 0.0) * phone_held_in_front(u.tilt_deg * kDegToRad);
    h.field_world_ut = field_world_ut_;
    if (u.kind == UnlockKind::kLandscape) {
      // Turned a quarter in the screen plane: the device's top points to the
      // side, and so does its compass heading.
      h.phone_to_world = h.phone_to_world * about_screen_normal(-90.0 * u.landscape_sign * kDegToRad);
      h.heading_deg = wrap360(h.facing_deg + 90.0 * u.landscape_sign);
    }
    if (u.kind == UnlockKind::kAnomaly) {
      // The local field is stronger and its horizontal part turned east by
      // anomaly_turn_deg: the compass reads that much less.
      h.field_world_ut = unlocks.anomaly_field_factor * (rotation_hpr(u.anomaly_turn_deg, 0.0, 0.0) * field_world_ut_);
      h.heading_deg = wrap360(h.facing_deg - u.anomaly_turn_deg);
    }
    held_.push_back(h);
    events_.push_back({u.screen_on_s, msg::PHONE_SCREEN_ON});
    events_.push_back({u.time_s, msg::PHONE_UNLOCK});
    events_.push_back({u.end_s, msg::PHONE_LOCK});
    events_.push_back({u.end_s, msg::PHONE_SCREEN_OFF});
  }
}

const PlannedUnlock* PhoneModel::interaction_at(double t_s, size_t* index) const {
  auto it = std::upper_bound(plan_.begin(), plan_.end(), t_s,
                             [](double t, const PlannedUnlock& u) { return t < u.screen_on_s; });
  if (it == plan_.begin()) return nullptr;
  const PlannedUnlock& u = *(it - 1);
  if (t_s >= u.end_s) return nullptr;
  *index = static_cast<size_t>(it - 1 - plan_.begin());
  return &u;
}

PhoneModel::Reading PhoneModel::reading(double t_s, Rng& noise) const {
  Reading r;
  Eigen::Matrix3d phone_to_world;
  Eigen::Vector3d field_world;
  size_t i = 0;
  if (const PlannedUnlock* u = interaction_at(t_s, &i)) {
    const Held& h = held_[i];
    r.heading_deg = h.heading_deg;
    phone_to_world = h.phone_to_world;
    field_world = h.field_world_ut;
    r.screen_on = true;
    r.locked = t_s < u->time_s;
  } else {
    const double facing = wrap360(head_.body_heading_deg(t_s) + pocket_yaw_deg_);
    r.heading_deg = facing;
    phone_to_world = rotation_hpr(facing, 0.0, 0.0) * phone_held_in_front(0.0);  // upright
    field_world = field_world_ut_;
    r.screen_on = false;
    r.locked = true;
  }
  r.heading_accuracy_deg = p_.heading_accuracy_deg;
  const Eigen::Matrix3d world_to_phone = phone_to_world.transpose();
  r.field_ut = world_to_phone * field_world;
  r.gravity_mps2 = world_to_phone * Eigen::Vector3d(0.0, 0.0, kStandardGravityMps2);
  // One statement per draw: the order of the draws is part of the output.
  r.heading_deg = wrap360(r.heading_deg + noise.normal(p_.heading_noise_deg));
  for (int k = 0; k < 3; ++k) r.field_ut[k] += noise.normal(p_.field_noise_ut);
  for (int k = 0; k < 3; ++k) r.gravity_mps2[k] += noise.normal(p_.gravity_noise_mps2);
  return r;
}

}  // namespace earmag::sim
