// `earmag import broad`, `earmag replay --lockstep` and `earmag eval` as a
// user runs them, as separate processes: the evaluation path end to end on
// the project's own fixture and a simulation, the JSON names the evaluation
// protocol promises, and one clear line with the right exit code for each
// kind of bad input.
#include "support/cli_runner.h"
#include "support/test_env.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace earmag {
namespace {

using test::run_cli;

TEST(PipelineCli, SimulationThroughLockstepIntoEvalJsonAndPlot) {
  test::TempDir dir;
  const std::string in = dir.path() + "/in.mcap", out = dir.path() + "/out.mcap", svg = dir.path() + "/p.svg";
  ASSERT_EQ(run_cli({"sim", "--scenario", "large-angles", "--duration", "90", "--out", in, "-q"}).exit_code, 0);
  auto r = run_cli({"--log-level", "warn", "replay", in, "--lockstep", "--config",
                    test::source_dir() + "/deploy/gateway.yaml", "--out", out, "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("earmag replay: lockstep 90."), std::string::npos) << r.out;

  r = run_cli({"eval", out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  for (const auto* group : {"devices", "fused"}) {
    const auto& entities = j.at(group);
    ASSERT_FALSE(entities.empty()) << group;
    for (const auto& [id, m] : entities.items()) {
      for (const char* key : {"rmse_deg", "mean_abs_deg", "p95_deg", "after_k", "refs_to_first",
                              "silent_error_fraction", "uncalibrated_rmse_deg", "oracle_rmse_deg", "oracle_ratio"})
        EXPECT_TRUE(m.contains(key)) << group << "." << id << " lacks " << key;
      EXPECT_TRUE(m.at("calibrated").get<bool>()) << id;
      const double silent = m.at("silent_error_fraction").get<double>();
      EXPECT_GE(silent, 0.0);
      EXPECT_LE(silent, 1.0);
      EXPECT_GT(m.at("uncalibrated_rmse_deg").get<double>(), 3 * m.at("rmse_deg").get<double>()) << id;
    }
  }
  EXPECT_TRUE(j.at("fused").contains("u0"));
  EXPECT_TRUE(j.at("devices").contains("u0/left"));

  r = run_cli({"eval", out, "--plot", svg});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(test::read_file(svg).find("<svg"), std::string::npos);
  r = run_cli({"eval", "--compare", out, out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto c = nlohmann::json::parse(r.out);
  EXPECT_EQ(c.at("a").at("fused").at("u0").at("rmse_deg"), c.at("b").at("fused").at("u0").at("rmse_deg"));
}

TEST(PipelineCli, TheBroadFixtureImportsAndReplays) {
  test::TempDir dir;
  const std::string in = dir.path() + "/b.mcap", out = dir.path() + "/bo.mcap";
  auto r = run_cli({"import", "broad", test::source_dir() + "/tests/fixtures/broad/14_excerpt_100-135s.csv", "--out",
                    in, "--gt-tilt"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("raw/mag"), std::string::npos) << r.out;
  r = run_cli({"--log-level", "warn", "replay", in, "--lockstep", "--config",
               test::source_dir() + "/deploy/broad.yaml", "--out", out, "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // 35 s hold three unlocks in one pose: a calibration from the first, valid
  // at once and committed at the second (issue 14); before, nothing was scored.
  r = run_cli({"eval", out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const auto& left = j.at("devices").at("u0/left");
  EXPECT_EQ(left.at("refs_to_first_valid"), 1);
  EXPECT_EQ(left.at("refs_to_first"), 2);
  EXPECT_GT(left.at("valid_fraction").get<double>(), 0.5);
  EXPECT_LT(left.at("rmse_deg").get<double>(), 3.0);
  EXPECT_EQ(left.at("silent_error_fraction"), 0.0);
  // A recording without headings still says why nothing is scored, and exits 6.
  r = run_cli({"eval", in});
  EXPECT_EQ(r.exit_code, 6);
  EXPECT_NE(r.err.find("nothing to score"), std::string::npos) << r.err;
}

TEST(PipelineCli, BadInputIsOneLineWithItsExitCode) {
  test::TempDir dir;
  const std::string sim = dir.path() + "/in.mcap";
  ASSERT_EQ(run_cli({"sim", "--scenario", "static", "--duration", "5", "--out", sim, "-q"}).exit_code, 0);
  struct Case {
    std::vector<std::string> args;
    int exit_code;
    std::string message;
  };
  const std::string bad_csv = test::source_dir() + "/tests/fixtures/broad/bad/time_backwards.csv";
  const std::string good_csv = test::source_dir() + "/tests/fixtures/broad/14_excerpt_100-135s.csv";
  const std::vector<Case> cases = {
      {{"eval", dir.path() + "/none.mcap"}, 1, "none.mcap: cannot open"},
      {{"eval", sim}, 6, "the recording has no headings"},
      {{"import", "broad", bad_csv, "--out", dir.path() + "/x.mcap"}, 1, "time_backwards.csv:5: t_s 11.26000 goes backwards"},
      {{"import", "broad", good_csv, "--out", dir.path() + "/x.mcap", "--every", "0"}, 2,
       "--every must be a positive number of seconds"},
      {{"replay", sim, "--lockstep", "--config", test::source_dir() + "/deploy/gateway.yaml", "--out",
        dir.path() + "/o.mcap", "--rate", "2"},
       2, "--rate is for timed replay over DDS, not --lockstep"},
      {{"replay", sim, "--lockstep", "--config", test::source_dir() + "/tests/config/bad/unknown_host_key.yaml",
        "--out", dir.path() + "/o.mcap"},
       3, "unknown_host_key.yaml:3: unknown key 'domian_id'"},
  };
  for (const auto& c : cases) {
    const auto r = run_cli(c.args);
    EXPECT_EQ(r.exit_code, c.exit_code) << c.args[0] << " " << c.message << "\n" << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << r.err;
  }
}

}  // namespace
}  // namespace earmag
