#include "host/topic_ingress.h"

#include "dds/capacity.h"
#include "dds/cdr_header.h"
#include "host/clock.h"
#include "msgs/message_catalog.h"

#include <spdlog/spdlog.h>

#include <algorithm>

namespace earmag::host {
namespace {

constexpr size_t kRefusedNamed = 16;  // idl/diagnostics.idl: IngressDiagnostics.refused
constexpr size_t kWorstNamed = 16;    // IngressDiagnostics.worst

}  // namespace

TopicIngress::TopicIngress(std::string topic, std::string type_name, CapacityGate* gate)
    : topic_(std::move(topic)), type_name_(std::move(type_name)), gate_(gate) {}

Result<std::unique_ptr<TopicIngress>> TopicIngress::open(dds::DdsContext& ctx,
                                                         const std::string& topic,
                                                         const std::string& type_name,
                                                         CapacityGate* gate, bool identify_writers) {
  const msgs::MessageType* type = msgs::find_type(type_name);
  if (type == nullptr) return make_error("unknown message type '" + type_name + "'");
  std::unique_ptr<TopicIngress> in(new TopicIngress(topic, type_name, gate));
  const std::string key = type->key;
  in->is_batch_ = type_name == "earmag::msg::MagBatch" || type_name == "earmag::msg::ImuBatch";
  in->durable_ = type->qos == msgs::QosClass::kDurable;
  if (gate != nullptr && !in->durable_ && key == "device_id") in->id_kind_ = IdKind::kDevice;
  if (gate != nullptr && !in->durable_ && key == "user_id") in->id_kind_ = IdKind::kUser;
  if (in->is_batch_) in->sequences_.emplace(dds::instance_limit(ctx.capacity(), key));
  TopicIngress* self = in.get();
  auto reader = ctx.create_reader(
      topic, type_name,
      [self](const dds::DdsReader::Sample& s) { self->on_sample(s.cdr, s.source_time_ns, s.writer); },
      /*enabled=*/false, identify_writers);
  if (!reader) return reader.error();
  in->reader_ = std::move(*reader);
  return in;
}

TopicIngress::~TopicIngress() {
  // Outside the mutex: deleting the reader waits for a running callback,
  // which takes the mutex.
  reader_.reset();
}

TopicIngress::SubscriptionId TopicIngress::subscribe(Transport::Delivery delivery) {
  std::lock_guard<std::mutex> lock(mutex_);
  const SubscriptionId id = next_id_++;
  subscriptions_[id] = Subscription{std::move(delivery), false};
  return id;
}

Status TopicIngress::enable(SubscriptionId id) {
  bool enable_reader = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = subscriptions_.find(id);
    if (it == subscriptions_.end() || it->second.enabled) return Status::Ok();
    it->second.enabled = true;
    // What a late joiner would have been sent: the newest sample of each key.
    for (const auto& [key, kept] : durable_latest_) it->second.delivery(kept.cdr, kept.source_time_ns, kept.writer);
    delivered_ += durable_latest_.size();
    enable_reader = !reader_enabled_;
    reader_enabled_ = true;
  }
  // DDS may deliver from inside enable(); the callback takes the mutex.
  if (enable_reader) return reader_->enable();
  return Status::Ok();
}

bool TopicIngress::unsubscribe(SubscriptionId id) {
  std::lock_guard<std::mutex> lock(mutex_);
  subscriptions_.erase(id);
  return subscriptions_.empty();
}

uint64_t TopicIngress::lost() const { return reader_->loss().total() + over_capacity_.load(); }

bool TopicIngress::admit(const std::vector<uint8_t>& cdr, int64_t now_ns) {
  if (is_batch_) {
    // Malformed bytes go on to the plugins, which reject and count them.
    const auto header = dds::cdr_batch_header(cdr.data(), cdr.size());
    if (!header) return true;
    if (id_kind_ && !gate_->admit(*id_kind_, header->device_id, now_ns)) {
      note_refused(header->device_id);
      return false;
    }
    sequences_->on_packet(header->device_id, header->packet_sequence, now_ns);
    return true;
  }
  if (!id_kind_) return true;
  const auto id = dds::cdr_leading_string(cdr.data(), cdr.size());
  if (!id || gate_->admit(*id_kind_, *id, now_ns)) return true;
  note_refused(*id);
  return false;
}

void TopicIngress::note_refused(std::string_view id) {
  ++over_capacity_;
  // Each refused id is named in the log once (diagnostics keep counting it);
  // past kWarnedNamed ids the log says so once and names no more.
  constexpr size_t kWarnedNamed = 1024;
  if (warned_.size() < kWarnedNamed && warned_.emplace(id).second) {
    spdlog::warn("{}: at capacity ({} {}s): refused '{}'", topic_,
                 gate_->capacity(*id_kind_), *id_kind_ == IdKind::kDevice ? "device" : "user",
                 std::string(id));
    if (warned_.size() == kWarnedNamed)
      spdlog::warn("{}: {} ids refused at capacity; further ones are counted, not logged", topic_,
                   kWarnedNamed);
  }
  auto it = std::find(refused_.begin(), refused_.end(), id);
  if (it != refused_.end()) refused_.erase(it);  // moves to the back: newest last
  refused_.emplace_back(id);
  if (refused_.size() > kRefusedNamed) refused_.pop_front();
}

void TopicIngress::on_sample(const std::vector<uint8_t>& cdr, int64_t source_time_ns, const std::string& writer) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++received_;
  if (!admit(cdr, monotonic_ns())) return;
  const Payload payload = std::make_shared<const std::vector<uint8_t>>(cdr);
  if (durable_) {
    if (const auto key = dds::cdr_leading_string(cdr.data(), cdr.size())) {
      const size_t bound = 4 * static_cast<size_t>(gate_ ? gate_->capacity(IdKind::kDevice) : 1024);
      auto it = durable_latest_.find(*key);
      if (it != durable_latest_.end()) it->second = Kept{payload, source_time_ns, writer};
      else if (durable_latest_.size() < bound) durable_latest_.emplace(std::string(*key), Kept{payload, source_time_ns, writer});
    }
  }
  for (auto& [id, sub] : subscriptions_) {
    if (!sub.enabled) continue;
    sub.delivery(payload, source_time_ns, writer);
    ++delivered_;
  }
}

msg::IngressDiagnostics TopicIngress::snapshot(const std::string& host_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  msg::IngressDiagnostics d;
  d.host_id(host_id);
  d.topic(topic_.substr(0, 128));
  d.type_name(type_name_.substr(0, 64));
  d.readers(static_cast<uint32_t>(subscriptions_.size()));
  d.received(received_);
  d.delivered(delivered_);
  const auto loss = reader_->loss();
  d.dds_lost(loss.lost);
  d.dds_rejected_instances(loss.rejected_instances);
  d.dds_rejected_samples(loss.rejected_samples);
  d.dds_rejected_per_instance(loss.rejected_per_instance);
  d.over_capacity(over_capacity_.load());
  if (sequences_) {
    d.missing_packets(sequences_->totals().missing);
    d.reordered_packets(sequences_->totals().reordered);
    d.sequence_resets(sequences_->totals().resets);
    for (const auto& w : sequences_->worst(kWorstNamed)) {
      msg::IdLoss l;
      l.id(w.id.substr(0, 64));
      l.missing_packets(w.missing);
      l.reordered_packets(w.reordered);
      d.worst().push_back(l);
    }
  }
  if (id_kind_) {
    d.capacity(gate_->capacity(*id_kind_));
    d.admitted(gate_->admitted(*id_kind_));
  }
  for (const auto& id : refused_) d.refused().push_back(id.substr(0, 64));
  return d;
}

}  // namespace earmag::host
