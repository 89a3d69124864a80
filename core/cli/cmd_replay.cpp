// `earmag replay FILE`: a recording's topics back onto DDS with their
// original timing (timed mode). Each channel's type comes from its schema
// name and must be an earmag type; its topic is remapped and namespaced like
// any publisher's. With --lockstep the recording goes through the plugins of
// a host config in process instead (replay_lockstep.h).
#include "cli/commands.h"
#include "cli/common.h"
#include "cli/exit_codes.h"
#include "cli/replay_lockstep.h"
#include "cli/signals.h"
#include "dds/dds_context.h"
#include "mcap/mcap_reader.h"
#include "msgs/message_catalog.h"

#include <chrono>
#include <cstdio>
#include <iostream>
#include <cstdlib>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

namespace earmag::cli {
namespace {
using Clock = std::chrono::steady_clock;

struct ReplayOptions {
  DdsOptions dds;
  std::string file;
  double rate = 1.0;            // 0: as fast as possible
  bool loop = false;
  double start_offset_s = 0;
  std::string topics;           // comma-separated filter
  std::vector<std::string> remaps;  // from=to
  int wait_for = 0;
  std::vector<std::string> wait_for_topic;  // TOPIC=N: at least N subscribers on that topic
  bool quiet = false;
};

std::set<std::string> split(const std::string& s) {
  std::set<std::string> out;
  std::stringstream ss(s);
  std::string t;
  while (std::getline(ss, t, ','))
    if (!t.empty()) out.insert(t);
  return out;
}

// --remap FROM=TO pairs; empty after saying on stderr which one is malformed.
std::optional<std::map<std::string, std::string>> parse_remaps(const ReplayOptions& o) {
  std::map<std::string, std::string> remap;
  for (const auto& r : o.remaps) {
    const auto eq = r.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == r.size()) {
      std::cerr << "earmag replay: --remap wants FROM=TO, got '" << r << "'\n";
      return std::nullopt;
    }
    remap[r.substr(0, eq)] = r.substr(eq + 1);
  }
  return remap;
}

// --wait-for-topic TOPIC=N as topic -> N; empty after saying which one is malformed.
std::optional<std::map<std::string, int>> parse_wait_for_topic(const ReplayOptions& o) {
  std::map<std::string, int> need_on;
  for (const auto& spec : o.wait_for_topic) {
    const auto eq = spec.rfind('=');
    char* end = nullptr;
    const long n = eq == std::string::npos ? 0 : std::strtol(spec.c_str() + eq + 1, &end, 10);
    if (eq == std::string::npos || eq == 0 || *end != '\0' || n <= 0 || n > 1000) {
      std::cerr << "earmag replay: --wait-for-topic wants TOPIC=N (N 1..1000), got '" << spec << "'\n";
      return std::nullopt;
    }
    need_on[spec.substr(0, eq)] = static_cast<int>(n);
  }
  return need_on;
}

using Writers = std::map<uint16_t, std::unique_ptr<dds::DdsWriter>>;  // channel id -> writer

bool is_earmag_cdr_channel(const mcap::Reader& reader, const mcap::Channel& ch) {
  const auto sit = reader.schemas().find(ch.schema_id);
  return sit != reader.schemas().end() && msgs::find_type(sit->second.name) != nullptr &&
         ch.message_encoding == "cdr";
}

// A writer per wanted channel of an earmag type (the others are skipped, saying so);
// false after saying on stderr why a writer could not be made.
bool create_writers(const mcap::Reader& reader, dds::DdsContext& ctx, const dds::TopicNames& names,
                    const std::set<std::string>& wanted, Writers& writers) {
  for (const auto& [id, ch] : reader.channels()) {
    if (!wanted.empty() && !wanted.count(ch.topic)) continue;
    if (!is_earmag_cdr_channel(reader, ch)) {
      std::fprintf(stderr, "earmag replay: skipping channel '%s' (not an earmag cdr type)\n", ch.topic.c_str());
      continue;
    }
    auto w = ctx.create_writer(names.resolve(ch.topic), reader.schemas().at(ch.schema_id).name);
    if (!w) {
      std::cerr << "earmag replay: " << w.error().message << "\n";
      return false;
    }
    writers.emplace(id, std::move(*w));
  }
  return true;
}

// The first wanted topic the recording does not have, or "".
std::string missing_topic(const mcap::Reader& reader, const std::set<std::string>& wanted) {
  for (const auto& t : wanted) {
    bool found = false;
    for (const auto& [id, ch] : reader.channels()) found = found || ch.topic == t;
    if (!found) return t;
  }
  return "";
}

// Waits for subscribers on every writer's topic: at least --wait-for each,
// and --wait-for-topic's count where given (a topic several hosts read: a
// host that matches after the first sample misses it). kExitOk, or the exit
// code after saying why not.
int wait_for_subscribers(const ReplayOptions& o, const mcap::Reader& reader, const Writers& writers,
                         const std::map<std::string, int>& need_on) {
  if (o.wait_for <= 0 && need_on.empty()) return kExitOk;
  const auto start = Clock::now();
  for (;;) {
    std::string short_topic;
    for (const auto& [id, w] : writers) {
      const std::string& topic = reader.channels().at(id).topic;
      auto it = need_on.find(topic);
      const int need = std::max(o.wait_for, it == need_on.end() ? 0 : it->second);
      if (w->matched_readers() < need) short_topic = topic;
    }
    if (short_topic.empty()) return kExitOk;
    if (Clock::now() - start > std::chrono::seconds(60)) {
      std::cerr << "earmag replay: too few subscribers on " << short_topic << " after 60 s\n";
      return kExitNoData;
    }
    if (poll_stop() != 0) return kExitInterrupted;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

struct Sent {
  uint64_t sent = 0, failed = 0;
};

void print_progress(uint64_t pos_ns, uint64_t t_first, double span_s, uint64_t sent) {
  const double pos = static_cast<double>(pos_ns - t_first) * 1e-9;
  const int bar = span_s > 0 ? static_cast<int>(30 * pos / span_s) : 30;
  std::fprintf(stderr, "\r[%-30s] %7.1f / %.1f s  %llu sent", std::string(static_cast<size_t>(bar), '#').c_str(),
               pos, span_s, static_cast<unsigned long long>(sent));
}

// The messages at their recorded pace (once, or until stopped with --loop), read
// chunk by chunk; false when a stop signal cut it short, an Error when the file
// could not be read again.
Result<bool> play(const ReplayOptions& o, const mcap::Reader& reader, Writers& writers, Sent& n) {
  const mcap::Reader::TimeRange span = *reader.log_time_range();
  const uint64_t t_first = span.first;
  const uint64_t t_start = t_first + static_cast<uint64_t>(o.start_offset_s * 1e9);
  const double span_s = static_cast<double>(span.last - t_first) * 1e-9;
  bool stopped = false;
  do {
    const auto wall0 = Clock::now();
    auto next_line = wall0;
    const Status s = reader.for_each(mcap::Reader::Order::kLogTime, [&](const mcap::MessageView& m) {
      if (m.log_time < t_start) return true;
      auto it = writers.find(m.channel_id);
      if (it == writers.end()) return true;
      const double at_s = static_cast<double>(m.log_time - t_start) * 1e-9;
      // Waiting for the message's time (a gap in the recording may be minutes)
      // in slices, so that a stop signal ends the replay within a second.
      if (o.rate > 0) {
        const auto due = wall0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(at_s / o.rate));
        for (auto now = Clock::now(); now < due && !stopped; now = Clock::now())
          stopped = wait_for_stop(std::min(0.25, std::chrono::duration<double>(due - now).count())) != 0;
        if (stopped) return false;
      }
      if (!it->second->write(m.data, m.size)) ++n.failed;
      ++n.sent;
      if (Clock::now() >= next_line) {
        next_line = Clock::now() + std::chrono::milliseconds(500);
        if (!o.quiet) print_progress(m.log_time, t_first, span_s, n.sent);
        stopped = poll_stop() != 0;
      }
      return !stopped;
    });
    if (!s) return s.error();
  } while (o.loop && !stopped);
  return !stopped;
}

int replay(const ReplayOptions& o) {
  auto reader = mcap::Reader::open(o.file);
  if (!reader) {
    std::cerr << "earmag replay: " << reader.error().message << "\n";
    return kExitFailure;
  }
  const auto remap = parse_remaps(o);
  if (!remap) return kExitUsage;
  const std::set<std::string> wanted = split(o.topics);
  auto ctx = open_dds(o.dds, "earmag replay");
  if (!ctx) return kExitDds;
  Writers writers;
  if (!create_writers(*reader, *ctx, dds::TopicNames(o.dds.topic_namespace, *remap), wanted, writers))
    return kExitDds;
  if (const std::string t = missing_topic(*reader, wanted); !t.empty()) {
    std::cerr << "earmag replay: the recording has no topic '" << t << "'\n";
    return kExitUsage;
  }
  if (writers.empty()) {
    std::cerr << "earmag replay: nothing to replay\n";
    return kExitNoData;
  }
  const auto need_on = parse_wait_for_topic(o);
  if (!need_on) return kExitUsage;
  if (const int rc = wait_for_subscribers(o, *reader, writers, *need_on); rc != kExitOk) return rc;
  if (!reader->log_time_range()) return kExitNoData;
  Sent n;
  const Result<bool> finished = play(o, *reader, writers, n);
  if (!o.quiet) std::fprintf(stderr, "\n");
  if (!finished) {
    std::cerr << "earmag replay: " << finished.error().message << "\n";
    return kExitFailure;
  }
  const bool interrupted = !*finished;
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // reliable samples in flight
  writers.clear();
  std::printf("earmag replay: %llu messages sent from %s (%llu refused by DDS)\n",
              static_cast<unsigned long long>(n.sent), o.file.c_str(), static_cast<unsigned long long>(n.failed));
  return interrupted ? kExitInterrupted : (n.failed ? kExitFailure : kExitOk);
}

}  // namespace

void add_replay_command(CLI::App& app, int* exit_code) {
  auto o = std::make_shared<ReplayOptions>();
  auto ls = std::make_shared<LockstepCliOptions>();
  auto lockstep = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand(
      "replay", "Replay a recording over DDS with its original timing, or in lockstep through a host's plugins");
  cmd->add_option("file", o->file, "the MCAP recording")->required()->check(CLI::ExistingFile);
  cmd->add_option("--rate", o->rate, "speed: 1 real time, N times faster, 0 as fast as possible")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  cmd->add_flag("--loop", o->loop, "start again at the end until Ctrl-C");
  cmd->add_option("--start-offset", o->start_offset_s, "skip this many seconds of the recording")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--topics", o->topics, "comma-separated topics to replay (default: all)");
  cmd->add_option("--remap", o->remaps, "FROM=TO topic remap (repeatable)");
  cmd->add_option("--wait-for-topic", o->wait_for_topic,
                  "TOPIC=N: also wait for N subscribers on that topic (repeatable)");
  cmd->add_option("--wait-for", o->wait_for, "wait for N subscribers on every topic before the first message")
      ->check(CLI::Range(0, 1000));
  cmd->add_flag("-q,--quiet", o->quiet, "no progress bar");
  add_dds_options(*cmd, o->dds);
  auto* lock_opt = cmd->add_flag("--lockstep", *lockstep,
                                 "run the plugins of --config in process, deterministically, as fast as possible");
  cmd->add_option("--config", ls->config, "lockstep: host config with the plugins to run")
      ->check(CLI::ExistingFile)->needs(lock_opt);
  cmd->add_option("--out", ls->replay.output, "lockstep: the output recording (inputs and outputs)")->needs(lock_opt);
  cmd->add_flag("--outputs-only", ls->replay.outputs_only, "lockstep: leave the replayed inputs out of --out")
      ->needs(lock_opt);
  cmd->add_flag("--recover", ls->replay.recover, "lockstep: replay the complete prefix of a damaged recording")
      ->needs(lock_opt);
  cmd->add_option("--duration", ls->replay.duration_s, "lockstep: replay at most this many seconds")
      ->check(CLI::NonNegativeNumber)->needs(lock_opt);
  cmd->callback([o, ls, lockstep, cmd, exit_code] {
    if (!*lockstep) {
      *exit_code = replay(*o);
      return;
    }
    for (const char* timed : {"--rate", "--loop", "--topics", "--remap", "--wait-for", "--domain", "--namespace", "--profile"}) {
      if (cmd->count(timed) > 0) {
        std::cerr << "earmag replay: " << timed << " is for timed replay over DDS, not --lockstep\n";
        *exit_code = kExitUsage;
        return;
      }
    }
    if (ls->config.empty() || ls->replay.output.empty()) {
      std::cerr << "earmag replay: --lockstep needs --config and --out\n";
      *exit_code = kExitUsage;
      return;
    }
    ls->replay.input = o->file;
    ls->replay.start_offset_s = o->start_offset_s;
    ls->quiet = o->quiet;
    exit_promptly_on_stop("replay");
    *exit_code = run_lockstep_replay(*ls);
  });
}

}  // namespace earmag::cli
