// offset_fit as a host runs it, through the SDK's stage harness (the built
// .so, its parameter table, its ports, the CDR boundary): references in,
// calibrations out, and its state_dir across a restart, where the committed
// calibration is republished at activation without a new reference.
#include "earmag/testing/stage_harness.hpp"
#include "synthetic_references.h"

#include "support/test_env.h"

#include <gtest/gtest.h>

#include <Eigen/Core>


namespace earmag::offset_fit {
namespace {

using testing::PluginLibrary;
using testing::StageHarness;

constexpr int64_t kSecond = 1'000'000'000LL;

const msg::Calibration* last_committed(const std::vector<msg::Calibration>& cals) {
  const msg::Calibration* c = nullptr;
  for (const auto& x : cals)
    if (x.state() == msg::CALIBRATION_COMMITTED) c = &x;
  return c;
}

TEST(OffsetFitPlugin, CommitsFromReferencesAndRepublishesAfterARestart) {
  test::TempDir dir;
  PluginLibrary lib = PluginLibrary::open(test::plugin_dir() + "/libearmag_offset_fit.so");
  fit::synthetic::Bud bud;
  bud.offset_ut = {31.0, -22.0, 17.0};
  fit::synthetic::Noise noise;
  noise.phone_heading_deg = 1.0;
  fit::synthetic::Generator g(bud, fit::synthetic::EarthField{}, noise, 11);
  const auto refs = g.references(4, 20, 300, 8.0);

  uint32_t version = 0;
  Eigen::Vector3d offsets;
  {
    StageHarness h(lib.table());
    h.set_time(refs.front().sample_time_ns);
    h.set("state_dir", dir.path());
    ASSERT_EQ(h.configure(), "");
    ASSERT_EQ(h.activate(), "");
    for (const auto& r : refs) {
      ASSERT_EQ(h.set_time(r.sample_time_ns + kSecond), "");
      ASSERT_EQ(h.deliver("calibration/reference", fit::synthetic::to_message(r)), "");
    }
    const auto cals = h.published<msg::Calibration>("calibration");
    ASSERT_FALSE(cals.empty());
    EXPECT_EQ(cals.front().state(), msg::CALIBRATION_PROVISIONAL);  // from the first reference alone
    const msg::Calibration* c = last_committed(cals);
    ASSERT_NE(c, nullptr) << "four consistent references and no commit";
    version = c->version();
    offsets = {c->offset_x_ut(), c->offset_y_ut(), c->offset_z_ut()};
    EXPECT_LT((offsets - bud.offset_ut).norm(), 3.0);
    EXPECT_EQ(h.all_rejects().size(), 0u);
  }
  // A restart: the same state_dir, no references. By default the stored
  // calibration comes back as a usable PROVISIONAL prior (a new version, the
  // same offsets) until a reference confirms it; restore_as_prior off, as the
  // COMMITTED calibration itself.
  for (const bool prior : {true, false}) {
    SCOPED_TRACE(prior ? "restore_as_prior" : "restored as committed");
    StageHarness h(lib.table());
    h.set_time(refs.back().sample_time_ns + 10 * kSecond);
    h.set("state_dir", dir.path());
    h.set("restore_as_prior", prior ? "true" : "false");
    ASSERT_EQ(h.configure(), "");
    EXPECT_EQ(h.publication_count("calibration"), 0u);  // nothing goes out before activation
    ASSERT_EQ(h.activate(), "");
    const auto again = h.published<msg::Calibration>("calibration");
    ASSERT_EQ(again.size(), 1u);
    EXPECT_EQ(again[0].state(), prior ? msg::CALIBRATION_PROVISIONAL : msg::CALIBRATION_COMMITTED);
    EXPECT_TRUE(again[0].usable());
    EXPECT_EQ(again[0].version(), prior ? version + 1 : version);
    EXPECT_EQ(Eigen::Vector3d(again[0].offset_x_ut(), again[0].offset_y_ut(), again[0].offset_z_ut()), offsets);
  }
}

}  // namespace
}  // namespace earmag::offset_fit
