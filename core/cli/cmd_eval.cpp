// `earmag eval RUN.mcap`: the accuracy metrics of the evaluation protocol for a
// recording of a pipeline's outputs with ground truth (a table, --json, --plot),
// or two runs side by side (--compare A B). The metrics and their rules are in
// core/eval/recording_metrics.h; this file only parses options and prints.
//
// Exit codes: 0 scored; 1 unreadable recording (missing, not MCAP, damaged
// without --recover) or plot failure; 2 bad command line; 6 nothing to score
// (no truth, no headings, no committed calibration).
#include "cli/commands.h"
#include "cli/signals.h"
#include "cli/exit_codes.h"
#include "eval/eval_plot.h"
#include "eval/eval_report.h"
#include "eval/recording_metrics.h"
#include "mcap/mcap_reader.h"

#include <algorithm>
#include <iostream>
#include <memory>
#include <set>

namespace earmag::cli {
namespace {

struct EvalCliOptions {
  std::string file;
  std::vector<std::string> compare;  // A B
  bool json = false;
  std::string plot;                  // .svg or .png
  bool recover = false;
  std::vector<int> k = {2, 3, 5};
};

// Ids come from the file: invalid UTF-8 is replaced rather than thrown on.
std::string dump(const nlohmann::json& j) { return j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace); }

// Evaluates one file; a damaged one without --recover fails, with a hint
// when its complete prefix could be evaluated.
Result<eval::RecordingMetrics> load(const std::string& path, const eval::EvalOptions& options) {
  auto m = eval::evaluate_file(path, options);
  if (m) {
    if (m->damage)
      std::cerr << "earmag eval: " << *m->damage << "\nearmag eval: " << path
                << " is damaged; evaluating its complete prefix (" << m->messages << " messages)\n";
    return m;
  }
  if (!options.recover) {
    auto salvaged = mcap::Reader::open(path, mcap::ReadOptions::recovering());
    if (salvaged && salvaged->damage())
      return make_error(m.error().message + "\n  (--recover evaluates the complete prefix: " +
                        std::to_string(salvaged->message_count()) + " messages)");
  }
  return m.error();
}

// kExitOk, or the exit code after saying on stderr what is wrong with the command line.
int check_options(const EvalCliOptions& o) {
  const bool comparing = !o.compare.empty();
  if (comparing == !o.file.empty()) {
    std::cerr << "earmag eval: give one recording (RUN.mcap) or two to compare (--compare A B)\n";
    return kExitUsage;
  }
  if (comparing && !o.plot.empty()) {
    std::cerr << "earmag eval: --plot draws one recording; not with --compare\n";
    return kExitUsage;
  }
  if (std::any_of(o.k.begin(), o.k.end(), [](int k) { return k < 1; }) ||
      std::set<int>(o.k.begin(), o.k.end()).size() != o.k.size()) {
    std::cerr << "earmag eval: --k wants distinct positive counts, e.g. 2,3,5\n";
    return kExitUsage;
  }
  if (!o.plot.empty()) {
    if (Status s = eval::check_plot_target(o.plot); !s) {
      std::cerr << "earmag eval: " << s.message() << "\n";
      return kExitFailure;
    }
  }
  return kExitOk;
}

// The table or JSON of one run or a comparison of two, and the plot if asked for.
int print_results(const EvalCliOptions& o, const std::vector<eval::RecordingMetrics>& runs) {
  if (!o.compare.empty()) {
    if (o.json) std::cout << dump(eval::compare_json(runs[0], runs[1])) << "\n";
    else std::cout << eval::format_comparison(runs[0], runs[1]);
    return kExitOk;
  }
  if (o.json) std::cout << dump(eval::to_json(runs[0])) << "\n";
  else std::cout << eval::format_table(runs[0]);
  if (!o.plot.empty()) {
    if (Status s = eval::write_plot(runs[0], o.plot); !s) {
      std::cerr << "earmag eval: " << s.message() << "\n";
      return kExitFailure;
    }
    std::cerr << "earmag eval: plot written to " << o.plot << "\n";
  }
  return kExitOk;
}

// Says what was skipped or left nothing to score; kExitNoData if any run scored nothing.
int report_unscored(const std::vector<eval::RecordingMetrics>& runs) {
  int rc = kExitOk;
  for (const auto& m : runs) {
    uint64_t bad = 0;
    for (const auto& [topic, n] : m.undecodable) bad += n;
    if (bad > 0)
      std::cerr << "earmag eval: " << m.recording << ": " << bad
                << " message(s) could not be decoded and were skipped (written with another IDL version?)\n";
    const std::string why = m.nothing_to_score();
    if (why.empty()) continue;
    std::cerr << "earmag eval: " << m.recording << ": nothing to score: " << why << "\n";
    rc = kExitNoData;
  }
  return rc;
}

int run(const EvalCliOptions& o) {
  if (const int rc = check_options(o); rc != kExitOk) return rc;
  eval::EvalOptions options;
  options.k = o.k;
  options.recover = o.recover;
  options.keep_traces = !o.plot.empty();

  std::vector<eval::RecordingMetrics> runs;
  for (const std::string& path : o.compare.empty() ? std::vector<std::string>{o.file} : o.compare) {
    auto m = load(path, options);
    if (!m) {
      std::cerr << "earmag eval: " << m.error().message << "\n";
      return kExitFailure;
    }
    runs.push_back(std::move(*m));
  }
  if (const int rc = print_results(o, runs); rc != kExitOk) return rc;
  return report_unscored(runs);
}

}  // namespace

void add_eval_command(CLI::App& app, int* exit_code) {
  auto o = std::make_shared<EvalCliOptions>();
  CLI::App* cmd = app.add_subcommand(
      "eval", "Heading accuracy of a recording of pipeline outputs against its ground truth");
  cmd->add_option("file", o->file, "the MCAP recording (pipeline outputs + truth)");
  cmd->add_option("--compare", o->compare, "compare two recordings: A B")->expected(2);
  cmd->add_flag("--json", o->json, "print JSON to stdout instead of the table");
  cmd->add_option("--plot", o->plot, "also draw heading vs truth and rolling error: FILE.svg or FILE.png");
  cmd->add_flag("--recover", o->recover, "evaluate the complete prefix of a damaged recording");
  cmd->add_option("--k", o->k, "after-k references to report (comma-separated)")
      ->delimiter(',')
      ->capture_default_str();
  cmd->callback([o, exit_code] {
    exit_promptly_on_stop("eval");
    *exit_code = run(*o);
  });
}

}  // namespace earmag::cli
