// fit_common: heading spans, the level frame, the tilt-aware eq. (2), the
// JSON forms and file names of the persisted state, the atomic write, and the
// Earth-field helpers.
#include "calibration_book.h"
#include "earmag/domain/expected_field.h"
#include "fit_reference.h"
#include "linear_heading_fit.h"
#include "one_reference.h"
#include "synthetic_references.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace earmag::fit {
namespace {

TEST(HeadingSpan, SmallestArcContainingAllHeadings) {
  EXPECT_DOUBLE_EQ(heading_span_deg({}), 0.0);
  EXPECT_DOUBLE_EQ(heading_span_deg({42}), 0.0);
  EXPECT_NEAR(heading_span_deg({10, 20, 30}), 20.0, 1e-12);
  EXPECT_NEAR(heading_span_deg({355, 5}), 10.0, 1e-12);        // across north
  EXPECT_NEAR(heading_span_deg({350, 10, 20}), 30.0, 1e-12);
  EXPECT_NEAR(heading_span_deg({0, 90, 180, 270}), 270.0, 1e-12);
  EXPECT_NEAR(heading_span_deg({-10, 370}), 20.0, 1e-12);      // any representation
}

TEST(MaxPairwiseAngle, IsTheWidestPair) {
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d t = Eigen::Vector3d(std::sin(0.2), 0, std::cos(0.2));
  const Eigen::Vector3d u = Eigen::Vector3d(0, -std::sin(0.1), std::cos(0.1));
  EXPECT_NEAR(max_pairwise_angle_deg({z}), 0.0, 1e-12);
  EXPECT_NEAR(max_pairwise_angle_deg({z, t}), 0.2 * kRadToDeg, 1e-9);
  EXPECT_GT(max_pairwise_angle_deg({z, t, u}), 0.2 * kRadToDeg);
}

// One reference, whole calibration: exact inputs give the offsets exactly,
// and the heading sigma grows with each input's.
TEST(OneReference, ExactInputsGiveTheOffsetsAndTheSigmaFollowsTheInputs) {
  domain::ExpectedField e;
  e.horizontal_ut = 19.0;
  e.down_ut = 45.0;
  e.total_ut = std::hypot(19.0, 45.0);
  const Eigen::Vector3d up = Eigen::Vector3d(0.1, -0.15, 0.98).normalized();
  const Eigen::Vector3d offset(31.0, -22.0, 17.0);
  auto f = level_frame(up);
  ASSERT_TRUE(f);
  Reference r;
  r.up = up;
  r.phone_heading_deg = 70.0;
  r.field_ut = expected_body_field(*f, 70.0, e) + offset;
  OneReferenceUncertainty u;
  auto c = one_reference_calibration(r, 70.0, e, u);
  ASSERT_TRUE(c);
  EXPECT_LT((c->offset_ut - offset).norm(), 1e-9);
  // The heading's own sigma is a floor: where the reference faced, its error is all of it.
  EXPECT_GE(c->heading_sigma_deg, u.heading_deg);
  const double base = c->heading_sigma_deg;
  for (double OneReferenceUncertainty::*input :
       {&OneReferenceUncertainty::heading_deg, &OneReferenceUncertainty::tilt_deg,
        &OneReferenceUncertainty::magnitude_ut, &OneReferenceUncertainty::inclination_deg,
        &OneReferenceUncertainty::scale_ratio}) {
    OneReferenceUncertainty more = u;
    more.*input *= 3.0;
    auto worse = one_reference_calibration(r, 70.0, e, more);
    ASSERT_TRUE(worse);
    EXPECT_GT(worse->heading_sigma_deg, base + 0.01);
  }
  // A heading error θ in the reference: the heading is off by θ where it
  // faced, by about θ·cos(Δ) elsewhere — within the sigma computed for θ.
  OneReferenceUncertainty only_heading{};
  only_heading.heading_deg = 10.0;
  only_heading.tilt_deg = only_heading.magnitude_ut = only_heading.inclination_deg = only_heading.scale_ratio = 0;
  auto ten = one_reference_calibration(r, 70.0, e, only_heading);
  ASSERT_TRUE(ten);
  EXPECT_NEAR(ten->heading_sigma_deg, 10.0, 0.5);
  // No horizontal field, or a vertical x axis: no calibration.
  domain::ExpectedField vertical = e;
  vertical.horizontal_ut = 0;
  EXPECT_FALSE(one_reference_calibration(r, 70.0, vertical, u));
  Reference nose_up = r;
  nose_up.up = Eigen::Vector3d::UnitX();
  EXPECT_FALSE(one_reference_calibration(nose_up, 70.0, e, u));
}

TEST(LevelFrame, MatchesTheHeadingStage) {
  const Eigen::Vector3d up = Eigen::Vector3d(0.2, -0.3, 0.93).normalized();
  auto f = level_frame(up);
  ASSERT_TRUE(f);
  EXPECT_NEAR(f->forward.dot(up), 0, 1e-12);
  EXPECT_NEAR(f->left.dot(up), 0, 1e-12);
  EXPECT_NEAR(f->forward.cross(f->left).dot(up), 1, 1e-12);  // right-handed FLU
  // A field at heading ψ in this frame reads ψ through tilt_compensated_heading.
  const double psi = 1.1;
  const Eigen::Vector3d m = 19 * (std::cos(psi) * f->forward + std::sin(psi) * f->left) - 45 * up;
  auto h = domain::tilt_compensated_heading(m, up, 1e-3);
  ASSERT_TRUE(h);
  EXPECT_NEAR(h->heading_deg, psi * kRadToDeg, 1e-9);
  EXPECT_FALSE(level_frame(Eigen::Vector3d::UnitX(), 0.1));  // x vertical: no heading
  EXPECT_FALSE(level_frame(Eigen::Vector3d::Zero()));
}

TEST(TiltLinearFit, ExactOnNoiseFreeTiltedReferences) {
  synthetic::Bud bud;
  bud.offset_ut = {20, -30, 15};
  bud.mount_yaw_deg = 0;
  bud.mount_pitch_deg = 0;
  bud.mount_roll_deg = 0;
  synthetic::Noise none;
  none.phone_heading_deg = 0;
  none.mag_ut = 0;
  none.gravity_mps2 = 0;
  synthetic::Generator g(bud, synthetic::EarthField{}, none, 1);
  const auto refs = g.references(8, 0, 300, 25);
  std::vector<Eigen::Vector3d> raw;
  std::vector<LevelFrame> frames;
  std::vector<double> h;
  for (const auto& r : refs) {
    raw.push_back(r.field_ut);
    frames.push_back(*level_frame(r.up));
    h.push_back(r.phone_heading_deg);
  }
  LinearFit f = tilt_linear_fit(raw, frames, h, true, Eigen::Vector3d::Zero(), 0.0);
  ASSERT_TRUE(f.ok);
  EXPECT_LT((f.offset_ut - bud.offset_ut).norm(), 1e-6);
  // z held at its true value: x and y still exact.
  f = tilt_linear_fit(raw, frames, h, false, Eigen::Vector3d(0, 0, 15), 0.0);
  ASSERT_TRUE(f.ok);
  EXPECT_LT((f.offset_ut - bud.offset_ut).norm(), 1e-6);
  EXPECT_EQ(f.offset_ut.z(), 15.0);
}

TEST(CalibrationJson, RoundTripsEveryField) {
  msg::Calibration c;
  c.device_id("u7/right");
  c.sample_time_ns(1767225600123456789LL);
  c.receive_time_ns(1767225601000000000LL);
  c.version(42);
  c.state(msg::CALIBRATION_COMMITTED);
  c.offset_x_ut(12.5f);
  c.offset_y_ut(-3.25f);
  c.offset_z_ut(40.0f);
  c.scale_ratio(1.03f);
  c.scale_ratio_estimated(true);
  c.residual_deg(1.5f);
  c.reference_count(9);
  c.heading_spread_deg(300.0f);
  c.facing_offset_deg(-4.5f);
  c.fitter("offset_fit");
  c.reason("committed: 9 refs");
  std::string error;
  const auto back = calibration_from_json(nlohmann::json::parse(calibration_to_json(c).dump()), &error);
  ASSERT_TRUE(back) << error;
  EXPECT_EQ(*back, c);
  nlohmann::json bad = calibration_to_json(c);
  bad["scale_ratio"] = 7.0;
  EXPECT_FALSE(calibration_from_json(bad, &error));
  EXPECT_NE(error.find("scale_ratio"), std::string::npos);
  bad = calibration_to_json(c);
  bad.erase("version");
  EXPECT_FALSE(calibration_from_json(bad, &error));
  bad = calibration_to_json(c);
  bad["device_id"] = "../../etc";
  EXPECT_FALSE(calibration_from_json(bad, &error));
}

TEST(ReferenceJson, RoundTrips) {
  Reference r;
  r.candidate_id = 17;
  r.sample_time_ns = 1767225600000000001LL;
  r.phone_heading_deg = 359.5;
  r.field_ut = {1.5, -2.25, 40.125};
  r.up = Eigen::Vector3d(0.1, 0.2, 0.97).normalized();
  r.sample_count = 33;
  r.radio_active = true;
  std::string error;
  const auto back = reference_from_json(nlohmann::json::parse(reference_to_json(r).dump()), &error);
  ASSERT_TRUE(back) << error;
  EXPECT_EQ(back->candidate_id, 17u);
  EXPECT_EQ(back->sample_time_ns, r.sample_time_ns);
  EXPECT_EQ(back->field_ut, r.field_ut);
  EXPECT_LT((back->up - r.up).norm(), 1e-15);
  EXPECT_TRUE(back->radio_active);
}

TEST(StateFiles, NamesEscapeEverythingButPlainCharacters) {
  EXPECT_EQ(state_file_name("u0/left"), "u0%2Fleft.json");
  EXPECT_EQ(state_file_name("../x/left"), "%2E.%2Fx%2Fleft.json");  // no leading dot, no '/'
  EXPECT_EQ(state_file_name("a b/right"), "a%20b%2Fright.json");
}

TEST(StateFiles, AtomicWriteReplacesAndLeavesNoTemporary) {
  const std::string dir = synthetic::make_temp_dir("fit_common_test");
  const std::string sub = dir + "/a/b";
  EXPECT_EQ(atomic_write_file(sub, "x.json", "one"), "");
  EXPECT_EQ(atomic_write_file(sub, "x.json", "two"), "");
  std::ifstream in(sub + "/x.json");
  std::string text;
  std::getline(in, text);
  EXPECT_EQ(text, "two");
  EXPECT_FALSE(std::filesystem::exists(sub + "/x.json.tmp"));
  EXPECT_NE(atomic_write_file("/proc/earmag_nope", "x.json", "z"), "");
  std::filesystem::remove_all(dir);
}

TEST(ExpectedField, WmmAtCambridgeAndDecimalYears) {
  EXPECT_NEAR(domain::decimal_year_from_unix_ns(1767225600000000000LL), 2026.0, 1e-12);          // 2026-01-01
  EXPECT_NEAR(domain::decimal_year_from_unix_ns(1767225600000000000LL + 43200000000000LL), 2026.0 + 0.5 / 365, 1e-9);
  auto f = domain::wmm_field(domain::FieldSource{}, 1767225600000000000LL);
  ASSERT_TRUE(f);
  // docs/simulation.md: H 19.17 µT, Z 45.43 µT, F 49.31 µT.
  EXPECT_NEAR(f->horizontal_ut, 19.17, 0.01);
  EXPECT_NEAR(f->down_ut, 45.43, 0.01);
  EXPECT_NEAR(f->total_ut, 49.31, 0.01);
  EXPECT_FALSE(domain::wmm_field(domain::FieldSource{}, 2208988800000000000LL));  // 2040
}

TEST(CheckReference, AcceptsAGoodOneAndNormalisesGravity) {
  synthetic::Generator g(synthetic::Bud{}, synthetic::EarthField{}, synthetic::Noise{}, 2);
  const Reference r = g.reference({10, 5, 5}, 0, 1767225600000000000LL, 9);
  const CheckedReference c = check_reference(synthetic::to_message(r), ReferenceLimits{});
  ASSERT_TRUE(c.reference);
  EXPECT_EQ(c.reject, nullptr);
  EXPECT_NEAR(c.reference->up.norm(), 1.0, 1e-12);
  EXPECT_EQ(c.reference->candidate_id, 9u);
}

}  // namespace
}  // namespace earmag::fit
