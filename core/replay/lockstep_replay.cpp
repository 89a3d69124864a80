#include "replay/lockstep_replay.h"

#include "host/sample_time_timers.h"
#include "mcap/mcap_reader.h"
#include "msgs/message_catalog.h"
#include "recording/recording_writer.h"
#include "replay/lockstep_transport.h"

#include <cmath>
#include <set>

namespace earmag::replay {
namespace {

// The logical topic of a resolved name, for the output recording's channels.
std::string logical_topic(const std::string& resolved, const std::string& ns) {
  if (!ns.empty() && resolved.size() > ns.size() + 1 && resolved.compare(0, ns.size(), ns) == 0 &&
      resolved[ns.size()] == '/')
    return resolved.substr(ns.size() + 1);
  return resolved;
}

struct InputChannel {
  std::string resolved;
  std::string logical;
  std::string type_name;
};

}  // namespace

Result<LockstepReport> run_lockstep(const config::HostConfig& config, const LockstepOptions& o,
                                    const LockstepProgress& progress, host::StartFailure* failure) {
  auto fail = [&](host::StartFailure kind, Error e) {
    if (failure != nullptr) *failure = kind;
    return e;
  };
  LockstepReport report;
  auto reader = mcap::Reader::open(o.input, o.recover ? mcap::ReadOptions::recovering() : mcap::ReadOptions::strict());
  if (!reader) return fail(host::StartFailure::kNone, reader.error());
  if (reader->damage()) report.damage = reader->damage()->message;
  const std::optional<mcap::Reader::TimeRange> span = reader->log_time_range();
  if (!span) return fail(host::StartFailure::kNone, make_error(o.input + ": the recording holds no messages"));

  host::StartFailure prep_failure = host::StartFailure::kNone;
  auto host = host::Host::prepare(config, &prep_failure);
  if (!host) return fail(prep_failure, host.error());

  const uint64_t t_first = span->first;
  const uint64_t t_begin = t_first + static_cast<uint64_t>(std::llround(std::max(0.0, o.start_offset_s) * 1e9));
  const uint64_t t_end = o.duration_s > 0 ? t_begin + static_cast<uint64_t>(std::llround(o.duration_s * 1e9))
                                          : span->last;
  host::ManualClock clock;
  clock.advance_to(static_cast<int64_t>(t_begin));
  LockstepTransport transport(clock, config.shard);

  auto out = recording::RecordingWriter::open(o.output, "earmag replay --lockstep", config.topic_namespace);
  if (!out) return fail(host::StartFailure::kNone, out.error());
  Status write_status;
  auto record = [&](const std::string& logical, const std::string& type, uint64_t log_ns, uint64_t pub_ns,
                    const std::vector<uint8_t>& cdr) {
    if (!write_status) return;
    write_status = out->write(logical, type, log_ns, pub_ns, cdr);
  };
  // Everything the plugins published (and, when deliver, what it causes)
  // before the next input; after the host stopped there is no one to deliver to.
  auto drain_outputs = [&](bool deliver) {
    LockstepTransport::Published p;
    while (transport.take(&p)) {
      const std::string logical = logical_topic(p.topic, config.topic_namespace);
      ++report.outputs;
      ++report.outputs_per_topic[logical];
      record(logical, p.type_name, static_cast<uint64_t>(p.time_ns), static_cast<uint64_t>(p.time_ns), p.cdr);
      if (deliver) report.deliveries += transport.deliver(p.topic, p.cdr, p.time_ns, p.writer);
    }
  };
  auto drain = [&] { drain_outputs(true); };
  host::SampleTimeTimers timers(clock, drain);
  host::HostRuntime runtime;
  runtime.transport = &transport;
  runtime.clock = &clock;
  runtime.timers = &timers;
  runtime.inline_execution = true;
  if (Status s = (*host)->start_with(runtime); !s) return fail((*host)->failure(), s.error());

  // Which recorded channels go in, and where.
  const auto produced = transport.writer_types();
  const auto read = transport.reader_types();
  const dds::TopicNames names(config.topic_namespace);
  std::map<uint16_t, InputChannel> inputs;
  for (const auto& [id, ch] : reader->channels()) {
    const auto sit = reader->schemas().find(ch.schema_id);
    const std::string type = sit == reader->schemas().end() ? std::string() : sit->second.name;
    if (ch.message_encoding != "cdr" || msgs::find_type(type) == nullptr) {
      report.skipped_topics.push_back(ch.topic + " (not an earmag cdr type)");
      continue;
    }
    const std::string resolved = names.resolve(ch.topic);
    if (produced.count(resolved)) {
      report.skipped_topics.push_back(ch.topic + " (produced by the replayed plugins)");
      continue;
    }
    auto rt = read.find(resolved);
    if (rt != read.end() && rt->second != type) {
      (*host)->stop();
      return fail(host::StartFailure::kConfig,
                  make_error(o.input + ": topic '" + ch.topic + "' carries " + type + ", but a plugin reads it as " +
                             rt->second));
    }
    inputs.emplace(id, InputChannel{resolved, ch.topic, type});
  }
  drain();  // what the plugins published on activation (restored calibrations)

  const double period_s = config.diagnostics_period_s;
  const int64_t diag_period_ns = period_s > 0 ? static_cast<int64_t>(std::llround(period_s * 1e9)) : 0;
  int64_t next_diag = static_cast<int64_t>(t_begin) + diag_period_ns;
  report.recording_span_s = static_cast<double>(t_end - t_begin) * 1e-9;
  std::vector<uint8_t> bytes;
  uint64_t n = 0;
  // The recording is read chunk by chunk in log-time order (bounded memory).
  const Status read_status = reader->for_each(mcap::Reader::Order::kLogTime, [&](const mcap::MessageView& m) {
    if (m.log_time < t_begin) return true;
    if (m.log_time > t_end) return false;
    auto it = inputs.find(m.channel_id);
    if (it == inputs.end()) return true;
    const auto t = static_cast<int64_t>(m.log_time);
    while (diag_period_ns > 0 && next_diag <= t) {
      timers.advance_to(next_diag);
      drain();
      (*host)->publish_diagnostics();
      drain();
      next_diag += diag_period_ns;
    }
    timers.advance_to(t);
    drain();
    bytes.assign(m.data, m.data + m.size);
    ++report.input_messages;
    if (!o.outputs_only) record(it->second.logical, it->second.type_name, m.log_time, m.publish_time, bytes);
    const size_t got = transport.deliver(it->second.resolved, bytes, static_cast<int64_t>(m.publish_time));
    if (got == 0) ++report.unread_messages;
    report.deliveries += got;
    drain();
    if (progress && ++n % 20000 == 0) progress(static_cast<double>(m.log_time - t_begin) * 1e-9, report.recording_span_s);
    return write_status.ok();
  });
  for (const auto& inst : (*host)->instances()) report.instances.emplace_back(inst->name(), inst->snapshot());
  (*host)->stop();  // publishes the final diagnostics into the outbox
  drain_outputs(false);
  if (!read_status) return fail(host::StartFailure::kNone, read_status.error());
  if (!write_status) return fail(host::StartFailure::kNone, write_status.error());
  report.timer_firings = timers.fired();
  report.timer_skipped = timers.skipped();
  report.messages_written = out->message_count();
  if (Status s = out->close(); !s) return fail(host::StartFailure::kNone, s.error());
  report.bytes_written = out->bytes_written();
  if (progress) progress(report.recording_span_s, report.recording_span_s);
  return report;
}

}  // namespace earmag::replay
