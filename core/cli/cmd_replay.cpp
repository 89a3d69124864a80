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

int replay(const ReplayOptions& o) {
  auto reader = mcap::Reader::open(o.file);
  if (!reader) {
    std::cerr << "earmag replay: " << reader.error().message << "\n";
    return kExitFailure;
  }
  std::map<std::string, std::string> remap;
  for (const auto& r : o.remaps) {
    const auto eq = r.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == r.size()) {
      std::cerr << "earmag replay: --remap wants FROM=TO, got '" << r << "'\n";
      return kExitUsage;
    }
    remap[r.substr(0, eq)] = r.substr(eq + 1);
  }
  const std::set<std::string> wanted = split(o.topics);
  auto ctx = dds::DdsContext::create(o.dds.participant("earmag replay"));
  if (!ctx) {
    std::cerr << "earmag replay: " << ctx.error().message << "\n";
    return kExitDds;
  }
  const dds::TopicNames names(o.dds.topic_namespace, remap);
  std::map<uint16_t, std::unique_ptr<dds::DdsWriter>> writers;  // channel id -> writer
  for (const auto& [id, ch] : reader->channels()) {
    if (!wanted.empty() && !wanted.count(ch.topic)) continue;
    const auto sit = reader->schemas().find(ch.schema_id);
    if (sit == reader->schemas().end() || msgs::find_type(sit->second.name) == nullptr || ch.message_encoding != "cdr") {
      std::fprintf(stderr, "earmag replay: skipping channel '%s' (not an earmag cdr type)\n", ch.topic.c_str());
      continue;
    }
    auto w = (*ctx)->create_writer(names.resolve(ch.topic), sit->second.name);
    if (!w) {
      std::cerr << "earmag replay: " << w.error().message << "\n";
      return kExitDds;
    }
    writers.emplace(id, std::move(*w));
  }
  for (const auto& t : wanted) {
    bool found = false;
    for (const auto& [id, ch] : reader->channels()) found = found || ch.topic == t;
    if (!found) {
      std::cerr << "earmag replay: the recording has no topic '" << t << "'\n";
      return kExitUsage;
    }
  }
  if (writers.empty()) {
    std::cerr << "earmag replay: nothing to replay\n";
    return kExitNoData;
  }
  // Wait for subscribers on every writer's topic: at least --wait-for each,
  // and --wait-for-topic's count where given (a topic several hosts read: a
  // host that matches after the first sample misses it).
  std::map<std::string, int> need_on;
  for (const auto& spec : o.wait_for_topic) {
    const auto eq = spec.rfind('=');
    char* end = nullptr;
    const long n = eq == std::string::npos ? 0 : std::strtol(spec.c_str() + eq + 1, &end, 10);
    if (eq == std::string::npos || eq == 0 || *end != '\0' || n <= 0 || n > 1000) {
      std::cerr << "earmag replay: --wait-for-topic wants TOPIC=N (N 1..1000), got '" << spec << "'\n";
      return kExitUsage;
    }
    need_on[spec.substr(0, eq)] = static_cast<int>(n);
  }
  if (o.wait_for > 0 || !need_on.empty()) {
    const auto start = Clock::now();
    for (;;) {
      std::string short_topic;
      for (const auto& [id, w] : writers) {
        const std::string& topic = reader->channels().at(id).topic;
        auto it = need_on.find(topic);
        const int need = std::max(o.wait_for, it == need_on.end() ? 0 : it->second);
        if (w->matched_readers() < need) short_topic = topic;
      }
      if (short_topic.empty()) break;
      if (Clock::now() - start > std::chrono::seconds(60)) {
        std::cerr << "earmag replay: too few subscribers on " << short_topic << " after 60 s\n";
        return kExitNoData;
      }
      if (poll_stop() != 0) return kExitInterrupted;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  const auto messages = reader->messages_by_log_time();
  if (messages.empty()) return kExitNoData;
  const uint64_t t_first = messages.front().log_time, t_last = messages.back().log_time;
  const uint64_t t_start = t_first + static_cast<uint64_t>(o.start_offset_s * 1e9);
  const double span_s = static_cast<double>(t_last - t_first) * 1e-9;
  uint64_t sent = 0, failed = 0;
  bool interrupted = false;
  do {
    const auto wall0 = Clock::now();
    auto next_line = wall0;
    for (const auto& m : messages) {
      if (m.log_time < t_start) continue;
      auto it = writers.find(m.channel_id);
      if (it == writers.end()) continue;
      const double at_s = static_cast<double>(m.log_time - t_start) * 1e-9;
      if (o.rate > 0)
        std::this_thread::sleep_until(wall0 + std::chrono::duration_cast<Clock::duration>(
                                                  std::chrono::duration<double>(at_s / o.rate)));
      if (!it->second->write(m.data, m.size)) ++failed;
      ++sent;
      if (Clock::now() >= next_line) {
        next_line = Clock::now() + std::chrono::milliseconds(500);
        if (!o.quiet) {
          const double pos = static_cast<double>(m.log_time - t_first) * 1e-9;
          const int bar = span_s > 0 ? static_cast<int>(30 * pos / span_s) : 30;
          std::fprintf(stderr, "\r[%-30s] %7.1f / %.1f s  %llu sent", std::string(static_cast<size_t>(bar), '#').c_str(),
                       pos, span_s, static_cast<unsigned long long>(sent));
        }
        if (poll_stop() != 0) {
          interrupted = true;
          break;
        }
      }
    }
  } while (o.loop && !interrupted);
  if (!o.quiet) std::fprintf(stderr, "\n");
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // reliable samples in flight
  writers.clear();
  std::printf("earmag replay: %llu messages sent from %s (%llu refused by DDS)\n",
              static_cast<unsigned long long>(sent), o.file.c_str(), static_cast<unsigned long long>(failed));
  return interrupted ? kExitInterrupted : (failed ? kExitFailure : kExitOk);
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
    *exit_code = run_lockstep_replay(*ls);
  });
}

}  // namespace earmag::cli
