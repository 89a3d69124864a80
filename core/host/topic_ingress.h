// One DDS reader per input topic of a host, fanned out to its plugins.
//
// Several stages read the same topics (raw/mag feeds reference_checks,
// drift_monitor and heading). Each used to open its own DDS reader, so every
// sample crossed DDS once per stage. A TopicIngress is the host's single
// reader of a topic: it takes each sample once, accounts for it — DDS's own
// loss by reason, admission at capacity (CapacityGate), the bridge's packet
// gaps (SequenceTracker, raw/mag and raw/imu) — and hands it to every enabled
// subscription. Subscriptions open paused like the readers they replace; the
// DDS reader is enabled with the first one. On durable topics (calibration)
// the newest sample of each key is kept, so a subscription enabled later gets
// what a late-joining DDS reader would have got; durable topics are never
// refused at capacity (a calibration restored for a device not present must
// not take a live device's place, nor be lost for one that comes later).
//
// Thread-safety: samples arrive on a Fast DDS thread; subscriptions are added,
// enabled and removed from the host's thread. One mutex orders them.
#pragma once

#include "dds/dds_context.h"
#include "earmag/messages.hpp"
#include "host/capacity_gate.h"
#include "host/sequence_tracker.h"
#include "host/transport.h"

#include <atomic>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace earmag::host {

class TopicIngress {
 public:
  // gate may be null (no admission). Creates the (paused) DDS reader.
  // identify_writers: deliveries name each sample's writer (a topic with a
  // host.authority); otherwise they name none.
  static Result<std::unique_ptr<TopicIngress>> open(dds::DdsContext& ctx, const std::string& topic,
                                                    const std::string& type_name, CapacityGate* gate,
                                                    bool identify_writers = false);
  ~TopicIngress();

  using SubscriptionId = uint64_t;
  SubscriptionId subscribe(Transport::Delivery delivery);
  Status enable(SubscriptionId id);
  // Returns true when no subscription is left.
  bool unsubscribe(SubscriptionId id);
  // Loss as one subscription sees it: everything lost before fan-out. Takes
  // no lock (a plugin's snapshot calls it under the plugin's own mutex, while
  // deliveries run under this ingress's mutex into that plugin).
  uint64_t lost() const;

  const std::string& topic() const { return topic_; }
  const std::string& type_name() const { return type_name_; }
  // Counters so far, for diagnostics/ingress (time fields are left to the caller).
  msg::IngressDiagnostics snapshot(const std::string& host_id) const;

 private:
  TopicIngress(std::string topic, std::string type_name, CapacityGate* gate);
  void on_sample(const std::vector<uint8_t>& cdr, int64_t source_time_ns, const std::string& writer);
  bool admit(const std::vector<uint8_t>& cdr, int64_t now_ns);
  void note_refused(std::string_view id);

  struct Subscription {
    Transport::Delivery delivery;
    bool enabled = false;
  };
  const std::string topic_;
  const std::string type_name_;
  CapacityGate* gate_;
  std::optional<IdKind> id_kind_;  // what the key is, when the gate applies
  bool is_batch_ = false;          // MagBatch/ImuBatch: packet_sequence tracked
  bool durable_ = false;
  std::unique_ptr<dds::DdsReader> reader_;

  mutable std::mutex mutex_;  // guards everything below
  std::map<SubscriptionId, Subscription> subscriptions_;
  SubscriptionId next_id_ = 1;
  bool reader_enabled_ = false;
  struct Kept {
    Payload cdr;
    int64_t source_time_ns;
    std::string writer;
  };
  std::map<std::string, Kept, std::less<>> durable_latest_;
  uint64_t received_ = 0, delivered_ = 0;
  std::atomic<uint64_t> over_capacity_{0};
  std::deque<std::string> refused_;  // distinct, newest last
  std::set<std::string> warned_;     // ids already named in the log (bounded)
  std::optional<SequenceTracker> sequences_;
};

}  // namespace earmag::host
