#include "broad/phone_streams.h"

#include "broad/frames.h"
#include "broad/protocol.h"
#include "sim/frames.h"

#include <algorithm>
#include <cmath>

namespace earmag::broad {
namespace {

constexpr int64_t kStatePeriodNs = static_cast<int64_t>(1e9 / protocol::kPhoneRateHz);

int64_t to_ns(double s) { return std::llround(s * 1e9); }

}  // namespace

Eigen::Matrix3d phone_to_world(const Unlock& u) {
  Eigen::Matrix3d r =
      sim::rotation_hpr(u.facing_deg, 0.0, 0.0) * sim::phone_held_in_front(u.tilt_deg / kDegPerRad);
  // Landscape: turned a quarter in the screen plane; the device's top (and
  // its compass heading) points 90° to the side.
  if (u.kind == UnlockKind::kLandscape)
    r = r * sim::about_screen_normal(-90.0 * u.landscape_sign / kDegPerRad);
  return r;
}

PhoneReading phone_reading(const Unlock& u, double inclination_deg) {
  const double dip = inclination_deg / kDegPerRad;
  // North-west-up: horizontal part towards magnetic north, dipping down.
  const Eigen::Vector3d field_world = u.phone_field_ut * Eigen::Vector3d(std::cos(dip), 0.0, -std::sin(dip));
  const Eigen::Matrix3d world_to_phone = phone_to_world(u).transpose();
  return {world_to_phone * field_world,
          world_to_phone * Eigen::Vector3d(0.0, 0.0, sim::kStandardGravityMps2)};
}

void append_phone_streams(const UnlockPlan& plan, const ImportOptions& o, double inclination_deg,
                          std::vector<OutMessage>* out) {
  msg::PhoneState st;
  st.user_id(o.user);
  st.heading_accuracy_deg(static_cast<float>(o.phone_noise_deg));
  st.screen_on(true);
  msg::PhoneEvent ev;
  ev.user_id(o.user);
  uint32_t event_id = 0;
  const auto event = [&](int64_t t_ns, msg::PhoneEventKind kind) {
    ev.sample_time_ns(t_ns);
    ev.receive_time_ns(t_ns + protocol::kPhoneLatencyNs);
    ev.kind(kind);
    ev.event_id(++event_id);
    push_message(out, "phone/event", t_ns, ev);
  };

  const auto& us = plan.unlocks;
  for (size_t k = 0; k < us.size(); ++k) {
    const Unlock& u = us[k];
    // Interaction [begin, end) in trial ns, cut at the midpoints to the neighbours.
    int64_t begin = u.t_ns - to_ns(protocol::kInteractionBeforeS);
    int64_t end = u.t_ns + to_ns(protocol::kInteractionAfterS);
    if (k > 0) begin = std::max(begin, us[k - 1].t_ns + (u.t_ns - us[k - 1].t_ns) / 2);
    if (k + 1 < us.size()) end = std::min(end, u.t_ns + (us[k + 1].t_ns - u.t_ns) / 2);
    // First grid point t + j·period at or after begin (j <= 0).
    const int64_t j0 = -((u.t_ns - begin) / kStatePeriodNs);
    const PhoneReading r = phone_reading(u, inclination_deg);
    st.heading_deg(static_cast<float>(u.phone_heading_deg));
    st.field_x_ut(static_cast<float>(r.field_ut.x()));
    st.field_y_ut(static_cast<float>(r.field_ut.y()));
    st.field_z_ut(static_cast<float>(r.field_ut.z()));
    st.gravity_x_mps2(static_cast<float>(r.gravity_mps2.x()));
    st.gravity_y_mps2(static_cast<float>(r.gravity_mps2.y()));
    st.gravity_z_mps2(static_cast<float>(r.gravity_mps2.z()));
    bool first = true;
    for (int64_t j = j0;; ++j) {
      const int64_t t = u.t_ns + j * kStatePeriodNs;
      if (t >= end) break;
      const int64_t abs_ns = o.start_ns + t;
      if (first) event(abs_ns, msg::PHONE_SCREEN_ON);
      first = false;
      st.sample_time_ns(abs_ns);
      st.receive_time_ns(abs_ns + protocol::kPhoneLatencyNs);
      st.locked(t < u.t_ns);
      push_message(out, "phone/state", abs_ns, st);
      if (t == u.t_ns) event(abs_ns, msg::PHONE_UNLOCK);
    }
    event(o.start_ns + end, msg::PHONE_LOCK);
    event(o.start_ns + end, msg::PHONE_SCREEN_OFF);
  }
}

}  // namespace earmag::broad
