#include "replay/lockstep_transport.h"

#include "msgs/message_catalog.h"

#include <algorithm>

namespace earmag::replay {
namespace {

class Writer final : public host::TransportWriter {
 public:
  Writer(std::string topic, std::string type, std::string tag, const host::Clock& clock,
         std::deque<LockstepTransport::Published>& outbox)
      : topic_(std::move(topic)), type_(std::move(type)), tag_(std::move(tag)), clock_(clock), outbox_(outbox) {}
  Status write(const uint8_t* cdr, size_t size) override {
    outbox_.push_back(LockstepTransport::Published{topic_, type_, std::vector<uint8_t>(cdr, cdr + size),
                                                   clock_.now_ns(), tag_});
    return Status::Ok();
  }

 private:
  std::string topic_, type_, tag_;
  const host::Clock& clock_;
  std::deque<LockstepTransport::Published>& outbox_;
};

class Reader final : public host::TransportReader {
 public:
  explicit Reader(std::shared_ptr<LockstepTransport::Subscriber> s) : s_(std::move(s)) {}
  ~Reader() override { s_->closed = true; }
  uint64_t lost() const override { return 0; }  // nothing is ever lost in process
  Status enable() override {
    s_->enabled = true;
    return Status::Ok();
  }

 private:
  std::shared_ptr<LockstepTransport::Subscriber> s_;
};

}  // namespace

Result<std::unique_ptr<host::TransportWriter>> LockstepTransport::open_writer(const std::string& topic,
                                                                              const std::string& type_name,
                                                                              const std::string& writer_tag) {
  auto it = writer_types_.find(topic);
  if (it != writer_types_.end() && it->second != type_name)
    return make_error("topic '" + topic + "' already carries " + it->second + ", not " + type_name);
  writer_types_[topic] = type_name;
  return std::unique_ptr<host::TransportWriter>(new Writer(topic, type_name, writer_tag, clock_, outbox_));
}

Result<std::unique_ptr<host::TransportReader>> LockstepTransport::open_reader(const std::string& topic,
                                                                              const std::string& type_name,
                                                                              Delivery delivery) {
  auto sub = std::make_shared<Subscriber>();
  sub->type_name = type_name;
  sub->delivery = std::move(delivery);
  const msgs::MessageType* type = msgs::find_type(type_name);
  sub->in_shard_only = !shard_.everyone() && type != nullptr && dds::split_by_shard(type->key);
  readers_[topic].push_back(sub);
  return std::unique_ptr<host::TransportReader>(new Reader(sub));
}

size_t LockstepTransport::deliver(const std::string& topic, const std::vector<uint8_t>& cdr,
                                  int64_t source_time_ns, const std::string& writer) {
  auto it = readers_.find(topic);
  if (it == readers_.end()) return 0;
  auto& subs = it->second;
  subs.erase(std::remove_if(subs.begin(), subs.end(), [](const auto& s) { return s->closed; }), subs.end());
  size_t n = 0;
  host::Payload payload;  // one copy for every reader, made when the first takes it
  // By index: a delivery may not open readers, but stay safe if one does.
  for (size_t i = 0; i < subs.size(); ++i) {
    const auto sub = subs[i];
    if (!sub->enabled || sub->closed) continue;
    if (sub->in_shard_only && !dds::in_shard(cdr.data(), cdr.size(), shard_)) continue;
    if (!payload) payload = std::make_shared<const std::vector<uint8_t>>(cdr);
    sub->delivery(payload, source_time_ns, writer);
    ++n;
  }
  return n;
}

bool LockstepTransport::take(Published* out) {
  if (outbox_.empty()) return false;
  *out = std::move(outbox_.front());
  outbox_.pop_front();
  return true;
}

std::map<std::string, std::string> LockstepTransport::reader_types() const {
  std::map<std::string, std::string> out;
  for (const auto& [topic, subs] : readers_)
    for (const auto& s : subs)
      if (!s->closed) out[topic] = s->type_name;
  return out;
}

std::map<std::string, std::string> LockstepTransport::writer_types() const { return writer_types_; }

}  // namespace earmag::replay
