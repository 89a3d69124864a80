// Tests of scenarios: presets are valid and round-trip through YAML; YAML
// files are read strictly and their errors name file:line.
#include "sim/scenario.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <string>

namespace earmag::sim {
namespace {

std::string temp_file(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream(path) << text;
  return path;
}

Error parse_error(const std::string& text) {
  auto r = parse_scenario_yaml(text, "s.yaml");
  EXPECT_FALSE(r.ok()) << text;
  return r ? Error{} : r.error();
}

TEST(Scenario, EveryPresetIsValidAndRoundTripsThroughYaml) {
  ASSERT_EQ(preset_names().size(), 9u);
  for (const auto& name : preset_names()) {
    SCOPED_TRACE(name);
    auto s = preset(name);
    ASSERT_TRUE(s.ok());
    EXPECT_EQ(s->name, name);
    EXPECT_TRUE(validate(*s).ok()) << validate(*s).message();
    const std::string yaml = scenario_to_yaml(*s);
    auto back = parse_scenario_yaml(yaml, name + ".yaml");
    ASSERT_TRUE(back.ok()) << back.error().message << "\n" << yaml;
    EXPECT_EQ(scenario_to_yaml(*back), yaml);
  }
  EXPECT_FALSE(preset("no-such").ok());
  EXPECT_NE(preset("no-such").error().message.find("small-angles"), std::string::npos);
}

TEST(Scenario, AFileStartsFromItsBaseAndOverridesWhatItNames) {
  const std::string path = temp_file("walk.yaml",
                                     "base: small-angles\n"
                                     "description: small angles while walking\n"
                                     "head:\n"
                                     "  walk: {walk_s: [10, 20], stand_s: 5}\n"
                                     "unlocks:\n"
                                     "  times_s: [10, 40.5]\n"
                                     "drift:\n"
                                     "  - {time_s: 30, device: right, kind: creep, offset_ut: [1, 2, 3], duration_s: 10}\n");
  auto s = load_scenario_file(path);
  ASSERT_TRUE(s.ok()) << s.error().message;
  EXPECT_EQ(s->name, "walk");
  EXPECT_EQ(s->head.walk.walk_s.min, 10.0);
  EXPECT_EQ(s->head.walk.stand_s.max, 5.0);
  EXPECT_EQ(s->head.initial_heading_deg.min, 40.0);  // from the base
  ASSERT_TRUE(s->buds.left.offset_ut.has_value());   // from the base
  EXPECT_EQ(s->unlocks.times_s, (std::vector<double>{10.0, 40.5}));
  ASSERT_EQ(s->drift.size(), 1u);
  EXPECT_EQ(s->drift[0].kind, DriftKind::kCreep);
  EXPECT_EQ(s->drift[0].device, DriftDevice::kRight);
  EXPECT_EQ((*s->drift[0].offset_ut)[2], 3.0);
  // resolve_scenario: a path loads the file, a plain name is a preset.
  EXPECT_TRUE(resolve_scenario(path).ok());
  EXPECT_TRUE(resolve_scenario("static").ok());
}

TEST(Scenario, AnUnknownKeyNamesTheFileAndLine) {
  const std::string path = temp_file("typo.yaml",
                                     "base: static\n"
                                     "head:\n"
                                     "  small_yaw:\n"
                                     "    rate_per_min: 3\n"
                                     "    amplitude_dge: [1, 2]\n");
  auto s = load_scenario_file(path);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().message.rfind(path + ":5: unknown key 'amplitude_dge' in head.small_yaw", 0), 0u)
      << s.error().message;
}

TEST(Scenario, ValueErrorsNameTheLine) {
  EXPECT_EQ(parse_error("mag:\n  rate_hz: fast\n").message.rfind("s.yaml:2: mag.rate_hz must be a number", 0), 0u);
  EXPECT_EQ(parse_error("mag:\n  rate_hz: 5000\n").message.rfind("s.yaml:2: mag.rate_hz = 5000 is out of range", 0),
            0u);
  EXPECT_EQ(parse_error("\n\nhead:\n  walk:\n    walk_s: [20, 10]\n").message,
            "s.yaml:5: head.walk.walk_s: min must not exceed max");
  EXPECT_EQ(parse_error("radio:\n  mag_samples_per_packet: 40\n").message.rfind("s.yaml:2:", 0), 0u);
  EXPECT_EQ(parse_error("drift:\n  - {time_s: 3, kind: wobble, magnitude_ut: 2}\n").message,
            "s.yaml:2: drift[0].kind must be one of: jump, creep, magnet");
  EXPECT_EQ(parse_error("drift:\n  - {kind: jump, magnitude_ut: 2}\n").message,
            "s.yaml:2: drift[0]: a drift event needs exactly one of time_s and time_fraction");
  EXPECT_EQ(parse_error("unlocks:\n  landscape_share: 0.6\n  anomaly_share: 0.6\n").message,
            "s.yaml:2: unlocks: landscape_share + anomaly_share + head_turn_share must not exceed 1");
  EXPECT_EQ(parse_error("base: nope\n").message.rfind("s.yaml:1: unknown scenario 'nope'", 0), 0u);
  EXPECT_EQ(parse_error("head: [1, 2]\n").message, "s.yaml:1: head must be a map");
  EXPECT_EQ(parse_error("- 1\n").message, "s.yaml:1: a scenario file must be a map of parameters");
  EXPECT_EQ(parse_error("mag: {rate_hz: 80\n").message.rfind("s.yaml:", 0), 0u);  // YAML syntax
  EXPECT_EQ(parse_error("mag:\n  rate_hz: 80\n  rate_hz: 90\n").message,
            "s.yaml:3: duplicate key 'rate_hz' in mag");
  EXPECT_EQ(load_scenario_file("/nonexistent/x.yaml").error().message,
            "/nonexistent/x.yaml: cannot read scenario file: cannot open: No such file or directory");
}

// Vibration is new: every preset that existed before it keeps it off (their
// accuracy figures are tied to them); commute is wild-outdoor with it on.
TEST(Scenario, OnlyCommuteVibratesAndIsOtherwiseWildOutdoor) {
  for (const auto& name : preset_names()) {
    SCOPED_TRACE(name);
    const Scenario s = *preset(name);
    if (name == "commute") {
      EXPECT_GT(s.vibration.episodes_per_hour.min, 0.0);
    } else {
      EXPECT_EQ(s.vibration.episodes_per_hour.max, 0.0);
    }
  }
  Scenario commute = *preset("commute");
  const Scenario outdoor = *preset("wild-outdoor");
  EXPECT_EQ(commute.vibration.episodes_per_hour.min, 6.0);
  EXPECT_EQ(commute.vibration.episodes_per_hour.max, 12.0);
  EXPECT_EQ(commute.vibration.rms_mps2.max, 2.5);
  commute.name = outdoor.name;
  commute.description = outdoor.description;
  commute.vibration = outdoor.vibration;
  EXPECT_EQ(scenario_to_yaml(commute), scenario_to_yaml(outdoor));
}

TEST(Scenario, LatencyAndVibrationAreReadFromAFile) {
  auto s = parse_scenario_yaml("base: wild-outdoor\n"
                               "buds: {mag_latency_ms: [5, 15]}\n"
                               "vibration:\n"
                               "  episodes_per_hour: [6, 12]\n"
                               "  rms_mps2: 1.5\n"
                               "  tones: 4\n",
                               "ride.yaml");
  ASSERT_TRUE(s.ok()) << s.error().message;
  EXPECT_EQ(s->buds.mag_latency_ms.min, 5.0);
  EXPECT_EQ(s->buds.mag_latency_ms.max, 15.0);
  EXPECT_EQ(s->vibration.episodes_per_hour.min, 6.0);
  EXPECT_EQ(s->vibration.episodes_per_hour.max, 12.0);
  EXPECT_EQ(s->vibration.rms_mps2.min, 1.5);
  EXPECT_EQ(s->vibration.rms_mps2.max, 1.5);
  EXPECT_EQ(s->vibration.tones, 4);
  EXPECT_EQ(s->vibration.frequency_hz.max, 30.0);  // the default, kept
  EXPECT_EQ(s->head.walk.walk_s.min, 60.0);       // from the base
  // The defaults: a latency of 0-20 ms, no vibration.
  const Scenario d{};
  EXPECT_EQ(d.buds.mag_latency_ms.min, 0.0);
  EXPECT_EQ(d.buds.mag_latency_ms.max, 20.0);
  EXPECT_EQ(d.vibration.episodes_per_hour.max, 0.0);
}

// One case per new error, each naming its line.
TEST(Scenario, LatencyAndVibrationErrorsNameTheLine) {
  EXPECT_EQ(parse_error("buds:\n  mag_latency_ms: -5\n").message,
            "s.yaml:2: buds.mag_latency_ms = -5 is out of range [0, 200]");
  EXPECT_EQ(parse_error("buds:\n  mag_latency_ms: [10, 5]\n").message,
            "s.yaml:2: buds.mag_latency_ms: min must not exceed max");
  EXPECT_EQ(parse_error("vibration:\n  rms_mps2: [0.5, 50]\n").message,
            "s.yaml:2: vibration.rms_mps2 max = 50 is out of range [0, 20]");
  EXPECT_EQ(parse_error("vibration:\n  episodes_per_hour: -1\n").message,
            "s.yaml:2: vibration.episodes_per_hour = -1 is out of range [0, 120]");
  EXPECT_EQ(parse_error("vibration:\n  duration_s: 2\n").message,
            "s.yaml:2: vibration.duration_s = 2 is out of range [5, 7200]");
  EXPECT_EQ(parse_error("vibration:\n  tones: 0\n").message, "s.yaml:2: vibration.tones = 0 is out of range [1, 8]");
  EXPECT_EQ(parse_error("vibration:\n  noise_share: 1.5\n").message,
            "s.yaml:2: vibration.noise_share = 1.5 is out of range [0, 1]");
  EXPECT_EQ(parse_error("vibration:\n  rms: 2\n").message.rfind("s.yaml:2: unknown key 'rms' in vibration (allowed: "
                                                                 "episodes_per_hour, duration_s, rms_mps2,",
                                                                 0),
            0u);
  // Tones above the IMU's Nyquist rate would alias; only checked while vibration is on.
  EXPECT_EQ(parse_error("imu:\n  rate_hz: 50\nvibration:\n  episodes_per_hour: 6\n").message,
            "s.yaml:4: vibration: frequency_hz max must be below half of imu.rate_hz (no aliasing) while "
            "episodes_per_hour is above 0");
  EXPECT_TRUE(parse_scenario_yaml("imu:\n  rate_hz: 50\n", "s.yaml").ok());
  Scenario s = *preset("commute");
  s.imu.rate_hz = 40.0;
  EXPECT_EQ(validate(s).message(),
            "scenario 'commute': vibration: frequency_hz max must be below half of imu.rate_hz (no aliasing) "
            "while episodes_per_hour is above 0");
  s = *preset("static");
  s.buds.mag_latency_ms = Range{-1.0, 5.0};
  EXPECT_EQ(validate(s).message(), "scenario 'static': buds.mag_latency_ms = -1 is out of range [0, 200]");
}

TEST(Scenario, ValidateCatchesProgrammaticMistakes) {
  Scenario s = *preset("adversarial");
  s.radio.imu_samples_per_packet = 33;  // above the IDL's sequence bound
  EXPECT_NE(validate(s).message().find("radio.imu_samples_per_packet = 33"), std::string::npos) << validate(s).message();
  s = *preset("adversarial");
  s.phone.interaction_s = Range{3.0, 30.0};  // longer than the unlock spacing
  EXPECT_NE(validate(s).message().find("min_spacing_s"), std::string::npos);
  s = *preset("static");
  s.unlocks.times_s = {30.0, 10.0, 35.0};  // 30 and 35 are closer than min_spacing_s
  EXPECT_NE(validate(s).message().find("times_s must be at least min_spacing_s apart"), std::string::npos);
  s = *preset("static");
  s.head.dips.depth_deg = Range{10.0, 5.0};
  EXPECT_EQ(validate(s).message(), "scenario 'static': head.dips.depth_deg: min must not exceed max");
}

}  // namespace
}  // namespace earmag::sim
