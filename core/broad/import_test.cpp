// The recording an import writes, decoded back: offsets and scale injected
// exactly, the earbud packets, the truth (heading, frame, unscored, dropouts),
// --gt-tilt, the phone around each unlock, log-time order and determinism.
#include "broad/frames.h"
#include "broad/import.h"
#include "broad/phone_streams.h"
#include "broad_test_support.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iterator>
#include <map>
#include <set>

namespace earmag::broad {
namespace {

using ::testing::HasSubstr;
using testing::Imported;
using testing::import_and_decode;

int64_t ns_of(double s) { return std::llround(s * 1e9); }

std::vector<msg::MagSample> all_mag(const testing::Decoded& d) {
  std::vector<msg::MagSample> v;
  for (const auto& b : d.mag) v.insert(v.end(), b.samples().begin(), b.samples().end());
  return v;
}
std::vector<msg::ImuSample> all_imu(const testing::Decoded& d) {
  std::vector<msg::ImuSample> v;
  for (const auto& b : d.imu) v.insert(v.end(), b.samples().begin(), b.samples().end());
  return v;
}

TEST(Import, OffsetAndScaleAreInjectedExactly) {
  const Trial& t = testing::excerpt();
  ImportOptions o;
  o.offset_ut = Eigen::Vector3d(7.5, -31.0, 2.25);
  o.scale = soft_scale();
  const Imported im = import_and_decode(t, o, "inject.mcap");
  const auto mag = all_mag(im.d);
  ASSERT_EQ(mag.size(), t.rows.size());
  for (size_t i = 0; i < mag.size(); ++i) {
    const TrialRow& r = t.rows[i];
    ASSERT_EQ(mag[i].sample_time_ns(), o.start_ns + ns_of(r.t_s));
    const double want[3] = {1.04 * r.mag_ut.x() + 7.5, 0.97 * r.mag_ut.y() - 31.0, 1.00 * r.mag_ut.z() + 2.25};
    const float got[3] = {mag[i].x_ut(), mag[i].y_ut(), mag[i].z_ut()};
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(got[k], static_cast<float>(want[k])) << "row " << i << " axis " << k;
      ASSERT_NEAR(got[k], want[k], 1e-5 * std::abs(want[k]) + 1e-6);
    }
  }
  // The truth carries the same model, so eval's oracle undoes exactly this.
  size_t buds = 0;
  for (const auto& g : im.d.truth) {
    if (g.entity_id().to_string() != "u0/left") continue;
    ++buds;
    ASSERT_TRUE(g.has_calibration());
    ASSERT_EQ(g.offset_x_ut(), 7.5f);
    ASSERT_EQ(g.offset_y_ut(), -31.0f);
    ASSERT_EQ(g.offset_z_ut(), 2.25f);
    ASSERT_EQ(g.scale_x(), 1.04f);
    ASSERT_EQ(g.scale_y(), 0.97f);
    ASSERT_EQ(g.scale_z(), 1.0f);
  }
  EXPECT_GT(buds, 1000u);

  // The protocol's default offset when none is given.
  const Imported def = import_and_decode(t, ImportOptions{}, "default.mcap");
  const auto m0 = all_mag(def.d);
  ASSERT_FALSE(m0.empty());
  EXPECT_EQ(m0[0].x_ut(), static_cast<float>(t.rows[0].mag_ut.x() + 18.0));
  EXPECT_EQ(m0[0].y_ut(), static_cast<float>(t.rows[0].mag_ut.y() - 25.0));
  EXPECT_EQ(m0[0].z_ut(), static_cast<float>(t.rows[0].mag_ut.z() + 12.0));
}

TEST(Import, EarbudPacketsCarryEveryRowInOrder) {
  const Trial& t = testing::excerpt();
  ImportOptions o;
  o.user = "alice";
  o.side = "right";
  const Imported im = import_and_decode(t, o, "packets.mcap");
  ASSERT_EQ(im.d.mag.size(), im.d.imu.size());
  ASSERT_EQ(im.summary.earbud.samples_per_packet, 14u) << "50 ms of 3.5 ms rows";
  for (size_t p = 0; p < im.d.mag.size(); ++p) {
    const auto& mb = im.d.mag[p];
    const auto& ib = im.d.imu[p];
    ASSERT_EQ(mb.device_id().to_string(), "alice/right");
    ASSERT_EQ(mb.user_id().to_string(), "alice");
    ASSERT_EQ(ib.device_id().to_string(), "alice/right");
    ASSERT_FALSE(mb.radio_active());
    ASSERT_FALSE(mb.audio_active());
    ASSERT_EQ(mb.packet_sequence(), p);
    ASSERT_EQ(ib.packet_sequence(), p);
    ASSERT_LE(mb.samples().size(), 32u);
    if (p + 1 < im.d.mag.size()) {
      ASSERT_EQ(mb.samples().size(), 14u);
    }
    const int64_t last = mb.samples().back().sample_time_ns();
    ASSERT_EQ(mb.receive_time_ns(), last + 10'000'000);
    ASSERT_EQ(im.d.mag_log[p], static_cast<uint64_t>(last)) << "log time = last sample time";
    ASSERT_EQ(im.d.imu_log[p], static_cast<uint64_t>(last));
    for (size_t k = 0; k < mb.samples().size(); ++k)
      ASSERT_EQ(ib.samples()[k].sample_time_ns(), mb.samples()[k].sample_time_ns());
  }
  const auto imu = all_imu(im.d);
  ASSERT_EQ(imu.size(), t.rows.size());
  for (size_t i = 0; i < imu.size(); ++i) {
    const TrialRow& r = t.rows[i];
    ASSERT_EQ(imu[i].accel_x_mps2(), static_cast<float>(r.acc_mps2.x()));
    ASSERT_EQ(imu[i].accel_y_mps2(), static_cast<float>(r.acc_mps2.y()));
    ASSERT_EQ(imu[i].accel_z_mps2(), static_cast<float>(r.acc_mps2.z()));
    ASSERT_EQ(imu[i].gyro_x_radps(), static_cast<float>(r.gyr_radps.x()));
    ASSERT_EQ(imu[i].gyro_y_radps(), static_cast<float>(r.gyr_radps.y()));
    ASSERT_EQ(imu[i].gyro_z_radps(), static_cast<float>(r.gyr_radps.z()));
  }
  for (const auto& g : im.d.truth) {
    const std::string id = g.entity_id().to_string();
    ASSERT_TRUE(id == "alice/right" || id == "alice/head") << id;
  }
}

TEST(Import, MessagesAreWrittenInLogTimeOrder) {
  ImportOptions o;
  o.bad_phone = 0.5;
  o.every_s = 3.0;
  const Imported im = import_and_decode(testing::excerpt(), o, "order.mcap");
  ASSERT_GT(im.d.log_times.size(), 1000u);
  for (size_t i = 1; i < im.d.log_times.size(); ++i)
    ASSERT_LE(im.d.log_times[i - 1], im.d.log_times[i]) << im.d.topics[i - 1] << " then " << im.d.topics[i];
  for (size_t i = 0; i < im.d.truth.size(); ++i)
    ASSERT_EQ(im.d.truth_log[i], static_cast<uint64_t>(im.d.truth[i].sample_time_ns()));
  for (size_t i = 0; i < im.d.states.size(); ++i)
    ASSERT_EQ(im.d.state_log[i], static_cast<uint64_t>(im.d.states[i].sample_time_ns()));
  for (size_t i = 0; i < im.d.events.size(); ++i)
    ASSERT_EQ(im.d.event_log[i], static_cast<uint64_t>(im.d.events[i].sample_time_ns()));
  EXPECT_EQ(im.summary.messages, im.d.log_times.size());
}

TEST(Import, TruthIsTheQuaternionsHeadingInEarmagsFrame) {
  const Trial& t = testing::excerpt();
  const ImportOptions o;
  const Imported im = import_and_decode(t, o, "truth.mcap");
  std::map<int64_t, size_t> row_at;
  for (size_t i = 0; i < t.rows.size(); ++i) row_at[o.start_ns + ns_of(t.rows[i].t_s)] = i;
  ASSERT_EQ(im.summary.truth.row_step, 6u) << "~50 Hz from 285.7 Hz";
  ASSERT_EQ(im.d.truth.size() % 2, 0u);
  size_t scored = 0, unscored = 0;
  for (size_t k = 0; k < im.d.truth.size(); k += 2) {
    const msg::GroundTruth& bud = im.d.truth[k];
    const msg::GroundTruth& head = im.d.truth[k + 1];
    ASSERT_EQ(bud.entity_id().to_string(), "u0/left");
    ASSERT_EQ(head.entity_id().to_string(), "u0/head");
    ASSERT_EQ(head.sample_time_ns(), bud.sample_time_ns());
    auto it = row_at.find(bud.sample_time_ns());
    ASSERT_NE(it, row_at.end()) << "truth at a sample instant";
    ASSERT_EQ(it->second % 6, 0u);
    const TrialRow& r = t.rows[it->second];
    // Independently of frames.h: x axis in BROAD's frame (east, north, up).
    const Eigen::Vector3d x = r.q_truth * Eigen::Vector3d::UnitX();
    double h = std::atan2(x.x(), x.y()) * 180.0 / M_PI;
    if (h < 0) h += 360.0;
    ASSERT_NEAR(std::remainder(bud.heading_deg() - h, 360.0), 0.0, 1e-3);
    // The message's quaternion (north-west-up) gives the same heading.
    const Eigen::Quaterniond q(bud.qw(), bud.qx(), bud.qy(), bud.qz());
    ASSERT_NEAR(q.norm(), 1.0, 1e-6);
    ASSERT_GE(bud.qw(), 0.0f);
    const Eigen::Vector3d xw = q.normalized() * Eigen::Vector3d::UnitX();
    ASSERT_NEAR(std::remainder(std::atan2(-xw.y(), xw.x()) * 180.0 / M_PI - h, 360.0), 0.0, 1e-3);
    ASSERT_NEAR(xw.z(), x.z(), 1e-6) << "same up";
    // unscored unless moving and x within 45° of horizontal.
    const bool want_unscored = !(r.moving && std::abs(x.z()) <= std::sqrt(0.5));
    ASSERT_EQ(bud.unscored(), want_unscored) << "row " << it->second;
    (want_unscored ? unscored : scored) += 1;
    // The head: the same truth, no magnetometer model.
    ASSERT_EQ(head.heading_deg(), bud.heading_deg());
    ASSERT_EQ(head.qw(), bud.qw());
    ASSERT_EQ(head.qz(), bud.qz());
    ASSERT_EQ(head.unscored(), bud.unscored());
    ASSERT_FALSE(head.has_calibration());
    ASSERT_TRUE(bud.has_calibration());
  }
  EXPECT_EQ(im.d.truth.size() / 2, (t.rows.size() + 5) / 6);
  EXPECT_GT(scored, 100u);
  EXPECT_GT(unscored, 100u) << "the breaks of trial 14 are not motion phases";
}

TEST(Import, UnscoredUnlessMovingAndXWithin45DegreesOfHorizontal) {
  // Rows 20 ms apart (truth on every row), the x axis pitched up or down.
  struct Case {
    double pitch_deg;
    bool moving;
    bool unscored;
  };
  const Case cases[] = {{0, true, false},   {30, true, false},  {44, true, false}, {-44, true, false},
                        {46, true, true},   {-46, true, true},  {80, true, true},  {0, false, true},
                        {30, false, true},  {46, false, true}};
  Trial t;
  t.name = "pitched";
  for (size_t i = 0; i < std::size(cases); ++i) {
    TrialRow r;
    r.t_s = 0.02 * static_cast<double>(i);
    r.has_truth = true;
    r.moving = cases[i].moving;
    // Heading 30° (x towards north-north-east), then nose up by pitch.
    r.q_truth = Eigen::Quaterniond(Eigen::AngleAxisd((90.0 - 30.0) * M_PI / 180, Eigen::Vector3d::UnitZ())) *
                Eigen::Quaterniond(Eigen::AngleAxisd(-cases[i].pitch_deg * M_PI / 180, Eigen::Vector3d::UnitY()));
    r.mag_ut = Eigen::Vector3d(20, 0, -40);
    r.acc_mps2 = Eigen::Vector3d(0, 0, 9.81);
    t.rows.push_back(r);
  }
  t.truth_rows = t.rows.size();
  const Imported im = import_and_decode(t, ImportOptions{}, "pitched.mcap");
  ASSERT_EQ(im.summary.truth.row_step, 1u);
  ASSERT_EQ(im.d.truth.size(), 2 * std::size(cases));
  for (size_t i = 0; i < std::size(cases); ++i) {
    SCOPED_TRACE("pitch " + std::to_string(cases[i].pitch_deg) + (cases[i].moving ? " moving" : " still"));
    EXPECT_EQ(im.d.truth[2 * i].unscored(), cases[i].unscored);
    EXPECT_EQ(im.d.truth[2 * i + 1].unscored(), cases[i].unscored);
    EXPECT_NEAR(im.d.truth[2 * i].heading_deg(), 30.0, 1e-4) << "pitch leaves the heading";
  }
}

TEST(Import, NoTruthWhereTrackingDroppedOut) {
  const Trial& t = testing::dropout_excerpt();
  const ImportOptions o;
  const Imported im = import_and_decode(t, o, "dropout.mcap");
  std::set<int64_t> want, dropout;
  for (size_t i = 0; i < t.rows.size(); ++i) {
    const int64_t ns = o.start_ns + ns_of(t.rows[i].t_s);
    if (!t.rows[i].has_truth) dropout.insert(ns);
    if (i % 6 == 0 && t.rows[i].has_truth) want.insert(ns);
  }
  std::set<int64_t> got;
  for (const auto& g : im.d.truth) {
    got.insert(g.sample_time_ns());
    EXPECT_EQ(dropout.count(g.sample_time_ns()), 0u) << "truth during a dropout at " << g.sample_time_ns();
  }
  EXPECT_EQ(got, want);
  EXPECT_FALSE(got.empty());
  EXPECT_EQ(im.summary.stats.dropouts, 2u);
  // The earbud streams go on through the dropout.
  EXPECT_EQ(all_mag(im.d).size(), t.rows.size());
}

TEST(Import, GtTiltAccelerometerIsTheTruthGravity) {
  const Trial& t = testing::dropout_excerpt();
  ImportOptions o;
  o.gt_tilt = true;
  const Imported im = import_and_decode(t, o, "gt_tilt.mcap");
  const auto imu = all_imu(im.d);
  ASSERT_EQ(imu.size(), t.rows.size());
  size_t replaced = 0, kept = 0;
  for (size_t i = 0; i < imu.size(); ++i) {
    const TrialRow& r = t.rows[i];
    const Eigen::Vector3d a(imu[i].accel_x_mps2(), imu[i].accel_y_mps2(), imu[i].accel_z_mps2());
    if (r.has_truth) {
      // Up in the sensor frame, from the rotation matrix's third row.
      const Eigen::Vector3d up = r.q_truth.toRotationMatrix().row(2).transpose();
      for (int k = 0; k < 3; ++k) ASSERT_EQ(a[k], static_cast<float>(9.81 * up[k])) << "row " << i;
      // And it is where the measured specific force points, at rest.
      ASSERT_LT(std::acos(std::min(1.0, a.normalized().dot(r.acc_mps2.normalized()))) * 180.0 / M_PI, 3.0);
      ++replaced;
    } else {
      for (int k = 0; k < 3; ++k) ASSERT_EQ(a[k], static_cast<float>(r.acc_mps2[k]));
      ++kept;
    }
  }
  EXPECT_EQ(im.summary.earbud.gt_tilt_replaced, replaced);
  EXPECT_EQ(im.summary.earbud.gt_tilt_kept, kept);
  EXPECT_GT(kept, 0u);
  EXPECT_GT(replaced, 0u);
  EXPECT_THAT(format_summary(im.summary), HasSubstr("measured kept on " + std::to_string(kept) + " rows"));
}

TEST(Import, PhoneStatesAndEventsAroundEachUnlock) {
  ImportOptions o;
  o.first_s = 100.0;
  o.every_s = 2.5;
  o.bad_phone = 0.5;
  o.seed = 3;
  const Imported im = import_and_decode(testing::excerpt(), o, "phone.mcap");
  const auto& unlocks = im.summary.plan.unlocks;
  ASSERT_GT(unlocks.size(), 5u);
  std::set<UnlockKind> kinds;
  size_t state_i = 0, event_i = 0;
  uint32_t last_id = 0;
  for (size_t k = 0; k < unlocks.size(); ++k) {
    const Unlock& u = unlocks[k];
    kinds.insert(u.kind);
    SCOPED_TRACE(std::string(kind_name(u.kind)) + " unlock at " + std::to_string(u.t_ns));
    const int64_t t_unlock = o.start_ns + u.t_ns;
    int64_t begin = t_unlock - 1'000'000'000, end = t_unlock + 1'500'000'000;
    if (k > 0) begin = std::max(begin, o.start_ns + unlocks[k - 1].t_ns + (u.t_ns - unlocks[k - 1].t_ns) / 2);
    if (k + 1 < unlocks.size()) end = std::min(end, o.start_ns + u.t_ns + (unlocks[k + 1].t_ns - u.t_ns) / 2);
    // States on the 50 ms grid through the unlock, within the interaction.
    size_t in_window = 0;
    double s = 0, c = 0;
    int64_t first_state = -1, last_state = -1;
    for (; state_i < im.d.states.size() && im.d.states[state_i].sample_time_ns() < end; ++state_i) {
      const msg::PhoneState& st = im.d.states[state_i];
      const int64_t ts = st.sample_time_ns();
      if (first_state < 0) first_state = ts;
      last_state = ts;
      ASSERT_GE(ts, begin);
      ASSERT_EQ((ts - t_unlock) % 50'000'000, 0) << "20 Hz grid through the unlock";
      ASSERT_EQ(st.user_id().to_string(), "u0");
      ASSERT_TRUE(st.screen_on());
      ASSERT_EQ(st.locked(), ts < t_unlock);
      ASSERT_EQ(st.receive_time_ns(), ts + 30'000'000);
      ASSERT_EQ(st.heading_deg(), static_cast<float>(u.phone_heading_deg));
      ASSERT_EQ(st.heading_accuracy_deg(), 1.0f);
      const Eigen::Vector3d f(st.field_x_ut(), st.field_y_ut(), st.field_z_ut());
      const Eigen::Vector3d g(st.gravity_x_mps2(), st.gravity_y_mps2(), st.gravity_z_mps2());
      ASSERT_NEAR(f.norm(), u.phone_field_ut, 1e-4);
      ASSERT_NEAR(g.norm(), 9.80665, 1e-4);
      if (u.kind == UnlockKind::kLandscape) {
        ASSERT_GT(std::abs(g.x()), 3.0 * std::abs(g.y())) << "gravity along the phone's x";
      } else {
        ASSERT_GT(g.y(), 3.0 * std::abs(g.x())) << "portrait: gravity up the screen";
      }
      ASSERT_GT(g.z(), 0.0) << "screen tilted back, facing up a little";
      if (ts >= t_unlock - 250'000'000 && ts <= t_unlock + 250'000'000) {
        ++in_window;
        s += std::sin(st.heading_deg() * M_PI / 180);
        c += std::cos(st.heading_deg() * M_PI / 180);
      }
    }
    EXPECT_EQ(first_state, t_unlock - (t_unlock - begin) / 50'000'000 * 50'000'000) << "first grid point in it";
    EXPECT_GT(last_state, t_unlock + 250'000'000) << "a state after the window closes it";
    // What unlock_events averages: 11 states over the ±0.25 s window.
    EXPECT_EQ(in_window, 11u);
    EXPECT_NEAR(std::remainder(std::atan2(s, c) * 180 / M_PI - u.phone_heading_deg, 360.0), 0.0, 1e-4);
    // Events: screen on, unlock, lock, screen off; ids increasing.
    ASSERT_LE(event_i + 4, im.d.events.size());
    const msg::PhoneEventKind want[4] = {msg::PHONE_SCREEN_ON, msg::PHONE_UNLOCK, msg::PHONE_LOCK,
                                         msg::PHONE_SCREEN_OFF};
    const int64_t when[4] = {first_state, t_unlock, end, end};
    for (int e = 0; e < 4; ++e) {
      const msg::PhoneEvent& ev = im.d.events[event_i++];
      EXPECT_EQ(ev.kind(), want[e]);
      EXPECT_EQ(ev.sample_time_ns(), when[e]);
      EXPECT_EQ(ev.event_id(), ++last_id);
    }
  }
  EXPECT_EQ(state_i, im.d.states.size()) << "no phone state outside an interaction";
  EXPECT_EQ(event_i, im.d.events.size());
  EXPECT_EQ(kinds.size(), 4u) << "good and all three bad kinds in this plan";
}

TEST(Import, PhoneFieldPointsNorthAndDipsLikeTheLab) {
  // The phone's field, rotated back to the world with its own attitude, is
  // magnetic north dipping by the trial's inclination: a phone heading
  // computed from it agrees with the heading it reports (portrait).
  const Trial& t = testing::excerpt();
  ImportOptions o;
  o.first_s = 100.0;
  o.every_s = 2.5;
  o.bad_phone = 1.0;  // landscape too: the top of the device points at the heading it reports
  ImportSummary s;
  build_recording(t, o, &s);
  ASSERT_FALSE(s.plan.unlocks.empty());
  size_t landscape = 0;
  for (const Unlock& u : s.plan.unlocks) landscape += u.kind == UnlockKind::kLandscape ? 1 : 0;
  EXPECT_GT(landscape, 0u);
  EXPECT_GT(s.stats.inclination_deg, 60.0);
  EXPECT_LT(s.stats.inclination_deg, 75.0);
  for (const Unlock& u : s.plan.unlocks) {
    const PhoneReading r = phone_reading(u, s.stats.inclination_deg);
    const Eigen::Vector3d w = phone_to_world(u) * r.field_ut;
    EXPECT_NEAR(w.y(), 0.0, 1e-9);
    EXPECT_GT(w.x(), 0.0);
    EXPECT_NEAR(std::atan2(-w.z(), w.x()) * kDegPerRad, s.stats.inclination_deg, 1e-9);
    // The top of the screen, projected on the horizontal, points at the reported heading.
    const Eigen::Vector3d top = phone_to_world(u).col(1);
    EXPECT_NEAR(std::remainder(std::atan2(-top.y(), top.x()) * kDegPerRad - u.phone_heading_deg, 360.0), 0.0, 1e-9);
    // The screen faces the user: its normal points back, opposite the facing heading.
    const Eigen::Vector3d out = phone_to_world(u).col(2);
    EXPECT_NEAR(std::remainder(std::atan2(-out.y(), out.x()) * kDegPerRad - u.facing_deg - 180.0, 360.0), 0.0, 1e-9);
  }
}

TEST(Import, SameSeedSameBytes) {
  const Trial& t = testing::excerpt();
  ImportOptions o;
  o.bad_phone = 0.3;
  o.every_s = 3.0;
  const std::string a = testing::temp_path("a.mcap"), b = testing::temp_path("b.mcap"),
                    c = testing::temp_path("c.mcap");
  ASSERT_TRUE(import_trial(t, o, a));
  ASSERT_TRUE(import_trial(t, o, b));
  o.seed = 2;
  ASSERT_TRUE(import_trial(t, o, c));
  const auto ba = testing::file_bytes(a);
  EXPECT_GT(ba.size(), 100000u);
  EXPECT_EQ(ba, testing::file_bytes(b));
  EXPECT_NE(ba, testing::file_bytes(c)) << "another seed, other phone noise and bad-unlock choice";
}

TEST(Import, OutputErrorsNameTheFile) {
  const std::string out = testing::temp_path("busy.mcap");
  { std::ofstream(out + ".part") << "an earlier interrupted recording"; }
  auto r = import_trial(testing::dropout_excerpt(), ImportOptions{}, out);
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error().message, HasSubstr(out + ".part"));
  std::remove((out + ".part").c_str());
  auto nodir = import_trial(testing::dropout_excerpt(), ImportOptions{}, "/nonexistent-dir/x.mcap");
  ASSERT_FALSE(nodir);
  EXPECT_THAT(nodir.error().message, HasSubstr("/nonexistent-dir/x.mcap"));
}

TEST(Import, SummaryNamesEveryUnlockAndItsKind) {
  ImportOptions o;
  o.first_s = 100.0;
  o.every_s = 2.5;
  o.bad_phone = 0.5;
  o.seed = 3;
  ImportSummary s;
  build_recording(testing::excerpt(), o, &s);
  const std::string text = format_summary(s);
  size_t n[4] = {0, 0, 0, 0};
  for (const Unlock& u : s.plan.unlocks) ++n[static_cast<int>(u.kind)];
  char want[160];
  std::snprintf(want, sizeof want, "%zu of %zu slots (every 2.50 s from 100.00 s): %zu good, %zu landscape, %zu anomaly, %zu head-turn",
                s.plan.unlocks.size(), s.plan.slots.size(), n[0], n[1], n[2], n[3]);
  EXPECT_THAT(text, HasSubstr(want));
  EXPECT_THAT(text, HasSubstr("no unlock"));  // slots in motion without a still moment
  EXPECT_THAT(text, HasSubstr("10000 samples, 35.00 s"));
  EXPECT_THAT(text, HasSubstr("moving "));
  for (const Unlock& u : s.plan.unlocks) {
    char line[64];
    std::snprintf(line, sizeof line, "%9.3f  %-9s", static_cast<double>(u.t_ns) * 1e-9, kind_name(u.kind));
    EXPECT_THAT(text, HasSubstr(line));
  }
}

}  // namespace
}  // namespace earmag::broad
