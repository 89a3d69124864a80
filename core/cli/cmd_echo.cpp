// `earmag echo TOPIC`: print every sample of a topic as one JSON line, live
// from DDS or (--from FILE) from a recording, in log-time order.
#include "cli/commands.h"
#include "cli/common.h"
#include "cli/exit_codes.h"
#include "cli/signals.h"
#include "mcap/mcap_reader.h"
#include "msgs/message_catalog.h"

#include <atomic>
#include <map>
#include <chrono>
#include <iostream>
#include <mutex>

namespace earmag::cli {
namespace {

struct EchoOptions {
  DdsOptions dds;
  std::string topic;
  std::string type;
  uint64_t count = 0;
  double timeout_s = 0;
  std::string from;  // a recording instead of DDS
  bool log_time = false;  // with from: add each message's log time (when it was recorded)
};

// The type of a topic: given, a standard topic, or a remapped one that ends
// like a standard topic ("bridge/raw/mag").
const char* infer_type(const std::string& topic) {
  if (const char* t = msgs::type_of_standard_topic(topic)) return t;
  const char* best = nullptr;
  size_t best_len = 0;
  for (const auto& s : msgs::standard_topics()) {
    const std::string suffix = std::string("/") + s.topic;
    if (topic.size() > suffix.size() &&
        topic.compare(topic.size() - suffix.size(), suffix.size(), suffix) == 0 &&
        suffix.size() > best_len) {
      best = s.type_name;
      best_len = suffix.size();
    }
  }
  return best;
}

// The recording's messages on the topic (its logical name, as recorded), in log-time order.
int echo_recording(const EchoOptions& o, const std::string& type, const msgs::MessageType& info) {
  auto reader = mcap::Reader::open(o.from);
  if (!reader) {
    std::cerr << "earmag echo: " << reader.error().message << "\n";
    return kExitFailure;
  }
  std::map<uint16_t, bool> wanted;
  for (const auto& [id, ch] : reader->channels()) {
    if (ch.topic != o.topic) continue;
    const auto schema = reader->schemas().find(ch.schema_id);
    if (schema == reader->schemas().end() || schema->second.name != type || ch.message_encoding != "cdr") {
      std::cerr << "earmag echo: " << o.from << ": topic '" << o.topic << "' does not carry " << type << " (cdr)\n";
      return kExitFailure;
    }
    wanted[id] = true;
  }
  uint64_t printed = 0, malformed = 0;
  const Status read = reader->for_each(mcap::Reader::Order::kLogTime, [&](const mcap::MessageView& m) {
    if (!wanted.count(m.channel_id)) return true;
    auto j = info.to_json(m.data, m.size);
    if (!j) {
      ++malformed;
      return true;
    }
    if (o.log_time) (*j)["log_time_ns"] = m.log_time;
    std::cout << j->dump() << "\n";
    return o.count == 0 || ++printed < o.count;
  });
  if (malformed > 0) std::cerr << "earmag echo: " << malformed << " malformed samples skipped\n";
  if (!read) {
    std::cerr << "earmag echo: " << read.error().message << "\n";
    return kExitFailure;
  }
  return kExitOk;
}

int echo(const EchoOptions& o) {
  std::string type = o.type;
  if (type.empty()) {
    const char* t = infer_type(o.topic);
    if (t == nullptr) {
      std::cerr << "earmag echo: cannot tell the type of '" << o.topic
                << "'; pass --type (earmag::msg::...)\n";
      return kExitUsage;
    }
    type = t;
  }
  const msgs::MessageType* info = msgs::find_type(type);
  if (info == nullptr) {
    std::cerr << "earmag echo: unknown type '" << type << "'\n";
    return kExitUsage;
  }
  if (!o.from.empty()) return echo_recording(o, type, *info);
  auto ctx = dds::DdsContext::create(o.dds.participant("earmag echo"));
  if (!ctx) {
    std::cerr << "earmag echo: " << ctx.error().message << "\n";
    return kExitDds;
  }
  const std::string dds_topic = o.dds.topics().resolve(o.topic);
  std::mutex out_mutex;
  std::atomic<uint64_t> printed{0};
  std::atomic<uint64_t> malformed{0};
  auto reader = (*ctx)->create_reader(dds_topic, type, [&](const dds::DdsReader::Sample& s) {
    auto j = info->to_json(s.cdr.data(), s.cdr.size());
    if (!j) {
      ++malformed;
      return;
    }
    std::lock_guard<std::mutex> lock(out_mutex);
    if (o.count > 0 && printed >= o.count) return;
    std::cout << j->dump() << "\n" << std::flush;
    ++printed;
  });
  if (!reader) {
    std::cerr << "earmag echo: " << reader.error().message << "\n";
    return kExitDds;
  }
  std::cerr << "earmag echo: " << dds_topic << " [" << type << "] on " << (*ctx)->description() << "\n";
  const auto start = std::chrono::steady_clock::now();
  int rc = kExitOk;
  for (;;) {
    if (o.count > 0 && printed >= o.count) break;
    if (o.timeout_s > 0 &&
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >= o.timeout_s) {
      rc = (o.count > 0 || printed == 0) ? kExitNoData : kExitOk;
      break;
    }
    if (wait_for_stop(0.05) != 0) break;
  }
  report_dds_loss("earmag echo", **reader);
  reader->reset();
  if (malformed > 0) std::cerr << "earmag echo: " << malformed << " malformed samples skipped\n";
  if (rc == kExitNoData)
    std::cerr << "earmag echo: " << printed << " sample(s) within " << o.timeout_s << " s\n";
  return rc;
}

}  // namespace

void add_echo_command(CLI::App& app, int* exit_code) {
  auto opts = std::make_shared<EchoOptions>();
  CLI::App* cmd = app.add_subcommand("echo", "Print a topic's samples as JSON lines");
  cmd->add_option("topic", opts->topic, "logical topic (raw/mag, heading, calibration, ...)")->required();
  cmd->add_option("--type", opts->type, "IDL type name, when the topic is not a standard one");
  cmd->add_option("-n,--count", opts->count, "exit after this many samples");
  cmd->add_option("--timeout", opts->timeout_s, "give up after this many seconds (exit 6 if short)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--from", opts->from, "print the topic's messages from this recording (MCAP) instead of DDS");
  cmd->add_flag("--log-time", opts->log_time,
                 "with --from: add log_time_ns, when the recorder received each message (ns since the epoch)")
      ->needs("--from");
  add_dds_options(*cmd, opts->dds);
  cmd->callback([opts, exit_code] { *exit_code = echo(*opts); });
}

}  // namespace earmag::cli
