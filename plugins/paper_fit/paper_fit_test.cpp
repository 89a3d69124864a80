// paper_fit: eq. (2) solved exactly as the paper states it, checked against
// closed forms on level data, and its minimal state machine.
#include "paper_fit_stage.h"
#include "synthetic_references.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <map>

namespace earmag::paper_fit {
namespace {

using fit::synthetic::Bud;
using fit::synthetic::EarthField;
using fit::synthetic::Generator;
using fit::synthetic::Noise;
using fit::synthetic::to_message;

// A level bud with no mounting: the paper's setting, where eq. (2) is exact.
Bud level_bud() {
  Bud b;
  b.offset_ut = {-14.0, 27.0, 33.0};
  b.mount_yaw_deg = 0;
  b.mount_pitch_deg = 0;
  b.mount_roll_deg = 0;
  return b;
}

Noise quiet() {
  Noise n;
  n.phone_heading_deg = 0;
  n.mag_ut = 0;
  n.gravity_mps2 = 0;
  return n;
}

TEST(PaperLinearFit, TwoReferencesIntersectTheirLines) {
  // The offset lies on the line through each raw reading along its heading:
  // o = p1 + t1 d1 = p2 + t2 d2, solved by Cramer's rule.
  const Eigen::Vector2d p1(20.0, 5.0), p2(-3.0, 40.0);
  const double h1 = 30.0, h2 = 200.0;
  const Eigen::Vector2d d1(std::cos(h1 * M_PI / 180), std::sin(h1 * M_PI / 180));
  const Eigen::Vector2d d2(std::cos(h2 * M_PI / 180), std::sin(h2 * M_PI / 180));
  const double det = d1.x() * (-d2.y()) - (-d2.x()) * d1.y();
  const Eigen::Vector2d rhs = p2 - p1;
  const double t1 = (rhs.x() * (-d2.y()) - (-d2.x()) * rhs.y()) / det;
  const Eigen::Vector2d expected = p1 + t1 * d1;

  const fit::LinearFit f = fit::paper_linear_fit({p1, p2}, {h1, h2});
  ASSERT_TRUE(f.ok);
  EXPECT_NEAR(f.offset_ut.x(), expected.x(), 1e-9);
  EXPECT_NEAR(f.offset_ut.y(), expected.y(), 1e-9);
  EXPECT_EQ(f.offset_ut.z(), 0.0);
}

TEST(PaperLinearFit, MatchesTheNormalEquationsOnNoisyLevelData) {
  Noise n;
  n.phone_heading_deg = 2.0;
  n.mag_ut = 0.3;
  Generator g(level_bud(), EarthField{}, n, 3);
  const auto refs = g.references(7, 10, 300, 0);
  std::vector<Eigen::Vector2d> xy;
  std::vector<double> h;
  // Σ aᵀa and Σ aᵀb of the rows a = (sin h, −cos h), b = x sin h − y cos h.
  double s11 = 0, s12 = 0, s22 = 0, b1 = 0, b2 = 0;
  for (const auto& r : refs) {
    xy.emplace_back(r.field_ut.x(), r.field_ut.y());
    h.push_back(r.phone_heading_deg);
    const double s = std::sin(r.phone_heading_deg * M_PI / 180), c = std::cos(r.phone_heading_deg * M_PI / 180);
    const double b = r.field_ut.x() * s - r.field_ut.y() * c;
    s11 += s * s;
    s12 += -s * c;
    s22 += c * c;
    b1 += s * b;
    b2 += -c * b;
  }
  const double det = s11 * s22 - s12 * s12;
  const double ox = (b1 * s22 - s12 * b2) / det, oy = (s11 * b2 - s12 * b1) / det;
  const fit::LinearFit f = fit::paper_linear_fit(xy, h);
  ASSERT_TRUE(f.ok);
  EXPECT_NEAR(f.offset_ut.x(), ox, 1e-9);
  EXPECT_NEAR(f.offset_ut.y(), oy, 1e-9);
  // And, noise aside, they are the offsets.
  EXPECT_NEAR(ox, level_bud().offset_ut.x(), 1.5);
  EXPECT_NEAR(oy, level_bud().offset_ut.y(), 1.5);
}

TEST(PaperLinearFit, ExactOnNoiseFreeLevelDataAndRefusesParallelLines) {
  Generator g(level_bud(), EarthField{}, quiet(), 4);
  const auto refs = g.references(5, 0, 250, 0);
  std::vector<Eigen::Vector2d> xy;
  std::vector<double> h;
  for (const auto& r : refs) {
    xy.emplace_back(r.field_ut.x(), r.field_ut.y());
    h.push_back(r.phone_heading_deg);
  }
  const fit::LinearFit f = fit::paper_linear_fit(xy, h);
  ASSERT_TRUE(f.ok);
  EXPECT_NEAR(f.offset_ut.x(), -14.0, 1e-6);
  EXPECT_NEAR(f.offset_ut.y(), 27.0, 1e-6);
  // Two readings at one heading: parallel lines, no intersection.
  EXPECT_FALSE(fit::paper_linear_fit({xy[0], xy[0] + Eigen::Vector2d(3, 3 * std::tan(h[0] * M_PI / 180))},
                                     {h[0], h[0]})
                   .ok);
  EXPECT_FALSE(fit::paper_linear_fit({xy[0]}, {h[0]}).ok);
}

class PaperStageTest : public ::testing::Test {
 protected:
  std::unique_ptr<PaperFitStage> make(StageOptions o = StageOptions{}) {
    return std::make_unique<PaperFitStage>(o, [this](const char* r) { ++rejects_[r]; }, [](const std::string&) {});
  }
  std::vector<msg::Calibration> feed(PaperFitStage& s, const std::vector<fit::Reference>& refs) {
    std::vector<msg::Calibration> all;
    for (const auto& r : refs) {
      auto out = s.on_reference(to_message(r), r.sample_time_ns + 1'000'000'000LL);
      all.insert(all.end(), out.begin(), out.end());
    }
    return all;
  }
  std::map<std::string, int> rejects_;
};

TEST_F(PaperStageTest, CommitsFromTwoLevelReferences) {
  auto stage = make();
  Generator g(level_bud(), EarthField{}, quiet(), 5);
  const auto out = feed(*stage, g.references(2, 40, 120, 0));
  ASSERT_EQ(out.size(), 1u);
  const msg::Calibration& c = out[0];
  EXPECT_EQ(c.state(), msg::CALIBRATION_COMMITTED) << c.reason().to_string();
  EXPECT_EQ(c.fitter().to_string(), "paper_fit");
  EXPECT_EQ(c.version(), 1u);
  EXPECT_NEAR(c.offset_x_ut(), -14.0, 1e-3);
  EXPECT_NEAR(c.offset_y_ut(), 27.0, 1e-3);
  EXPECT_EQ(c.offset_z_ut(), 0.0f);
  EXPECT_EQ(c.scale_ratio(), 1.0f);
  EXPECT_FALSE(c.scale_ratio_estimated());
  EXPECT_EQ(c.reference_count(), 2u);
  EXPECT_LT(c.residual_deg(), 1e-3f);
}

TEST_F(PaperStageTest, SanityFailureIsProvisionalThenKeepsTheCommittedOne) {
  auto stage = make();
  Noise n;
  n.phone_heading_deg = 1.0;
  Generator g(level_bud(), EarthField{}, n, 6);
  auto refs = g.references(6, 0, 300, 0);
  // The newest of three references 40° off: eq. (2) spreads the error, and
  // the newest still disagrees beyond 10°.
  auto bad = refs;
  bad[2].phone_heading_deg = domain::wrap_360(bad[2].phone_heading_deg + 40.0);
  auto out = feed(*stage, {bad[0], bad[1], bad[2]});
  ASSERT_EQ(out.size(), 1u);  // two references: exactly solvable, committed
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_COMMITTED);
  EXPECT_EQ(rejects_["sanity_check_failed"], 1);  // the third did not replace it

  // Nothing committed yet (three references before the first fit): PROVISIONAL, with the reason.
  StageOptions o;
  o.min_references = 3;
  auto fresh = make(o);
  out = feed(*fresh, {bad[0], bad[1], bad[2]});
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_PROVISIONAL);
  EXPECT_EQ(out[0].reason().to_string().rfind("sanity check failed", 0), 0u) << out[0].reason().to_string();
  // The truthful third reference commits.
  auto good = make(o);
  out = feed(*good, {refs[0], refs[1], refs[2]});
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_COMMITTED);
}

TEST_F(PaperStageTest, HealthInvalidDropsAndParallelReferencesAreNotSolved) {
  auto stage = make();
  Generator g(level_bud(), EarthField{}, quiet(), 7);
  const auto refs = g.references(3, 0, 200, 0);
  auto out = feed(*stage, refs);
  ASSERT_FALSE(out.empty());
  msg::CalibrationHealth h;
  h.device_id("u0/left");
  h.state(msg::HEALTH_INVALID);
  h.calibration_version(out.back().version());
  h.sample_time_ns(refs.back().sample_time_ns);
  out = stage->on_health(h, refs.back().sample_time_ns);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_DROPPED);
  EXPECT_EQ(stage->reference_count("u0/left"), 0u);

  // Two new references facing the same way: nothing to solve.
  auto a = g.reference({100, 0, 0}, 0, refs.back().sample_time_ns + 60'000'000'000LL, 10);
  auto b = g.reference({100, 0, 0}, 0, refs.back().sample_time_ns + 120'000'000'000LL, 11);
  out = feed(*stage, {a, b});
  EXPECT_TRUE(out.empty());
  EXPECT_EQ(rejects_["fit_not_observable"], 1);

  auto m = to_message(a);
  m.accepted(false);
  EXPECT_TRUE(stage->on_reference(m, a.sample_time_ns).empty());
  EXPECT_EQ(rejects_["reference_not_accepted"], 1);
}

TEST_F(PaperStageTest, CommittedCalibrationSurvivesARestart) {
  const std::string dir = fit::synthetic::make_temp_dir("paper_fit_test");
  StageOptions o;
  o.state_dir = dir;
  Generator g(level_bud(), EarthField{}, quiet(), 8);
  msg::Calibration last;
  {
    auto a = make(o);
    last = feed(*a, g.references(3, 0, 200, 0)).back();
  }
  auto b = make(o);
  EXPECT_EQ(b->restore(), 1u);
  ASSERT_EQ(b->in_force().size(), 1u);
  EXPECT_EQ(b->in_force()[0].version(), last.version());
  EXPECT_EQ(b->in_force()[0].offset_y_ut(), last.offset_y_ut());
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace earmag::paper_fit
