// `earmag import broad TRIAL.csv --out FILE.mcap`: a BROAD trial into an
// earmag recording by the evaluation protocol (docs/broad-import.md). The
// work is in core/broad/; this file maps options and errors to exit codes:
// a bad option is kExitUsage, a trial that cannot be read or a recording that
// cannot be written kExitFailure (the message names file:line).
#include "broad/import.h"
#include "cli/commands.h"
#include "cli/signals.h"
#include "cli/exit_codes.h"

#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>

namespace earmag::cli {
namespace {

struct ImportBroadCli {
  std::string trial;
  std::string out;
  std::optional<std::string> offset;
  std::optional<std::string> scale;
  bool soft = false;
  std::string start = "2026-01-01T00:00:00Z";
  broad::ImportOptions o;
};

int import_broad(ImportBroadCli c) {
  const auto usage = [](const std::string& m) {
    std::cerr << "earmag import broad: " << m << "\n";
    return kExitUsage;
  };
  if (c.offset) {
    auto v = broad::parse_vector3(*c.offset, "--offset");
    if (!v) return usage(v.error().message);
    c.o.offset_ut = *v;
  }
  if (c.soft && c.scale) return usage("give --soft or --scale, not both (--soft is --scale 1.04,0.97,1.00)");
  if (c.soft) c.o.scale = broad::soft_scale();
  if (c.scale) {
    auto v = broad::parse_vector3(*c.scale, "--scale");
    if (!v) return usage(v.error().message);
    c.o.scale = *v;
  }
  auto start = broad::parse_utc_ns(c.start);
  if (!start) return usage(start.error().message);
  c.o.start_ns = *start;
  if (Status s = broad::validate(c.o); !s) return usage(s.message());

  auto trial = broad::read_trial_csv(c.trial);
  if (!trial) {
    std::cerr << "earmag import broad: " << trial.error().message << "\n";
    return kExitFailure;
  }
  auto summary = broad::import_trial(*trial, c.o, c.out);
  if (!summary) {
    std::cerr << "earmag import broad: " << summary.error().message << "\n";
    return kExitFailure;
  }
  std::fputs(broad::format_summary(*summary).c_str(), stdout);
  return kExitOk;
}

}  // namespace

void add_import_command(CLI::App& app, int* exit_code) {
  CLI::App* cmd = app.add_subcommand("import", "Import a dataset into an earmag recording (docs/broad-import.md)");
  cmd->require_subcommand(1);
  auto c = std::make_shared<ImportBroadCli>();
  CLI::App* b = cmd->add_subcommand(
      "broad", "A BROAD trial CSV -> recording by the evaluation protocol: offset injection, synthetic phone unlocks, "
               "ground truth");
  b->add_option("trial", c->trial, "the trial CSV (shared/data/broad/README.md layout)")->required();
  b->add_option("--out", c->out, "the recording to write (MCAP)")->required();
  b->add_option("--offset", c->offset, "injected hard-iron offset X,Y,Z in uT (default 18,-25,12)");
  b->add_option("--scale", c->scale, "injected per-axis scale SX,SY,SZ (default 1,1,1)");
  b->add_flag("--soft", c->soft, "the protocol's soft-iron case: --scale 1.04,0.97,1.00");
  b->add_flag("--gt-tilt", c->o.gt_tilt, "accelerometer := ground-truth gravity direction x 9.81 m/s^2");
  b->add_option("--every", c->o.every_s, "unlock slot spacing, s")->capture_default_str();
  b->add_option("--first", c->o.first_s, "first unlock slot, trial time in s")->capture_default_str();
  b->add_option("--phone-noise", c->o.phone_noise_deg, "1-sigma of the phone heading error, degrees")
      ->capture_default_str();
  b->add_option("--bad-phone", c->o.bad_phone,
                "share of unlocks that are bad (a third each landscape, magnetic anomaly, head turn)")
      ->capture_default_str();
  b->add_option("--seed", c->o.seed, "random seed: same trial, options and seed, same bytes")->capture_default_str();
  b->add_option("--user", c->o.user, "user id")->capture_default_str();
  b->add_option("--device-side", c->o.side, "which bud the sensor plays: left or right")->capture_default_str();
  b->add_option("--start", c->start, "UTC time of t_s = 0, YYYY-MM-DDTHH:MM:SS[.f]Z")->capture_default_str();
  b->callback([c, exit_code] {
    exit_promptly_on_stop("import");
    *exit_code = import_broad(*c);
  });
}

}  // namespace earmag::cli
