// offset_fit's state machine: when it commits, when it refuses and why, what
// the drift monitor's verdicts do, which inputs it rejects, and that its
// persisted state survives restarts and corruption.
#include "offset_fit_stage.h"
#include "synthetic_references.h"

#include <gtest/gtest.h>

#include <algorithm>

#include <filesystem>
#include <fstream>
#include <map>
#include <string>

namespace earmag::offset_fit {
namespace {

namespace fs = std::filesystem;
using fit::synthetic::Bud;
using fit::synthetic::EarthField;
using fit::synthetic::Generator;
using fit::synthetic::Noise;
using fit::synthetic::to_message;

constexpr double kTilt = 8.0;

Bud bud_a() {
  Bud b;
  b.offset_ut = {31.0, -22.0, 17.0};
  b.mount_yaw_deg = 4.0;
  return b;
}

Noise noise_1deg() {
  Noise n;
  n.phone_heading_deg = 1.0;
  return n;
}

// The fit-only regime (no one-reference calibration, four references before
// the first fit): the checks that decide among many references, tested
// without the first-reference path in front of them.
StageOptions fit_only() {
  StageOptions o;
  o.first_reference_provisional = false;
  o.min_references = 4;
  return o;
}

struct TempDir {
  TempDir() : path(fit::synthetic::make_temp_dir("offset_fit_test")) {}
  ~TempDir() { fs::remove_all(path); }
  std::string path;
};

class StageTest : public ::testing::Test {
 protected:
  // Default options: WMM2025 at Cambridge, 2026 — the synthetic field.
  std::unique_ptr<OffsetFitStage> make(StageOptions o = StageOptions{}) {
    return std::make_unique<OffsetFitStage>(
        o, [this](const char* r) { ++rejects_[r]; }, [this](const std::string& m) { warnings_.push_back(m); });
  }
  // Feeds references one by one, the host clock a second after each.
  std::vector<msg::Calibration> feed(OffsetFitStage& s, const std::vector<fit::Reference>& refs) {
    std::vector<msg::Calibration> all;
    for (const auto& r : refs) {
      auto out = s.on_reference(to_message(r), r.sample_time_ns + 1'000'000'000LL);
      all.insert(all.end(), out.begin(), out.end());
    }
    return all;
  }
  static Eigen::Vector3d offsets(const msg::Calibration& c) {
    return {c.offset_x_ut(), c.offset_y_ut(), c.offset_z_ut()};
  }
  static msg::CalibrationHealth health(msg::HealthState st, uint32_t version, int64_t t_ns) {
    msg::CalibrationHealth h;
    h.device_id("u0/left");
    h.state(st);
    h.calibration_version(version);
    h.sample_time_ns(t_ns);
    h.reason("gyro vs mag 25 deg");
    return h;
  }

  std::map<std::string, int> rejects_;
  std::vector<std::string> warnings_;
};

TEST_F(StageTest, CommitsWellSpreadReferencesWithGrowingVersions) {
  auto stage = make();
  Generator g(bud_a(), EarthField{}, noise_1deg(), 11);
  const auto out = feed(*stage, g.references(12, 20, 330, kTilt));
  ASSERT_FALSE(out.empty());
  for (size_t i = 0; i < out.size(); ++i) {
    EXPECT_EQ(out[i].version(), i + 1);
    EXPECT_EQ(out[i].fitter().to_string(), "offset_fit");
    EXPECT_EQ(out[i].device_id().to_string(), "u0/left");
  }
  const msg::Calibration& last = out.back();
  ASSERT_EQ(last.state(), msg::CALIBRATION_COMMITTED) << last.reason().to_string();
  EXPECT_LT((offsets(last) - bud_a().offset_ut).norm(), 1.0);
  EXPECT_NEAR(last.facing_offset_deg(), 4.0, 1.0);
  EXPECT_EQ(last.reference_count(), 12u);
  EXPECT_GT(last.heading_spread_deg(), 300.0f);
  EXPECT_LT(last.residual_deg(), 2.0f);
  EXPECT_GT(last.residual_deg(), 0.0f);
  EXPECT_EQ(last.reason().to_string().rfind("committed:", 0), 0u) << last.reason().to_string();
  // The heading the heading stage will compute is the bud's own.
  domain::FieldCalibration cal{offsets(last), last.scale_ratio()};
  EXPECT_LT(g.max_heading_error_deg(cal, kTilt), 1.5);
  EXPECT_TRUE(rejects_.empty());
}

TEST_F(StageTest, TheFirstReferenceGivesAUsableProvisionalCalibrationWithItsSigma) {
  auto stage = make();
  Bud b = bud_a();
  b.mount_yaw_deg = 0.0;  // one reference cannot see a mounting yaw
  Noise exact;
  exact.phone_heading_deg = 0.0;
  Generator g(b, EarthField{}, exact, 41);
  const auto out = feed(*stage, g.references(1, 40, 0, kTilt));
  ASSERT_EQ(out.size(), 1u);
  const msg::Calibration& c = out[0];
  EXPECT_EQ(c.state(), msg::CALIBRATION_PROVISIONAL);
  EXPECT_TRUE(c.usable());
  EXPECT_EQ(c.reference_count(), 1u);
  EXPECT_EQ(c.reason().to_string().rfind("provisional: one reference", 0), 0u) << c.reason().to_string();
  // Exact inputs (the synthetic field is WMM's): the offsets themselves.
  EXPECT_LT((offsets(c) - b.offset_ut).norm(), 0.5);
  domain::FieldCalibration cal{offsets(c), 1.0};
  EXPECT_LT(g.max_heading_error_deg(cal, kTilt), 1.0);
  // Its sigma holds at least the phone's default 3 deg and the mounting
  // yaw's prior 3 deg, and what a tilt and field error add.
  EXPECT_GT(c.heading_sigma_deg(), std::hypot(3.0, 3.0));
  EXPECT_LT(c.heading_sigma_deg(), 10.0f);
}

TEST_F(StageTest, APhoneReportingAPoorAccuracyGivesAProvisionalCalibrationNoHeadingMayUse) {
  auto stage = make();
  Generator g(bud_a(), EarthField{}, noise_1deg(), 42);
  msg::CalibrationReference m = to_message(g.references(1, 40, 0, kTilt)[0]);
  m.phone_heading_accuracy_deg(15.0f);
  const auto out = stage->on_reference(m, m.sample_time_ns() + 1'000'000'000LL);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_PROVISIONAL);
  EXPECT_FALSE(out[0].usable());
  EXPECT_GT(out[0].heading_sigma_deg(), 15.0f);
  EXPECT_NE(out[0].reason().to_string().find("not usable"), std::string::npos) << out[0].reason().to_string();
}

TEST_F(StageTest, TheSecondAgreeingReferenceCommits) {
  auto stage = make();
  Generator g(bud_a(), EarthField{}, noise_1deg(), 43);
  const auto out = feed(*stage, g.references(2, 30, 120, kTilt));
  ASSERT_EQ(out.size(), 2u) << *stage->last_reason("u0/left");
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_PROVISIONAL);
  EXPECT_TRUE(out[0].usable());
  ASSERT_EQ(out[1].state(), msg::CALIBRATION_COMMITTED) << out[1].reason().to_string();
  EXPECT_TRUE(out[1].usable());
  EXPECT_EQ(out[1].reference_count(), 2u);
  domain::FieldCalibration cal{offsets(out[1]), out[1].scale_ratio()};
  domain::FieldCalibration cal0{offsets(out[0]), out[0].scale_ratio()};
  std::printf("prov %.2f (sigma %.2f) committed %.2f %s\n", g.max_heading_error_deg(cal0, kTilt), out[0].heading_sigma_deg(), g.max_heading_error_deg(cal, kTilt), out[1].reason().to_string().c_str());
  EXPECT_LT(g.max_heading_error_deg(cal, kTilt), 6.0);  // the mounting yaw (4 deg) is barely seen yet
}

TEST_F(StageTest, ABadFirstReferenceIsCaughtByTheSecondAndForgottenAtTheThird) {
  auto stage = make();
  Generator g(bud_a(), EarthField{}, noise_1deg(), 44);
  auto refs = g.references(3, 30, 60, kTilt);
  refs[0].phone_heading_deg = domain::wrap_360(refs[0].phone_heading_deg + 30.0);  // a mild anomaly
  const auto first = feed(*stage, {refs[0]});
  ASSERT_EQ(first.size(), 1u);
  EXPECT_TRUE(first[0].usable());  // nothing can tell yet
  const auto second = feed(*stage, {refs[1]});
  ASSERT_EQ(second.size(), 1u);
  EXPECT_EQ(second[0].state(), msg::CALIBRATION_PROVISIONAL);
  EXPECT_FALSE(second[0].usable()) << second[0].reason().to_string();
  const auto third = feed(*stage, {refs[2]});
  ASSERT_FALSE(third.empty());
  const msg::Calibration& c = third.back();
  ASSERT_EQ(c.state(), msg::CALIBRATION_COMMITTED) << c.reason().to_string();
  EXPECT_EQ(c.reference_count(), 2u);  // the bad one forgotten
  EXPECT_EQ(rejects_["references_outdated_by_disagreement"], 1);
  domain::FieldCalibration cal{offsets(c), c.scale_ratio()};
  EXPECT_LT(g.max_heading_error_deg(cal, kTilt), 8.0);
}

TEST_F(StageTest, TheDriftMonitorsConfirmationIsNoCommit) {
  // The commit waits for a second reference: a verdict's arrival order
  // against the references differs between hosts, the references' does not
  // (lockstep and three hosts over DDS must commit the same offsets).
  auto stage = make();
  Generator g(bud_a(), EarthField{}, noise_1deg(), 45);
  const auto refs = g.references(1, 40, 0, kTilt);
  const auto first = feed(*stage, refs);
  ASSERT_EQ(first.size(), 1u);
  auto h = health(msg::HEALTH_VALID, first[0].version(), refs[0].sample_time_ns + 20'000'000'000LL);
  h.confirmed(true);
  EXPECT_TRUE(stage->on_health(h, h.sample_time_ns()).empty());
}

TEST_F(StageTest, WhenTwoReferencesDisagreeTheGyroVerdictTellsWhichWasBad) {
  auto stage = make();
  Generator g(bud_a(), EarthField{}, noise_1deg(), 46);
  auto refs = g.references(2, 30, 40, kTilt);
  refs[0].phone_heading_deg = domain::wrap_360(refs[0].phone_heading_deg + 30.0);
  feed(*stage, {refs[0]});
  const auto conflict = feed(*stage, {refs[1]});
  ASSERT_EQ(conflict.size(), 1u);
  ASSERT_FALSE(conflict[0].usable());
  // The drift monitor condemns the withdrawn calibration (the first
  // reference's): that reference goes, the second gives a usable one.
  const auto out = stage->on_health(health(msg::HEALTH_INVALID, conflict[0].version(), refs[1].sample_time_ns + 5'000'000'000LL),
                                    refs[1].sample_time_ns + 5'000'000'000LL);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_DROPPED);
  EXPECT_EQ(out[1].state(), msg::CALIBRATION_PROVISIONAL);
  EXPECT_TRUE(out[1].usable());
  EXPECT_EQ(stage->reference_count("u0/left"), 1u);
  domain::FieldCalibration cal{offsets(out[1]), 1.0};
  EXPECT_LT(g.max_heading_error_deg(cal, kTilt), 8.0);
}

TEST_F(StageTest, WithoutNarrowArcCommitReferencesWithinTenDegreesAreNeverPublished) {
  StageOptions o = fit_only();
  o.narrow_arc_commit = false;
  auto stage = make(o);
  Generator g(bud_a(), EarthField{}, noise_1deg(), 12);
  const auto out = feed(*stage, g.references(12, 200, 10, kTilt));
  // Nothing is published — not even PROVISIONAL: over 10° φ and the offsets trade off.
  EXPECT_TRUE(out.empty());
  EXPECT_EQ(rejects_["fit_not_observable"], static_cast<int>(12 - o.min_references + 1));  // every fit
  EXPECT_EQ(stage->last_reason("u0/left")->rfind("not observable: heading span", 0), 0u)
      << *stage->last_reason("u0/left");
  EXPECT_EQ(stage->reference_count("u0/left"), 12u);
  // The same references plus a few facing elsewhere commit.
  const auto more = feed(*stage, g.references(6, 260, 150, kTilt, 1767225600000000000LL + 3600'000'000'000LL));
  ASSERT_FALSE(more.empty());
  EXPECT_EQ(more.back().state(), msg::CALIBRATION_COMMITTED) << more.back().reason().to_string();
}

TEST_F(StageTest, ANarrowArcCommitsTheFacingDirectionAndAWideArcThenSeparatesTheMountingYaw) {
  auto stage = make();
  Generator g(bud_a(), EarthField{}, noise_1deg(), 12);
  const auto out = feed(*stage, g.references(12, 200, 10, kTilt));
  ASSERT_FALSE(out.empty()) << *stage->last_reason("u0/left");
  const msg::Calibration& narrow = out.back();
  ASSERT_EQ(narrow.state(), msg::CALIBRATION_COMMITTED) << narrow.reason().to_string();
  EXPECT_NE(narrow.reason().to_string().find("narrow arc"), std::string::npos) << narrow.reason().to_string();
  // φ held at its prior (0): the offsets carry the 4° mounting yaw ...
  EXPECT_NEAR(narrow.facing_offset_deg(), 0.0, 1e-6);
  const domain::FieldCalibration cal{offsets(narrow), narrow.scale_ratio()};
  // ... so the facing direction is right over the references' arc and within
  // ~2|φ|·sin(Δ/2) (+ noise) a quarter turn away, while the bud's own heading
  // is off by about the mounting yaw.
  EXPECT_LT(g.max_facing_error_deg(cal, 0.0, kTilt, 195, 215), 2.0);
  EXPECT_LT(g.max_facing_error_deg(cal, 0.0, kTilt, 280, 300), 7.0);
  EXPECT_GT(g.max_heading_error_deg(cal, kTilt), 2.5);
  EXPECT_GE(out.size(), 4u);  // refitted and committed again as the narrow references came
  // References over a wide arc separate φ and replace the narrow fit.
  const auto more = feed(*stage, g.references(6, 260, 150, kTilt, 1767225600000000000LL + 3600'000'000'000LL));
  ASSERT_FALSE(more.empty());
  const msg::Calibration& wide = more.back();
  ASSERT_EQ(wide.state(), msg::CALIBRATION_COMMITTED) << wide.reason().to_string();
  EXPECT_EQ(wide.reason().to_string().find("narrow arc"), std::string::npos) << wide.reason().to_string();
  EXPECT_NEAR(wide.facing_offset_deg(), 4.0, 1.5);
  EXPECT_LT((offsets(wide) - bud_a().offset_ut).norm(), 1.5);
}

TEST_F(StageTest, SanityCheckFailureBlocksTheCommit) {
  StageOptions o = fit_only();
  o.min_references = 10;  // one fit, with the bad reference newest
  auto stage = make(o);
  Generator g(bud_a(), EarthField{}, noise_1deg(), 13);
  auto refs = g.references(10, 0, 330, kTilt);
  refs.back().phone_heading_deg = domain::wrap_360(refs.back().phone_heading_deg + 25.0);
  const auto out = feed(*stage, refs);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_PROVISIONAL);
  EXPECT_EQ(out[0].reason().to_string().rfind("sanity check failed", 0), 0u) << out[0].reason().to_string();

  // The same references with a truthful newest one commit: the check, not
  // the data, made the difference.
  auto good = make(o);
  Generator g2(bud_a(), EarthField{}, noise_1deg(), 13);
  const auto out2 = feed(*good, g2.references(10, 0, 330, kTilt));
  ASSERT_EQ(out2.size(), 1u);
  EXPECT_EQ(out2[0].state(), msg::CALIBRATION_COMMITTED) << out2[0].reason().to_string();
}

TEST_F(StageTest, RobustToOneOutlierReferenceInTheMiddle) {
  auto stage = make();
  Generator g(bud_a(), EarthField{}, noise_1deg(), 14);
  auto refs = g.references(12, 0, 330, kTilt);
  refs[6].phone_heading_deg = domain::wrap_360(refs[6].phone_heading_deg - 40.0);
  const auto out = feed(*stage, refs);
  ASSERT_FALSE(out.empty());
  const msg::Calibration& last = out.back();
  ASSERT_EQ(last.state(), msg::CALIBRATION_COMMITTED) << last.reason().to_string();
  EXPECT_LT((offsets(last) - bud_a().offset_ut).norm(), 1.5);
  EXPECT_LT(last.residual_deg(), 2.5f);
  EXPECT_NE(last.reason().to_string().find("1 outl"), std::string::npos) << last.reason().to_string();
}

// A committed calibration survives one disagreeing reference (kept, counted:
// the newest misses the sanity check, or bends the fit so that old ones
// become outliers) but not two in a row: the offsets moved (buds back from
// the case), so it is dropped, the old references are forgotten and fitting
// starts again.
// A calibration from a few references, then the offsets move: a refit of
// the old references with one new one could bend to pass its checks, right
// for neither. The calibration in force being far off at the new reference
// is a failed check instead, and the second in a row drops it.
TEST_F(StageTest, ANewReferenceTheCalibrationInForceMissesIsNotBlendedIn) {
  auto stage = make();
  Generator before(bud_a(), EarthField{}, noise_1deg(), 34);
  auto out = feed(*stage, before.references(4, 0, 240, kTilt));
  ASSERT_FALSE(out.empty());
  ASSERT_EQ(out.back().state(), msg::CALIBRATION_COMMITTED) << out.back().reason().to_string();
  const uint32_t version = out.back().version();
  Bud moved = bud_a();
  moved.offset_ut += Eigen::Vector3d(0.0, 3.5, 0.0);  // about 10 deg at these headings
  Generator after(moved, EarthField{}, noise_1deg(), 35);
  auto fresh = after.references(2, 350, 10, kTilt, 1767225600000000000LL + 3600'000'000'000LL);
  for (auto& r : fresh) r.candidate_id += 100;
  rejects_.clear();
  out = feed(*stage, {fresh[0]});
  EXPECT_TRUE(out.empty()) << out.back().reason().to_string();
  ASSERT_NE(stage->last_reason("u0/left"), nullptr);
  EXPECT_NE(stage->last_reason("u0/left")->find("calibration in force is"), std::string::npos)
      << *stage->last_reason("u0/left");
  EXPECT_EQ(rejects_["sanity_check_failed"], 1);
  out = feed(*stage, {fresh[1]});
  ASSERT_FALSE(out.empty());
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_DROPPED);
  EXPECT_EQ(out[0].version(), version + 1);
  EXPECT_EQ(stage->reference_count("u0/left"), 2u);
}

TEST_F(StageTest, SanityFailuresInARowDropACommittedCalibration) {
  auto stage = make();
  Generator before(bud_a(), EarthField{}, noise_1deg(), 15);
  auto out = feed(*stage, before.references(12, 0, 330, kTilt));
  ASSERT_EQ(out.back().state(), msg::CALIBRATION_COMMITTED);
  const uint32_t committed_version = out.back().version();

  Bud moved = bud_a();
  moved.offset_ut += Eigen::Vector3d(18.0, -12.0, 5.0);
  Generator after(moved, EarthField{}, noise_1deg(), 16);
  auto fresh = after.references(14, 40, 320, kTilt, 1767225600000000000LL + 3600'000'000'000LL);
  for (auto& r : fresh) r.candidate_id += 100;
  // Fed one at a time: nothing is published (the committed calibration
  // stays in force) until failures in a row drop it.
  size_t fed = 0;
  out.clear();
  rejects_.clear();
  while (out.empty() && fed < 4) out = feed(*stage, {fresh[fed++]});
  ASSERT_GE(out.size(), 1u);
  EXPECT_EQ(fed, 2u);
  EXPECT_EQ(rejects_["sanity_check_failed"] + rejects_["fit_residual_too_large"], 2);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_DROPPED);
  EXPECT_EQ(out[0].version(), committed_version + 1);
  EXPECT_NE(out[0].reason().to_string().find("2 failed checks in a row"), std::string::npos)
      << out[0].reason().to_string();
  // Only the references that disagreed are kept; two that agree are a
  // calibration again at once.
  EXPECT_EQ(stage->reference_count("u0/left"), 2u);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[1].state(), msg::CALIBRATION_COMMITTED) << out[1].reason().to_string();
  EXPECT_LT(after.max_heading_error_deg(domain::FieldCalibration{offsets(out[1]), 1.0}, kTilt), 8.0);

  out = feed(*stage, std::vector<fit::Reference>(fresh.begin() + static_cast<std::ptrdiff_t>(fed), fresh.end()));
  ASSERT_FALSE(out.empty());
  ASSERT_EQ(out.back().state(), msg::CALIBRATION_COMMITTED) << out.back().reason().to_string();
  EXPECT_LT((offsets(out.back()) - moved.offset_ut).norm(), 1.5);
}

TEST_F(StageTest, ARadioVerdictKeepsTheCalibrationAndItsReferences) {
  auto stage = make();
  Generator g(bud_a(), EarthField{}, noise_1deg(), 17);
  const auto refs = g.references(12, 0, 340, kTilt);
  auto out = feed(*stage, refs);
  ASSERT_EQ(out.back().state(), msg::CALIBRATION_COMMITTED);
  auto h = health(msg::HEALTH_INVALID, out.back().version(), refs.back().sample_time_ns);
  h.cause(msg::HEALTH_CAUSE_RADIO);
  EXPECT_TRUE(stage->on_health(h, refs.back().sample_time_ns + 2'000'000'000LL).empty());
  EXPECT_EQ(rejects_["health_radio_transient"], 1);
  EXPECT_EQ(stage->reference_count("u0/left"), 12u);
  // The same verdict for a gyro cause drops.
  h.cause(msg::HEALTH_CAUSE_GYRO);
  out = stage->on_health(h, refs.back().sample_time_ns + 2'000'000'000LL);
  ASSERT_FALSE(out.empty());
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_DROPPED);
}

// Before any calibration: the drift monitor's gap verdict (version 0, the
// bud was in its case) outdates what was collected; a phone or gyro verdict
// against nothing does not.
TEST_F(StageTest, AGapBeforeAnyCalibrationOutdatesTheReferencesCollected) {
  StageOptions o = fit_only();
  o.min_references = 20;  // never fit here: only what is kept matters
  auto stage = make(o);
  Generator g(bud_a(), EarthField{}, noise_1deg(), 29);
  const auto refs = g.references(6, 0, 340, kTilt);
  feed(*stage, std::vector<fit::Reference>(refs.begin(), refs.begin() + 4));
  auto h = health(msg::HEALTH_INVALID, 0, refs[3].sample_time_ns + 1'000'000'000LL);
  h.cause(msg::HEALTH_CAUSE_PHONE);
  stage->on_health(h, h.sample_time_ns());
  EXPECT_EQ(stage->reference_count("u0/left"), 4u);
  h.cause(msg::HEALTH_CAUSE_GAP);
  EXPECT_TRUE(stage->on_health(h, h.sample_time_ns()).empty());
  EXPECT_EQ(stage->reference_count("u0/left"), 0u);
  EXPECT_EQ(rejects_["references_outdated_by_health"], 1);
  feed(*stage, std::vector<fit::Reference>(refs.begin() + 4, refs.end()));
  EXPECT_EQ(stage->reference_count("u0/left"), 2u);
}

// References from two sets of offsets (a bud re-magnetised unseen, before
// any calibration): together they fail the checks, the newest ones that
// agree are committed, and the older ones are forgotten.
TEST_F(StageTest, DisagreeingOlderReferencesAreForgottenBeforeAFirstCommit) {
  auto stage = make(fit_only());
  Bud before = bud_a(), after = bud_a();
  after.offset_ut += Eigen::Vector3d(14.0, -10.0, 6.0);
  Generator old_g(before, EarthField{}, noise_1deg(), 30), new_g(after, EarthField{}, noise_1deg(), 31);
  std::vector<fit::Reference> refs;
  const int64_t t0 = 1767225600000000000LL;
  for (const auto& r : old_g.references(2, 0, 200, kTilt, t0)) refs.push_back(r);
  // Too few to commit alone, the old ones stay; then the offsets move.
  for (const auto& r : new_g.references(6, 30, 300, kTilt, t0 + 600'000'000'000LL)) refs.push_back(r);
  for (size_t i = 0; i < refs.size(); ++i) refs[i].candidate_id = i + 1;
  const auto out = feed(*stage, refs);
  ASSERT_FALSE(out.empty());
  EXPECT_EQ(out.back().state(), msg::CALIBRATION_COMMITTED) << out.back().reason().to_string();
  EXPECT_LT((offsets(out.back()) - after.offset_ut).norm(), 1.5) << out.back().reason().to_string();
  EXPECT_GT(rejects_["references_outdated_by_disagreement"], 0);
  EXPECT_LE(stage->reference_count("u0/left"), 6u);
  EXPECT_TRUE(std::any_of(out.begin(), out.end(), [](const msg::Calibration& c) {
    return c.reason().to_string().find("older references disagreed and were forgotten") != std::string::npos;
  }));
  for (const auto& c : out) {  // nothing mixing the two was ever committed
    if (c.state() == msg::CALIBRATION_COMMITTED) {
      EXPECT_LT((offsets(c) - after.offset_ut).norm(), 2.5) << c.reason().to_string();
    }
  }
}

// An offset that moved along z turns headings at a small tilt hardly at all,
// so a few references either side of the move fit the headings well; the
// field they calibrate to (|B| and its vertical component) does not agree.
TEST_F(StageTest, ReferencesThatDisagreeOnTheFieldAreNotOneCalibration) {
  auto stage = make(fit_only());
  Bud before = bud_a(), after = bud_a();
  after.offset_ut.z() += 9.0;
  Generator old_g(before, EarthField{}, noise_1deg(), 32), new_g(after, EarthField{}, noise_1deg(), 33);
  const int64_t t0 = 1767225600000000000LL;
  std::vector<fit::Reference> refs = old_g.references(2, 0, 150, kTilt, t0);
  for (const auto& r : new_g.references(4, 180, 150, kTilt, t0 + 300'000'000'000LL)) refs.push_back(r);
  for (size_t i = 0; i < refs.size(); ++i) refs[i].candidate_id = i + 1;
  const auto mixed = feed(*stage, std::vector<fit::Reference>(refs.begin(), refs.begin() + 5));
  for (const auto& c : mixed) EXPECT_NE(c.state(), msg::CALIBRATION_COMMITTED) << c.reason().to_string();
  ASSERT_NE(stage->last_reason("u0/left"), nullptr);
  EXPECT_NE(stage->last_reason("u0/left")->find("disagree on the field"), std::string::npos)
      << *stage->last_reason("u0/left");
  ASSERT_FALSE(mixed.empty());  // published as PROVISIONAL, with the reason, for the operator
  EXPECT_EQ(mixed.back().state(), msg::CALIBRATION_PROVISIONAL);
  // A fourth reference under the new offsets: those four are one calibration.
  const auto out = feed(*stage, {refs[5]});
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_COMMITTED) << out[0].reason().to_string();
  EXPECT_LT((offsets(out[0]) - after.offset_ut).norm(), 2.0) << out[0].reason().to_string();
  EXPECT_EQ(stage->reference_count("u0/left"), 4u);
}

// Near the magnetic equator the field is nearly horizontal: neither the
// magnitude nor a few degrees of tilt say much about z, but the Earth's
// vertical component (WMM's, here 9 uT up) pins it, so the fit commits with z.
TEST_F(StageTest, NearTheMagneticEquatorTheVerticalComponentPinsZ) {
  StageOptions o;
  o.field_source.location = {1.35, 103.82, 0.0};  // Singapore: H 41.1 uT, Z -9.3 uT
  auto stage = make(o);
  EarthField singapore;
  singapore.horizontal_ut = 41.05;
  singapore.down_ut = -9.28;
  Bud b = bud_a();
  b.offset_ut.z() = -30.0;
  Generator g(b, singapore, noise_1deg(), 36);
  const auto out = feed(*stage, g.references(10, 0, 300, kTilt));
  ASSERT_FALSE(out.empty());
  EXPECT_EQ(out.back().state(), msg::CALIBRATION_COMMITTED) << out.back().reason().to_string();
  EXPECT_NE(out.back().reason().to_string().find("fit xy,z"), std::string::npos) << out.back().reason().to_string();
  EXPECT_LT((offsets(out.back()) - b.offset_ut).norm(), 2.0) << out.back().reason().to_string();
}

TEST_F(StageTest, AVerdictAgainstADroppedCalibrationStillOutdatesOlderReferences) {
  StageOptions o = fit_only();
  o.min_references = 20;  // never refit here: only what is kept matters
  auto stage = make(o);
  Generator g(bud_a(), EarthField{}, noise_1deg(), 19);
  const auto refs = g.references(12, 0, 340, kTilt);
  feed(*stage, std::vector<fit::Reference>(refs.begin(), refs.begin() + 6));
  EXPECT_EQ(stage->reference_count("u0/left"), 6u);
  // No calibration in force at all: a verdict changes nothing.
  auto h = health(msg::HEALTH_INVALID, 1, refs[3].sample_time_ns);
  h.cause(msg::HEALTH_CAUSE_JUMP);
  EXPECT_TRUE(stage->on_health(h, refs[5].sample_time_ns).empty());
  EXPECT_EQ(stage->reference_count("u0/left"), 6u);

  // With a committed calibration: INVALID drops it (a new, DROPPED version).
  o.min_references = 3;
  stage = make(o);
  auto out = feed(*stage, std::vector<fit::Reference>(refs.begin(), refs.begin() + 8));
  ASSERT_EQ(out.back().state(), msg::CALIBRATION_COMMITTED);
  h = health(msg::HEALTH_INVALID, out.back().version(), refs[7].sample_time_ns);
  h.cause(msg::HEALTH_CAUSE_MAGNITUDE);
  out = stage->on_health(h, refs[7].sample_time_ns + 1'000'000'000LL);
  ASSERT_FALSE(out.empty());
  ASSERT_EQ(out[0].state(), msg::CALIBRATION_DROPPED);
  const uint32_t dropped = out[0].version();
  EXPECT_EQ(stage->reference_count("u0/left"), 0u);
  // Two references while nothing is in force (too few to refit) ...
  feed(*stage, std::vector<fit::Reference>(refs.begin() + 8, refs.begin() + 10));
  ASSERT_EQ(stage->reference_count("u0/left"), 2u);
  // ... then the offsets move again: those two describe offsets that are gone.
  h = health(msg::HEALTH_INVALID, dropped, refs[9].sample_time_ns);
  h.cause(msg::HEALTH_CAUSE_JUMP);
  EXPECT_TRUE(stage->on_health(h, refs[9].sample_time_ns + 1'000'000'000LL).empty());
  EXPECT_EQ(stage->reference_count("u0/left"), 0u);
  EXPECT_EQ(rejects_["references_outdated_by_health"], 1);
  // A radio verdict never does.
  feed(*stage, std::vector<fit::Reference>(refs.begin() + 10, refs.begin() + 12));
  h = health(msg::HEALTH_INVALID, dropped, refs[11].sample_time_ns);
  h.cause(msg::HEALTH_CAUSE_RADIO);
  stage->on_health(h, refs[11].sample_time_ns + 1'000'000'000LL);
  EXPECT_EQ(stage->reference_count("u0/left"), 2u);
}

TEST_F(StageTest, HealthInvalidDropsForgetsOlderReferencesAndRefits) {
  auto stage = make();
  Generator g(bud_a(), EarthField{}, noise_1deg(), 17);
  const auto refs = g.references(16, 0, 340, kTilt);
  auto out = feed(*stage, refs);
  ASSERT_EQ(out.back().state(), msg::CALIBRATION_COMMITTED);
  const msg::Calibration in_force = out.back();
  const uint32_t v = in_force.version();
  const int64_t now = refs.back().sample_time_ns + 2'000'000'000LL;

  // A verdict on an older version is stale: nothing happens.
  EXPECT_TRUE(stage->on_health(health(msg::HEALTH_INVALID, v - 1, refs[8].sample_time_ns), now).empty());
  EXPECT_EQ(rejects_["health_stale_version"], 1);
  // VALID and SUSPECT change nothing.
  EXPECT_TRUE(stage->on_health(health(msg::HEALTH_SUSPECT, v, refs[8].sample_time_ns), now).empty());

  // INVALID judged between references 7 and 8: DROPPED, then a refit from
  // the 8 newer references (they span half the circle: provisional or committed).
  out = stage->on_health(health(msg::HEALTH_INVALID, v, refs[7].sample_time_ns), now);
  ASSERT_GE(out.size(), 1u);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_DROPPED);
  EXPECT_EQ(out[0].version(), v + 1);
  EXPECT_NE(out[0].reason().to_string().find("health invalid: gyro vs mag 25 deg"), std::string::npos);
  EXPECT_EQ(offsets(out[0]), offsets(in_force));  // what was withdrawn, for the operator
  EXPECT_EQ(stage->reference_count("u0/left"), 8u);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[1].version(), v + 2);
  EXPECT_NE(out[1].state(), msg::CALIBRATION_DROPPED);
  EXPECT_EQ(out[1].reference_count(), 8u);

  // A verdict after the newest reference clears them all; a second verdict
  // finds nothing in force to drop.
  auto other = make();
  const auto published = feed(*other, refs);
  ASSERT_FALSE(published.empty());
  const uint32_t other_v = published.back().version();
  // A verdict on a version this fitter never published (a monitor still
  // holding an earlier incarnation's numbering) is not about its calibration.
  EXPECT_TRUE(other->on_health(health(msg::HEALTH_INVALID, other_v + 50, now), now).empty());
  EXPECT_EQ(rejects_["health_stale_version"], 2);
  out = other->on_health(health(msg::HEALTH_INVALID, other_v, now), now);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_DROPPED);
  EXPECT_EQ(other->reference_count("u0/left"), 0u);
  EXPECT_TRUE(other->on_health(health(msg::HEALTH_INVALID, other_v + 1, now), now).empty());
  EXPECT_EQ(rejects_["health_no_calibration"], 1);
}

TEST_F(StageTest, RejectsBadReferencesWithReasons) {
  auto stage = make();
  Generator g(bud_a(), EarthField{}, noise_1deg(), 18);
  const auto refs = g.references(4, 0, 300, kTilt);
  const int64_t now = refs[0].sample_time_ns + 1'000'000'000LL;
  auto base = to_message(refs[0]);

  auto m = base;
  m.accepted(false);
  m.reason(msg::REJECT_LANDSCAPE);
  EXPECT_TRUE(stage->on_reference(m, now).empty());
  m = base;
  m.mean_field_x_ut(std::nanf(""));
  EXPECT_TRUE(stage->on_reference(m, now).empty());
  m = base;
  m.phone_heading_deg(360.0f);
  EXPECT_TRUE(stage->on_reference(m, now).empty());
  m = base;
  m.device_id("u0/middle");
  EXPECT_TRUE(stage->on_reference(m, now).empty());
  m = base;
  m.user_id("u1");
  EXPECT_TRUE(stage->on_reference(m, now).empty());
  m = base;
  m.mean_gravity_x_mps2(0);
  m.mean_gravity_y_mps2(0);
  m.mean_gravity_z_mps2(0.5f);
  EXPECT_TRUE(stage->on_reference(m, now).empty());
  m = base;
  m.mean_gravity_x_mps2(9.8f);  // x axis vertical: no heading
  m.mean_gravity_y_mps2(0);
  m.mean_gravity_z_mps2(0);
  EXPECT_TRUE(stage->on_reference(m, now).empty());
  m = base;
  m.sample_count(0);
  EXPECT_TRUE(stage->on_reference(m, now).empty());
  m = base;
  m.mean_field_y_ut(5000.0f);
  EXPECT_TRUE(stage->on_reference(m, now).empty());
  m = base;
  m.radio_active(true);  // carries the streaming offset
  EXPECT_TRUE(stage->on_reference(m, now).empty());
  // Too old, from the future.
  EXPECT_TRUE(stage->on_reference(base, now + 7 * 3600'000'000'000LL).empty());
  EXPECT_TRUE(stage->on_reference(base, now - 3600'000'000'000LL).empty());

  EXPECT_EQ(stage->reference_count("u0/left"), 0u);
  EXPECT_EQ(stage->on_reference(base, now).size(), 1u);  // accepted: the one-reference calibration
  EXPECT_EQ(stage->reference_count("u0/left"), 1u);
  EXPECT_TRUE(stage->on_reference(base, now).empty());  // same candidate again
  auto older = to_message(refs[1]);
  older.sample_time_ns(base.sample_time_ns() - 1);
  older.candidate_id(77);
  EXPECT_TRUE(stage->on_reference(older, now).empty());
  EXPECT_EQ(stage->reference_count("u0/left"), 1u);

  const std::map<std::string, int> expected = {
      {"reference_not_accepted", 1}, {"reference_not_finite", 1},     {"reference_heading_out_of_range", 1},
      {"bad_device_id", 1},          {"user_mismatch", 1},            {"reference_gravity_implausible", 1},
      {"reference_degenerate_tilt", 1}, {"reference_no_samples", 1},  {"reference_field_out_of_range", 1},
      {"reference_stale", 1},        {"reference_time_implausible", 1}, {"reference_duplicate", 1},
      {"reference_time_backwards", 1}, {"reference_radio_active", 1}};
  EXPECT_EQ(rejects_, expected);
}

TEST_F(StageTest, EvictionKeepsHeadingDiversityAndAgeingForgets) {
  StageOptions o;
  o.max_references = 6;
  auto stage = make(o);
  Generator g(bud_a(), EarthField{}, noise_1deg(), 19);
  std::vector<fit::Reference> refs;
  const int64_t t0 = 1767225600000000000LL;
  int k = 0;
  auto add = [&](double h) {
    refs.push_back(g.reference({h, 0, 0}, 0, t0 + k * 60'000'000'000LL, static_cast<uint64_t>(k + 1)));
    ++k;
  };
  for (double h : {0.0, 90.0, 180.0, 270.0}) add(h);
  for (int i = 0; i < 10; ++i) add(45.0 + i);
  const auto out = feed(*stage, refs);
  EXPECT_EQ(stage->reference_count("u0/left"), 6u);
  ASSERT_FALSE(out.empty());
  EXPECT_GE(out.back().heading_spread_deg(), 270.0f);  // first-in-first-out would have kept 45..54 only

  // Six hours later everything has aged out but the new one.
  const auto late = g.reference({10, 0, 0}, 0, t0 + 7 * 3600'000'000'000LL, 100);
  stage->on_reference(to_message(late), late.sample_time_ns);
  EXPECT_EQ(stage->reference_count("u0/left"), 1u);
}

// A gateway configured for the wrong place (Madrid's WMM field for data
// taken in Cambridge): the fit's horizontal field contradicts WMM, so the
// magnitude residual is dropped instead of bending z, and the reason says so.
// With every reference at one tilt nothing else determines z, so nothing is
// committed (z = 0 would be a guess that any other tilt shows as heading error).
TEST_F(StageTest, AMagnitudeTheDataContradictIsDropped) {
  StageOptions o = fit_only();
  o.magnitude = MagnitudeSource::kWmm;
  o.field_source.location = {40.4, -3.7, 0.0};  // Madrid: H ≈ 25.6 µT, not this data's 19.2
  auto stage = make(o);
  Generator g(bud_a(), EarthField{}, noise_1deg(), 20);
  EXPECT_TRUE(feed(*stage, g.references(12, 0, 330, kTilt)).empty());
  EXPECT_GT(rejects_["magnitude_distrusted"], 0);
  ASSERT_NE(stage->last_reason("u0/left"), nullptr);
  const std::string why = *stage->last_reason("u0/left");
  EXPECT_NE(why.find(" vs 25."), std::string::npos) << why;
  EXPECT_NE(why.find("z offset not determined"), std::string::npos) << why;
  // References at tilts up to ±30° determine z without the magnitude: committed.
  const auto tilted = feed(*make(o), g.references(12, 0, 330, 30.0));
  ASSERT_FALSE(tilted.empty());
  EXPECT_EQ(tilted.back().state(), msg::CALIBRATION_COMMITTED) << tilted.back().reason().to_string();
  EXPECT_NE(tilted.back().reason().to_string().find(" vs 25."), std::string::npos)
      << tilted.back().reason().to_string();
  // The right place: trusted, no count.
  rejects_.clear();
  auto good = make();
  feed(*good, g.references(12, 0, 330, kTilt));
  EXPECT_EQ(rejects_["magnitude_distrusted"], 0);
  // A fixed magnitude the fit cannot reach is dropped as well.
  StageOptions f = fit_only();
  f.magnitude = MagnitudeSource::kFixed;
  f.expected_field_ut = 15.0;  // below the horizontal field alone
  auto fixed = make(f);
  EXPECT_TRUE(feed(*fixed, g.references(12, 0, 330, kTilt)).empty());
  EXPECT_GT(rejects_["magnitude_distrusted"], 0);
  ASSERT_NE(fixed->last_reason("u0/left"), nullptr);
  EXPECT_NE(fixed->last_reason("u0/left")->find("magnitude off: F"), std::string::npos) << *fixed->last_reason("u0/left");
}

TEST_F(StageTest, PersistenceRoundTripRestoresCalibrationVersionsAndReferences) {
  TempDir dir;
  StageOptions o;
  o.state_dir = dir.path + "/nested/offset_fit";  // created on the first write
  Generator g(bud_a(), EarthField{}, noise_1deg(), 21);
  const auto refs = g.references(13, 0, 330, kTilt);
  msg::Calibration committed;
  {
    auto a = make(o);
    EXPECT_EQ(a->restore(), 0u);
    const auto out = feed(*a, std::vector<fit::Reference>(refs.begin(), refs.end() - 1));
    ASSERT_EQ(out.back().state(), msg::CALIBRATION_COMMITTED);
    committed = out.back();
  }
  const std::string file = o.state_dir + "/u0%2Fleft.json";
  ASSERT_TRUE(fs::exists(file));
  EXPECT_FALSE(fs::exists(file + ".tmp"));
  {
    std::ifstream in(file);
    const auto j = nlohmann::json::parse(in);
    EXPECT_EQ(j["fitter"], "offset_fit");
    EXPECT_EQ(j["calibration"]["state"], "COMMITTED");
    EXPECT_EQ(j["extra"]["references"].size(), 12u);
  }

  auto b = make(o);
  EXPECT_EQ(b->restore(), 1u);
  // Restored as a prior: the same offsets, usable, PROVISIONAL with an
  // inflated sigma, until a reference confirms it.
  const auto again = b->in_force();
  ASSERT_EQ(again.size(), 1u);
  EXPECT_EQ(again[0].version(), committed.version() + 1);
  EXPECT_EQ(again[0].state(), msg::CALIBRATION_PROVISIONAL);
  EXPECT_TRUE(again[0].usable());
  EXPECT_NEAR(again[0].heading_sigma_deg(), std::hypot(committed.residual_deg(), 5.0), 1e-3);
  EXPECT_EQ(again[0].offset_x_ut(), committed.offset_x_ut());
  EXPECT_EQ(again[0].offset_z_ut(), committed.offset_z_ut());
  EXPECT_EQ(again[0].facing_offset_deg(), committed.facing_offset_deg());
  EXPECT_EQ(again[0].reason().to_string().rfind("restored prior", 0), 0u) << again[0].reason().to_string();
  EXPECT_EQ(b->reference_count("u0/left"), 12u);
  // Fitting resumes with the stored references; versions continue; the
  // first agreeing reference confirms the prior.
  const auto next = feed(*b, {refs.back()});
  ASSERT_EQ(next.size(), 1u);
  EXPECT_EQ(next[0].version(), committed.version() + 2);
  EXPECT_EQ(next[0].reference_count(), 13u);
  EXPECT_EQ(next[0].state(), msg::CALIBRATION_COMMITTED);
  EXPECT_TRUE(next[0].usable());

  // A drop survives a restart too: nothing is republished afterwards.
  b->on_health(health(msg::HEALTH_INVALID, next[0].version(), refs.back().sample_time_ns),
               refs.back().sample_time_ns);
  auto c = make(o);
  EXPECT_EQ(c->restore(), 1u);
  EXPECT_TRUE(c->in_force().empty());
  // Nothing went wrong with the files (the first references are counted as not yet observable).
  for (const auto& [name, n] : rejects_) EXPECT_EQ(name.rfind("state_", 0), std::string::npos) << name << " " << n;
}

// kill -9 between an accepted reference and the next publication used to
// lose the reference (the state was written with publications only): in the
// fit-only regime the first three references publish nothing.
TEST_F(StageTest, ReferencesAcceptedWithoutAPublicationSurviveARestart) {
  TempDir dir;
  StageOptions o = fit_only();
  o.state_dir = dir.path;
  Generator g(bud_a(), EarthField{}, noise_1deg(), 22);
  const auto refs = g.references(4, 0, 270, kTilt);
  {
    auto a = make(o);
    EXPECT_TRUE(feed(*a, {refs[0], refs[1], refs[2]}).empty());
  }
  {
    std::ifstream in(dir.path + "/u0%2Fleft.json");
    const auto j = nlohmann::json::parse(in);
    EXPECT_FALSE(j.contains("calibration"));
    EXPECT_EQ(j["device_id"], "u0/left");
    EXPECT_EQ(j["extra"]["references"].size(), 3u);
  }
  auto b = make(o);
  EXPECT_EQ(b->restore(), 1u);
  EXPECT_TRUE(b->in_force().empty());
  EXPECT_EQ(b->reference_count("u0/left"), 3u);
  // The fourth reference commits from all four, version 1: nothing was published before.
  const auto out = feed(*b, {refs[3]});
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].state(), msg::CALIBRATION_COMMITTED);
  EXPECT_EQ(out[0].reference_count(), 4u);
  EXPECT_EQ(out[0].version(), 1u);
  for (const auto& [name, n] : rejects_) EXPECT_EQ(name.rfind("state_", 0), std::string::npos) << name << " " << n;
}

TEST_F(StageTest, ARestoredPriorRefutedByTheFirstReferenceIsNoLongerVouchedFor) {
  TempDir dir;
  StageOptions o;
  o.state_dir = dir.path;
  Generator g(bud_a(), EarthField{}, noise_1deg(), 31);
  {
    auto a = make(o);
    ASSERT_EQ(feed(*a, g.references(8, 0, 330, kTilt)).back().state(), msg::CALIBRATION_COMMITTED);
  }
  // Down for a while; back from the case with offsets 25 uT away.
  Bud moved = bud_a();
  moved.offset_ut += Eigen::Vector3d(25.0, 0.0, 0.0);
  Generator after(moved, EarthField{}, noise_1deg(), 32);
  const auto fresh = after.references(2, 10, 90, kTilt, 1767225600000000000LL + 3600'000'000'000LL);
  auto b = make(o);
  ASSERT_EQ(b->restore(), 1u);
  ASSERT_TRUE(b->in_force().at(0).usable());
  const auto first = feed(*b, {fresh[0]});
  ASSERT_FALSE(first.empty());
  EXPECT_FALSE(first.back().usable()) << first.back().reason().to_string();
  EXPECT_NE(first.back().state(), msg::CALIBRATION_COMMITTED);
  // The second new reference agrees with the first: committed from the two.
  const auto second = feed(*b, {fresh[1]});
  ASSERT_FALSE(second.empty());
  EXPECT_EQ(second.back().state(), msg::CALIBRATION_COMMITTED) << second.back().reason().to_string();
  EXPECT_EQ(second.back().reference_count(), 2u);
  domain::FieldCalibration cal{offsets(second.back()), second.back().scale_ratio()};
  EXPECT_LT(after.max_heading_error_deg(cal, kTilt), 6.0);
}

TEST_F(StageTest, CorruptStateFilesAreLoggedCountedAndSkipped) {
  TempDir dir;
  StageOptions o;
  o.state_dir = dir.path;
  Generator g(bud_a(), EarthField{}, noise_1deg(), 22);
  {
    auto a = make(o);
    ASSERT_EQ(feed(*a, g.references(12, 0, 330, kTilt)).back().state(), msg::CALIBRATION_COMMITTED);
  }
  std::ifstream in(dir.path + "/u0%2Fleft.json");
  const nlohmann::json good = nlohmann::json::parse(in);
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir.path + "/" + name) << text;
  };
  write("u1%2Fleft.json", "{{{ not json");
  write("u2%2Fleft.json", "[1, 2, 3]");
  write("u3%2Fleft.json", "{\"format\": \"something else\"}");
  nlohmann::json other = good;
  other["fitter"] = "paper_fit";
  write("u4%2Fleft.json", other.dump());
  nlohmann::json renamed = good;  // a file whose name is not its device
  write("u5%2Fleft.json", renamed.dump());
  nlohmann::json wild = good;
  wild["calibration"]["device_id"] = "u6/left";
  wild["calibration"]["offset_x_ut"] = 1e9;
  write("u6%2Fleft.json", wild.dump());
  nlohmann::json bad_state = good;
  bad_state["calibration"]["device_id"] = "u7/left";
  bad_state["calibration"]["state"] = "MAYBE";
  write("u7%2Fleft.json", bad_state.dump());
  nlohmann::json bad_ref = good;  // one broken reference costs only that reference
  bad_ref["calibration"]["device_id"] = "u8/right";
  bad_ref["extra"]["references"][0]["up"] = "sideways";
  write("u8%2Fright.json", bad_ref.dump());
  write("u9%2Fleft.json", "");
  write("notes.txt", "ignored: not .json");

  auto b = make(o);
  EXPECT_EQ(b->restore(), 2u);  // u0/left and u8/right
  EXPECT_EQ(rejects_["state_file_corrupt"], 8);
  EXPECT_EQ(rejects_["state_reference_corrupt"], 1);
  EXPECT_EQ(b->reference_count("u8/right"), 11u);
  EXPECT_EQ(b->in_force().size(), 2u);
  EXPECT_GE(warnings_.size(), 9u);
}

TEST_F(StageTest, UnwritableStateDirectoryIsCountedNotFatal) {
  StageOptions o;
  o.state_dir = "/proc/earmag_offset_fit_cannot_exist";
  auto stage = make(o);
  Generator g(bud_a(), EarthField{}, noise_1deg(), 23);
  const auto out = feed(*stage, g.references(12, 0, 330, kTilt));
  ASSERT_FALSE(out.empty());
  EXPECT_EQ(out.back().state(), msg::CALIBRATION_COMMITTED);
  EXPECT_EQ(rejects_["state_write_failed"], static_cast<int>(out.size()));
}

TEST_F(StageTest, DevicesAreIndependentAndBounded) {
  StageOptions o;
  o.max_devices = 1;
  auto stage = make(o);
  Generator g(bud_a(), EarthField{}, noise_1deg(), 24);
  auto refs = g.references(4, 0, 300, kTilt);
  feed(*stage, {refs[0]});
  auto other = to_message(refs[1]);
  other.device_id("u0/right");
  EXPECT_TRUE(stage->on_reference(other, refs[1].sample_time_ns).empty());
  EXPECT_EQ(rejects_["too_many_devices"], 1);
  EXPECT_EQ(stage->reference_count("u0/right"), 0u);
}

}  // namespace
}  // namespace earmag::offset_fit
