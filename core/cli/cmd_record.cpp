// `earmag record`: DDS topics to an MCAP recording until stopped or a duration.
//
// Each topic is read with its type's QoS (so the current calibration of every
// device, a durable topic, is recorded as the recorder joins). Samples are
// queued by the DDS threads and written by this thread; on SIGINT the readers
// are closed first, the queue drained, and the file finalised, so nothing
// received before a clean stop is lost.
#include "cli/commands.h"
#include "cli/common.h"
#include "cli/exit_codes.h"
#include "cli/signals.h"
#include "dds/dds_context.h"
#include "msgs/message_catalog.h"
#include "recording/recording_writer.h"

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>

namespace earmag::cli {
namespace {
using Clock = std::chrono::steady_clock;

struct RecordOptions {
  DdsOptions dds;
  std::string out;
  std::string topics;  // comma-separated logical topics; empty: every standard topic
  double duration_s = 0;
  bool quiet = false;
};

struct Pending {
  std::string topic;
  std::string type_name;
  int64_t log_time_ns;
  int64_t publish_time_ns;
  std::vector<uint8_t> cdr;
};

int64_t unix_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string human_bytes(uint64_t b) {
  char buf[32];
  if (b < 10 * 1024) std::snprintf(buf, sizeof buf, "%llu B", static_cast<unsigned long long>(b));
  else if (b < 10 * 1024 * 1024) std::snprintf(buf, sizeof buf, "%.1f KiB", static_cast<double>(b) / 1024);
  else std::snprintf(buf, sizeof buf, "%.1f MiB", static_cast<double>(b) / 1048576);
  return buf;
}

using TopicList = std::vector<std::pair<std::string, std::string>>;  // logical topic, type
using Stats = std::map<std::string, std::pair<uint64_t, uint64_t>>;   // topic -> messages, bytes

// --topics as standard topics with their types (all of them by default);
// empty after saying why on stderr.
std::optional<TopicList> topics_to_record(const RecordOptions& o) {
  TopicList topics;
  if (o.topics.empty()) {
    for (const auto& t : msgs::standard_topics()) topics.emplace_back(t.topic, t.type_name);
    return topics;
  }
  std::stringstream ss(o.topics);
  std::string t;
  while (std::getline(ss, t, ',')) {
    if (t.empty()) continue;
    const char* type = msgs::type_of_standard_topic(t);
    if (type == nullptr) {
      std::cerr << "earmag record: '" << t << "' is not a standard topic (see docs/topics.md)\n";
      return std::nullopt;
    }
    topics.emplace_back(t, type);
  }
  return topics;
}

// Samples are queued by the DDS threads and written to the file by this one.
class Recorder {
 public:
  explicit Recorder(recording::RecordingWriter& writer) : writer_(writer) {}

  void push(Pending p) {
    std::lock_guard<std::mutex> lock(m_);
    queue_.push_back(std::move(p));
    cv_.notify_one();
  }
  // What is queued, after waiting up to 100 ms for something.
  std::deque<Pending> wait_for_batch() {
    std::deque<Pending> batch;
    std::unique_lock<std::mutex> lock(m_);
    cv_.wait_for(lock, std::chrono::milliseconds(100), [&] { return !queue_.empty(); });
    batch.swap(queue_);
    return batch;
  }
  std::deque<Pending> take_rest() {
    std::deque<Pending> rest;
    std::lock_guard<std::mutex> lock(m_);
    rest.swap(queue_);
    return rest;
  }
  Status write(std::deque<Pending>& batch) {
    for (auto& p : batch) {
      if (Status s = writer_.write(p.topic, p.type_name, static_cast<uint64_t>(p.log_time_ns),
                                   static_cast<uint64_t>(p.publish_time_ns > 0 ? p.publish_time_ns : p.log_time_ns),
                                   p.cdr);
          !s)
        return s;
      auto& st = stats_[p.topic];
      ++st.first;
      st.second += p.cdr.size();
    }
    batch.clear();
    return Status::Ok();
  }
  const Stats& stats() const { return stats_; }

 private:
  recording::RecordingWriter& writer_;
  std::mutex m_;
  std::condition_variable cv_;
  std::deque<Pending> queue_;
  Stats stats_;
};

using Readers = std::vector<std::unique_ptr<dds::DdsReader>>;

// A reader per topic with its type's QoS; false after saying why on stderr.
bool subscribe(dds::DdsContext& ctx, const RecordOptions& o, const TopicList& topics, Recorder& recorder,
               Readers& readers) {
  for (const auto& [topic, type] : topics) {
    auto r = ctx.create_reader(o.dds.topics().resolve(topic), type,
                               [&recorder, topic = topic, type = type](const dds::DdsReader::Sample& s) {
                                 recorder.push({topic, type, unix_ns(), s.source_time_ns, s.cdr});
                               });
    if (!r) {
      std::cerr << "earmag record: " << r.error().message << "\n";
      return false;
    }
    readers.push_back(std::move(*r));
  }
  return true;
}

void print_live_line(const Stats& stats, double elapsed_s) {
  std::string line;
  for (const auto& [t, st] : stats) line += "  " + t + " " + std::to_string(st.first) + " (" + human_bytes(st.second) + ")";
  std::fprintf(stderr, "\r%6.1f s%s   ", elapsed_s, line.c_str());
}

// Writes batches until a stop signal, --duration or a write error; the exit code so far.
int record_until_stopped(const RecordOptions& o, Recorder& recorder) {
  const auto start = Clock::now();
  auto next_line = start + std::chrono::seconds(1);
  for (;;) {
    std::deque<Pending> batch = recorder.wait_for_batch();
    if (Status s = recorder.write(batch); !s) {
      std::cerr << "\nearmag record: " << s.message() << "\n";
      return kExitFailure;
    }
    const auto now = Clock::now();
    if (!o.quiet && now >= next_line) {
      next_line = now + std::chrono::seconds(1);
      print_live_line(recorder.stats(), std::chrono::duration<double>(now - start).count());
    }
    if (poll_stop() != 0) return kExitOk;
    if (o.duration_s > 0 && std::chrono::duration<double>(now - start).count() >= o.duration_s) return kExitOk;
  }
}

void print_totals(const std::string& out, const Stats& stats) {
  uint64_t total = 0;
  for (const auto& [t, st] : stats) total += st.first;
  std::printf("earmag record: %s: %llu messages\n", out.c_str(), static_cast<unsigned long long>(total));
  for (const auto& [t, st] : stats)
    std::printf("  %-22s %10llu  %s\n", t.c_str(), static_cast<unsigned long long>(st.first), human_bytes(st.second).c_str());
}

int record(const RecordOptions& o) {
  const auto topics = topics_to_record(o);
  if (!topics) return kExitUsage;
  auto writer = recording::RecordingWriter::open(o.out, "earmag record", o.dds.topic_namespace);
  if (!writer) {
    std::cerr << "earmag record: " << writer.error().message << "\n";
    return kExitFailure;
  }
  auto ctx = open_dds(o.dds, "earmag record");
  if (!ctx) return kExitDds;
  Recorder recorder(*writer);
  Readers readers;
  if (!subscribe(*ctx, o, *topics, recorder, readers)) return kExitDds;
  std::fprintf(stderr, "earmag record: %zu topic(s) on %s -> %s\n", topics->size(), ctx->description().c_str(),
               o.out.c_str());

  int rc = record_until_stopped(o, recorder);
  // Close the readers first (no callback can run after), then write what they left.
  for (const auto& r : readers) report_dds_loss("earmag record", *r);
  readers.clear();
  std::deque<Pending> rest = recorder.take_rest();
  if (rc == kExitOk) {
    if (Status s = recorder.write(rest); !s) {
      std::cerr << "earmag record: " << s.message() << "\n";
      rc = kExitFailure;
    }
  }
  if (Status s = writer->close(); !s) {
    std::cerr << "earmag record: " << s.message() << "\n";
    return kExitFailure;
  }
  if (!o.quiet) std::fprintf(stderr, "\n");
  print_totals(o.out, recorder.stats());
  return rc;
}

}  // namespace

void add_record_command(CLI::App& app, int* exit_code) {
  auto o = std::make_shared<RecordOptions>();
  CLI::App* cmd = app.add_subcommand("record", "Record DDS topics to an MCAP file until Ctrl-C or --duration");
  cmd->add_option("-o,--out", o->out, "the MCAP file to write")->required();
  cmd->add_option("--topics", o->topics, "comma-separated logical topics (default: every standard topic)");
  cmd->add_option("--duration", o->duration_s, "stop after this many seconds")->check(CLI::NonNegativeNumber);
  cmd->add_flag("-q,--quiet", o->quiet, "no live line");
  add_dds_options(*cmd, o->dds);
  cmd->callback([o, exit_code] { *exit_code = record(*o); });
}

}  // namespace earmag::cli
