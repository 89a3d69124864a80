// The six shared BROAD trials, when this machine has them
// (/work/shared/data/broad or $EARMAG_BROAD_DIR): each imports with the
// protocol's defaults, and the unlocks it makes are the ones a brute-force
// reading of the protocol finds. Skipped, saying why, when a file is absent.
#include "broad/import.h"
#include "broad_test_support.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

namespace earmag::broad {
namespace {

std::string broad_dir() {
  const char* env = std::getenv("EARMAG_BROAD_DIR");
  return env != nullptr ? env : "/work/shared/data/broad";
}

class FullTrial : public ::testing::TestWithParam<const char*> {};

TEST_P(FullTrial, ImportsByTheProtocol) {
  const std::string path = broad_dir() + "/" + GetParam();
  if (!std::ifstream(path)) GTEST_SKIP() << path << " is absent (set EARMAG_BROAD_DIR to the BROAD CSVs)";
  auto t = read_trial_csv(path);
  ASSERT_TRUE(t) << t.error().message;
  EXPECT_GT(t->rows.size(), 40000u);
  ImportOptions o;
  o.bad_phone = 0.2;
  ImportSummary s;
  const auto messages = build_recording(*t, o, &s);
  EXPECT_NEAR(1.0 / s.stats.period_s, 285.714, 0.01);
  EXPECT_NEAR(s.stats.median_field_ut, 44.3, 1.0) << "the README's lab field";
  EXPECT_GE(s.plan.unlocks.size(), 3u) << "at least the rest phases give unlocks";
  for (const Unlock& u : s.plan.unlocks) {
    for (size_t i = u.first_row; i <= u.last_row; ++i) {
      ASSERT_TRUE(t->rows[i].has_truth);
      if (u.kind != UnlockKind::kHeadTurn) {
        ASSERT_LT(t->rows[i].gyr_radps.norm(), 0.3);
      }
    }
    if (u.kind == UnlockKind::kHeadTurn) {
      EXPECT_GE(t->rows[u.row].gyr_radps.norm(), 1.0);
    }
  }
  for (size_t i = 1; i < messages.size(); ++i) ASSERT_LE(messages[i - 1].log_time_ns, messages[i].log_time_ns);
  std::printf("%s", format_summary(s).c_str());
}

INSTANTIATE_TEST_SUITE_P(Broad, FullTrial,
                         ::testing::Values("02_undisturbed_slow_rotation_B.csv", "10_undisturbed_slow_translation_A.csv",
                                           "14_undisturbed_slow_translation_with_breaks_B.csv",
                                           "24_disturbed_tapping_A.csv", "30_disturbed_stationary_magnet_C.csv",
                                           "32_disturbed_attached_magnet_1cm.csv"));

}  // namespace
}  // namespace earmag::broad
