#include "sim/user_world.h"

#include "sim/drift.h"
#include "sim/unlock_plan.h"
#include "sim/vibration.h"

namespace earmag::sim {

std::unique_ptr<UserWorld> build_user(const Scenario& s, uint64_t seed, int index, double duration_s,
                                      const Eigen::Vector3d& field_world_ut) {
  auto u = std::make_unique<UserWorld>();
  u->user_id = "u" + std::to_string(index);
  u->device_ids = {u->user_id + "/left", u->user_id + "/right"};
  u->head_id = u->user_id + "/head";
  const auto stream = [&](const std::string& name) { return Rng(seed, u->user_id + "/" + name); };

  std::vector<PlannedUnlock> plan = plan_unlocks(s.unlocks, s.phone, duration_s, stream("unlocks"));
  u->head = std::make_unique<HeadMotion>(s.head, duration_s, motion_constraints(plan, s.unlocks), stream("head"));
  u->radio = std::make_unique<RadioAudio>(s.audio, s.interference, duration_s, stream("radio"),
                                          stream("radio/players"));
  // Its own streams (the user's and each bud's): vibration on or off leaves every other draw alone.
  u->vibration = std::make_unique<VibrationTimeline>(s.vibration, duration_s, stream("vibration"));

  Rng pocket = stream("phone/pocket");
  const double pocket_yaw_deg = pocket.uniform(0.0, 360.0);  // chosen: however the phone sits in the pocket
  u->phone = std::make_unique<PhoneModel>(s.phone, s.unlocks, std::move(plan), *u->head, field_world_ut,
                                          pocket_yaw_deg);

  const BudSide* sides[2] = {&s.buds.left, &s.buds.right};
  const DriftDevice devices[2] = {DriftDevice::kLeft, DriftDevice::kRight};
  const char* names[2] = {"left", "right"};
  for (int b = 0; b < 2; ++b) {
    Rng spec_rng = stream(std::string(names[b]) + "/spec");
    BudSpec spec = draw_bud_spec(s.buds, *sides[b], s.interference, s.imu, spec_rng);
    DriftTimeline drift(s.drift, devices[b], duration_s, stream(std::string(names[b]) + "/drift"));
    WavePackets shake = draw_bud_vibration(*u->vibration, s.vibration, stream(std::string(names[b]) + "/vibration"));
    u->buds[static_cast<size_t>(b)] =
        std::make_unique<BudSensor>(std::move(spec), s.mag, s.imu, s.interference, *u->head, *u->radio,
                                    std::move(drift), field_world_ut, *u->vibration, std::move(shake));
  }
  return u;
}

}  // namespace earmag::sim
