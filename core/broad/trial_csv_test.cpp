// The strict CSV reader: the fixtures parse to the values written in them,
// dropouts are rows without truth, and every malformed file in
// tests/fixtures/broad/bad/ fails with its own file:line message.
#include "broad/trial_csv.h"
#include "broad_test_support.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

namespace earmag::broad {
namespace {

using ::testing::HasSubstr;
using testing::fixture;

// Splits a text line on commas (independent of the reader under test).
std::vector<std::string> fields(const std::string& line) {
  std::vector<std::string> f;
  std::stringstream ss(line);
  std::string x;
  while (std::getline(ss, x, ',')) f.push_back(x);
  if (!line.empty() && line.back() == ',') f.push_back("");
  return f;
}

TEST(TrialCsv, ExcerptParsesToTheValuesInTheFile) {
  const Trial& t = testing::excerpt();
  ASSERT_EQ(t.rows.size(), 10000u);
  EXPECT_EQ(t.truth_rows, 10000u);
  // Every row against its own text line.
  std::ifstream in(fixture(testing::kExcerpt));
  std::string line;
  std::getline(in, line);
  size_t i = 0;
  while (std::getline(in, line)) {
    ASSERT_LT(i, t.rows.size());
    const auto f = fields(line);
    ASSERT_EQ(f.size(), 15u) << line;
    const TrialRow& r = t.rows[i++];
    ASSERT_EQ(r.t_s, std::stod(f[0]));
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(r.acc_mps2[k], std::stod(f[1 + k]));
      ASSERT_EQ(r.gyr_radps[k], std::stod(f[4 + k]));
      ASSERT_EQ(r.mag_ut[k], std::stod(f[7 + k]));
    }
    const Eigen::Quaterniond q(std::stod(f[10]), std::stod(f[11]), std::stod(f[12]), std::stod(f[13]));
    ASSERT_NEAR(r.q_truth.angularDistance(q.normalized()), 0.0, 1e-12);
    ASSERT_NEAR(r.q_truth.norm(), 1.0, 1e-15);
    ASSERT_EQ(r.moving, f[14] == "1");
  }
  EXPECT_EQ(i, t.rows.size());
  EXPECT_DOUBLE_EQ(t.rows.front().t_s, 100.002);
  EXPECT_DOUBLE_EQ(t.rows.back().t_s, 134.9985);
}

TEST(TrialCsv, EmptyTruthCellsAreTrackingDropouts) {
  const Trial& t = testing::dropout_excerpt();
  std::ifstream in(fixture(testing::kDropoutExcerpt));
  std::string line;
  std::getline(in, line);
  size_t i = 0, empty = 0;
  while (std::getline(in, line)) {
    const bool dropout = fields(line)[10].empty();
    empty += dropout ? 1 : 0;
    ASSERT_LT(i, t.rows.size());
    EXPECT_EQ(t.rows[i].has_truth, !dropout) << line;
    if (dropout) {
      EXPECT_EQ(t.rows[i].q_truth.coeffs(), Eigen::Quaterniond::Identity().coeffs());
    }
    ++i;
  }
  EXPECT_EQ(i, t.rows.size());
  EXPECT_EQ(t.truth_rows, t.rows.size() - empty);
  // Two dropouts in this second of trial 14: until 11.2665 s and 11.3435-11.3575 s.
  EXPECT_GT(empty, 70u);
  EXPECT_FALSE(t.rows[0].has_truth);
  bool saw_gap_after_truth = false;
  for (size_t k = 1; k < t.rows.size(); ++k) saw_gap_after_truth |= t.rows[k - 1].has_truth && !t.rows[k].has_truth;
  EXPECT_TRUE(saw_gap_after_truth) << "a dropout inside the excerpt, not only at its start";
}

TEST(TrialCsv, WindowsLineEndsAndByteOrderMarkAreAccepted) {
  std::ifstream in(fixture(testing::kDropoutExcerpt));
  std::stringstream crlf;
  std::string line;
  bool first = true;
  while (std::getline(in, line)) {
    crlf << (first ? "\xEF\xBB\xBF" : "") << line << "\r\n";
    first = false;
  }
  auto t = parse_trial_csv(crlf, "crlf.csv");
  ASSERT_TRUE(t) << t.error().message;
  EXPECT_EQ(t->rows.size(), testing::dropout_excerpt().rows.size());
  EXPECT_EQ(t->rows.back().mag_ut, testing::dropout_excerpt().rows.back().mag_ut);
}

// One malformed file per error case, with the message it must produce
// (file:line and what is wrong).
struct BadCase {
  const char* file;
  const char* message;
};
const BadCase kBad[] = {
    {"wrong_header.csv", "wrong_header.csv:1: header column 5 is 'gyro_x', expected 'gyr_x'"},
    {"missing_column.csv", "missing_column.csv:1: header has 14 columns, expected 15"},
    {"too_few_fields.csv", "too_few_fields.csv:4: 14 fields, expected 15"},
    {"too_many_fields.csv", "too_many_fields.csv:5: 16 fields, expected 15"},
    {"not_a_number.csv", "not_a_number.csv:3: acc_y is '0.0x35', not a number"},
    {"nan_value.csv", "nan_value.csv:6: mag_x is 'nan', not a finite number"},
    {"inf_value.csv", "inf_value.csv:4: gyr_z is 'inf', not a finite number"},
    {"time_backwards.csv", "time_backwards.csv:5: t_s 11.26000 goes backwards (previous row: 11.27350)"},
    {"time_repeated.csv", "time_repeated.csv:5: t_s 11.27350 repeats the previous row's time"},
    {"negative_time.csv", "negative_time.csv:2: t_s -0.00350 is negative"},
    {"quaternion_not_unit.csv", "quaternion_not_unit.csv:6: ground-truth quaternion has norm 1.099991, not a unit quaternion (tolerance 0.001)"},
    {"partial_truth.csv", "partial_truth.csv:4: ground truth partly empty (gt_qz)"},
    {"moving_not_binary.csv", "moving_not_binary.csv:7: moving is '2', expected 0 or 1"},
    {"no_truth.csv", "no_truth.csv: no ground truth in any of its 6 rows"},
    {"empty.csv", "empty.csv:1: empty file, expected the header t_s,acc_x"},
    {"header_only.csv", "header_only.csv: no samples after the header"},
    {"blank_line.csv", "blank_line.csv:4: empty line"},
};

TEST(TrialCsv, EveryBadFileFailsWithItsMessage) {
  for (const BadCase& c : kBad) {
    SCOPED_TRACE(c.file);
    auto t = read_trial_csv(fixture(std::string("bad/") + c.file));
    ASSERT_FALSE(t) << "accepted";
    EXPECT_THAT(t.error().message, HasSubstr(c.message));
    // The message starts with the path as given, so a person can open it.
    EXPECT_EQ(t.error().message.rfind(fixture(std::string("bad/") + c.file), 0), 0u) << t.error().message;
  }
}

TEST(TrialCsv, EveryBadFileDiffersFromAGoodOneOnlyByItsError) {
  // The bad files are the good base rows with one thing broken: repairing
  // nothing else, the base itself must parse (so each case tests one error).
  std::ifstream in(fixture(testing::kDropoutExcerpt));
  std::stringstream base;
  std::string line;
  for (int n = 0; std::getline(in, line); ++n)
    if (n == 0 || (n >= 77 && n <= 82)) base << line << "\n";
  auto t = parse_trial_csv(base, "base.csv");
  ASSERT_TRUE(t) << t.error().message;
  EXPECT_EQ(t->rows.size(), 6u);
  EXPECT_EQ(t->truth_rows, 5u);
}

TEST(TrialCsv, MissingFileNamesTheFile) {
  auto t = read_trial_csv("/nonexistent/trial.csv");
  ASSERT_FALSE(t);
  EXPECT_EQ(t.error().message, "/nonexistent/trial.csv: cannot open: No such file or directory");
}

TEST(TrialCsv, NumbersAreParsedStrictly) {
  const std::string header = "t_s,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z,mag_x,mag_y,mag_z,gt_qw,gt_qx,gt_qy,gt_qz,moving\n";
  for (const char* bad : {" 0.1", "0.1 ", "+0.1", "0,1", "1e999", "0x10", "\"0.1\""}) {
    std::stringstream in(header + "0.0," + bad + ",0,9.8,0,0,0,20,0,-40,1,0,0,0,0\n");
    auto t = parse_trial_csv(in, "s.csv");
    EXPECT_FALSE(t) << "accepted acc_x '" << bad << "'";
    if (!t) {
      EXPECT_THAT(t.error().message, HasSubstr("s.csv:2: "));
    }
  }
  std::stringstream ok(header + "0.0,-0.000000,1e-3,9.8,0,0,0,20,0,-40,1,0,0,0,1\n");
  auto t = parse_trial_csv(ok, "ok.csv");
  ASSERT_TRUE(t) << t.error().message;
  EXPECT_EQ(t->rows[0].acc_mps2.y(), 1e-3);
  EXPECT_TRUE(t->rows[0].moving);
}

}  // namespace
}  // namespace earmag::broad
