// Presets and validation of scenarios. Every preset starts from the defaults
// of scenario.h and changes only what its experiment is about; the values
// changed here are "chosen" for that experiment unless a source is named.
#include "sim/scenario.h"

#include "sim/scenario_schema.h"

#include <cmath>
#include <functional>
#include <sstream>

namespace earmag::sim {
namespace {

// Checks the values of a Scenario against the schema's bounds and rules.
class Validator {
 public:
  explicit Validator(std::string scenario_name) : prefix_("scenario '" + std::move(scenario_name) + "': ") {}

  template <class F>
  void section(const char* key, F&& body) {
    path_.push_back(key);
    body();
    path_.pop_back();
  }
  void number(const char* key, const double& v, double min, double max) { bounds(key, v, min, max); }
  void number(const char* key, const std::optional<double>& v, double min, double max) {
    if (v) bounds(key, *v, min, max);
  }
  void integer(const char* key, const int& v, int min, int max) { bounds(key, v, min, max); }
  void boolean(const char*, const bool&) {}
  void text(const char*, const std::string&) {}
  void range(const char* key, const Range& r, double min, double max) {
    bounds(key, r.min, min, max);
    bounds(key, r.max, min, max);
    if (status_ && !(r.min <= r.max)) fail(key, "min must not exceed max");
  }
  void vec3(const char* key, const std::optional<Vec3>& v, double min, double max) {
    if (!v) return;
    for (double x : *v) bounds(key, x, min, max);
  }
  void numbers(const char* key, const std::vector<double>& v, double min, double max) {
    for (double x : v) bounds(key, x, min, max);
  }
  template <class E>
  void choice(const char*, const E&, std::initializer_list<std::pair<const char*, E>>) {}
  template <class T, class F>
  void list(const char* key, const std::vector<T>& items, F&& item) {
    for (size_t i = 0; i < items.size(); ++i) {
      path_.push_back(std::string(key) + "[" + std::to_string(i) + "]");
      item(items[i]);
      path_.pop_back();
    }
  }
  void check(bool ok, const std::string& message) {
    if (status_ && !ok) status_ = Error{prefix_ + joined() + ": " + message};
  }
  const Status& status() const { return status_; }

 private:
  std::string joined(const char* key = nullptr) const {
    std::string out;
    for (const auto& p : path_) out += (out.empty() ? "" : ".") + p;
    if (key != nullptr) out += (out.empty() ? "" : ".") + std::string(key);
    return out;
  }
  template <class T>
  void bounds(const char* key, T v, T min, T max) {
    if (!status_) return;
    if (!(std::isfinite(static_cast<double>(v)) && v >= min && v <= max)) {
      std::ostringstream os;
      os << prefix_ << joined(key) << " = " << v << " is out of range [" << min << ", " << max << "]";
      status_ = Error{os.str()};
    }
  }
  void fail(const char* key, const std::string& message) { status_ = Error{prefix_ + joined(key) + ": " + message}; }

  std::string prefix_;
  std::vector<std::string> path_;
  Status status_;
};

Scenario named(const char* name, const char* description) {
  Scenario s;
  s.name = name;
  s.description = description;
  return s;
}

// Paper §V-A static benchmark: the buds still at one heading after another,
// unlocks while still (spacing, number of references and window length are
// swept by the evaluation over this data).
Scenario static_preset() {
  Scenario s = named("static", "paper V-A static: still at one heading after another, unlocks while still");
  s.head.small_yaw.rate_per_min = 0.0;
  s.head.large_yaw = YawMoves{2.0, {10.0, 90.0}, {1.0, 2.0}};  // a new heading every ~30 s
  s.head.centre_share = 0.0;
  s.head.dips.rate_per_min = 0.0;
  s.head.wander = WanderParams{0.0, 0.0, 0.0};  // on a stand
  s.unlocks.rate_per_min = 3.0;                  // several references per heading hold
  return s;
}

// Paper §V-A dynamic, Fig. 8: small movements of a few degrees about one
// heading. Heading and offsets are fixed so that the uncalibrated error is
// the paper's (about 30 deg, between 10 and 45 deg) for every seed.
Scenario small_angles_preset() {
  Scenario s = named("small-angles", "paper V-A Fig. 8: small yaw moves of a few degrees about one heading");
  s.head.initial_heading_deg = Range{40.0, 40.0};
  s.head.small_yaw = YawMoves{12.0, {2.0, 8.0}, {0.3, 0.8}};
  s.head.large_yaw.rate_per_min = 0.0;
  s.head.max_yaw_deg = 10.0;  // stay within a few degrees of the start
  s.head.dips.rate_per_min = 0.0;
  s.head.wander = WanderParams{1.0, 1.0, 0.0};
  // chosen: offsets of ~10-14 uT across the horizontal field (19.2 uT at
  // Cambridge) turn the uncalibrated heading ~30 deg at this heading, the
  // left bud one way and the right the other (measured in sim_test).
  s.buds.left.offset_ut = Vec3{-4.0, -13.0, 8.0};
  s.buds.right.offset_ut = Vec3{8.0, -10.0, -4.0};
  s.buds.left.roll_deg = Range{-10.0, -10.0};
  s.buds.right.roll_deg = Range{10.0, 10.0};
  return s;
}

// Paper §V-A dynamic, Fig. 9: large movements, up to +-90 deg.
Scenario large_angles_preset() {
  Scenario s = named("large-angles", "paper V-A Fig. 9: large yaw moves up to +-90 deg");
  s.head.large_yaw = YawMoves{4.0, {30.0, 90.0}, {0.8, 1.6}};
  s.head.small_yaw.rate_per_min = 4.0;
  s.head.dips.rate_per_min = 0.5;
  return s;
}

// Paper §V-B (Fig. 10), indoors: a house, short walks between rooms.
// What the paper says varies between sessions (§III-B): each user has three
// music players whose protocols give the bud different offsets, calls have
// their own, the speaker adds a part that scales with the volume, and each
// bud's time constants differ by up to 30 %. The presets with audio in the
// wild use it; interference_fit must not lean on one vector per bud.
void vary_interference(Scenario& s) {
  s.interference.players = 3;
  s.interference.call_own_offset = true;
  s.interference.volume_offset_ut = 3.0;  // chosen: a third of the radio's part at full volume
  s.interference.tau_spread = 0.3;
}

Scenario wild_indoor_preset() {
  Scenario s = named("wild-indoor", "paper V-B indoor: short walks between rooms, turns, looking around");
  s.head.walk.walk_s = Range{5.0, 25.0};
  s.head.walk.stand_s = Range{5.0, 30.0};
  s.head.corners.rate_per_min = 4.0;  // rooms and corridors: many turns while walking
  s.radio.packet_loss = 0.005;
  vary_interference(s);
  return s;
}

// Paper §V-B (Fig. 10), outdoors: walking round a block with music on and off.
Scenario wild_outdoor_preset() {
  Scenario s = named("wild-outdoor", "paper V-B outdoor: walking round a block, corners, music on and off");
  s.head.walk.walk_s = Range{60.0, 180.0};
  s.head.walk.stand_s = Range{10.0, 40.0};  // waiting at crossings
  s.head.walk.start_walking = true;
  s.head.corners.rate_per_min = 1.0;
  s.audio.alternating.enabled = true;
  s.audio.alternating.first_on_s = 30.0;
  s.audio.alternating.on_s = Range{60.0, 120.0};
  s.audio.alternating.off_s = Range{30.0, 90.0};
  s.radio.packet_loss = 0.01;
  vary_interference(s);
  return s;
}

// Paper §III-B: streaming on and off at fixed times, a quarter of them calls,
// with the head nearly still so that the interference stands out.
Scenario interference_preset() {
  Scenario s = named("interference", "paper III-B: audio streaming and calls on and off, head nearly still");
  s.head.small_yaw = YawMoves{6.0, {2.0, 8.0}, {0.3, 0.8}};
  s.head.large_yaw.rate_per_min = 0.5;
  s.head.dips.rate_per_min = 0.0;
  s.audio.alternating.enabled = true;
  s.audio.alternating.first_on_s = 20.0;
  s.audio.alternating.on_s = Range{30.0, 30.0};
  s.audio.alternating.off_s = Range{40.0, 40.0};
  s.audio.alternating.volume = Range{0.3, 1.0};
  s.audio.alternating.call_share = 0.25;
  vary_interference(s);
  return s;
}

// Everything the chain must reject or catch: bad unlocks (landscape, in an
// anomaly, head turning), buds back from the case with new offsets, a slow
// creep, one bud next to a magnet, and music on and off.
Scenario adversarial_preset() {
  Scenario s = named("adversarial",
                     "bad unlocks (landscape, anomaly, head turn), offset jumps and creep, one bud in an anomaly");
  s.head.walk.walk_s = Range{20.0, 60.0};
  s.head.walk.stand_s = Range{20.0, 60.0};
  s.head.corners.rate_per_min = 1.0;
  s.unlocks.rate_per_min = 3.0;
  s.unlocks.landscape_share = 0.15;
  s.unlocks.anomaly_share = 0.15;
  s.unlocks.head_turn_share = 0.15;
  s.audio.alternating.enabled = true;
  s.radio.packet_loss = 0.01;

  DriftEvent back_from_case;  // both buds into the case for 20 s; re-magnetised on return
  back_from_case.time_fraction = 0.35;
  back_from_case.device = DriftDevice::kBoth;
  back_from_case.kind = DriftKind::kJump;
  back_from_case.magnitude_ut = 25.0;
  back_from_case.gap_s = 20.0;
  DriftEvent creep;  // the right bud creeps by 12 uT over a minute
  creep.time_fraction = 0.55;
  creep.device = DriftDevice::kRight;
  creep.kind = DriftKind::kCreep;
  creep.magnitude_ut = 12.0;
  creep.duration_s = 60.0;
  DriftEvent magnet;  // a magnet next to the left ear for 40 s
  magnet.time_fraction = 0.75;
  magnet.device = DriftDevice::kLeft;
  magnet.kind = DriftKind::kMagnet;
  magnet.magnitude_ut = 30.0;
  magnet.duration_s = 40.0;
  s.drift = {back_from_case, creep, magnet};
  vary_interference(s);
  return s;
}

// large-angles whose first unlock is a bad reference the data checks let
// through: the phone in a mild anomaly that turns its north by 20-40 deg but
// keeps |B| within 5 % (the checks' tolerance is 10 %). A first-unlock
// calibration from it is wrong; the second reference or the gyro check must
// say so before it costs silent error.
Scenario bad_first_unlock_preset() {
  Scenario s = large_angles_preset();
  s.name = "bad-first-unlock";
  s.description = "large-angles, the first unlock in a mild anomaly (north turned 20-40 deg, |B| +5%) that passes the checks";
  s.unlocks.first_kind = FirstUnlock::kAnomaly;
  s.unlocks.anomaly_field_factor = 1.05;
  s.unlocks.anomaly_heading_deg = Range{20.0, 40.0};
  return s;
}

// wild-outdoor with rides on a bus or tram: vehicle vibration episodes for
// the accelerometer's tilt and the gyro's stillness checks to cope with.
Scenario commute_preset() {
  Scenario s = wild_outdoor_preset();
  s.name = "commute";
  s.description = "wild-outdoor plus bus/tram rides: 6-12 vibration episodes an hour of 60-300 s, 0.5-2.5 m/s^2 RMS";
  s.vibration.episodes_per_hour = Range{6.0, 12.0};
  s.vibration.duration_s = Range{60.0, 300.0};
  s.vibration.rms_mps2 = Range{0.5, 2.5};
  return s;
}

struct PresetEntry {
  const char* name;
  Scenario (*make)();
};
constexpr PresetEntry kPresets[] = {
    {"static", static_preset},
    {"small-angles", small_angles_preset},
    {"large-angles", large_angles_preset},
    {"wild-indoor", wild_indoor_preset},
    {"wild-outdoor", wild_outdoor_preset},
    {"interference", interference_preset},
    {"adversarial", adversarial_preset},
    {"commute", commute_preset},
    {"bad-first-unlock", bad_first_unlock_preset},
};

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

}  // namespace

const std::vector<std::string>& preset_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out;
    for (const auto& p : kPresets) out.emplace_back(p.name);
    return out;
  }();
  return names;
}

Result<Scenario> preset(const std::string& name) {
  for (const auto& p : kPresets)
    if (name == p.name) return p.make();
  std::string list;
  for (const auto& n : preset_names()) list += (list.empty() ? "" : ", ") + n;
  return Error{"unknown scenario '" + name + "' (presets: " + list + "; or a .yaml file)"};
}

Status validate(const Scenario& scenario) {
  Validator v(scenario.name);
  describe(v, scenario);
  return v.status();
}

Result<Scenario> resolve_scenario(const std::string& name_or_path) {
  if (ends_with(name_or_path, ".yaml") || ends_with(name_or_path, ".yml") ||
      name_or_path.find('/') != std::string::npos)
    return load_scenario_file(name_or_path);
  return preset(name_or_path);
}

}  // namespace earmag::sim
