#include "host/dds_transport.h"

namespace earmag::host {

class Writer final : public TransportWriter {
 public:
  explicit Writer(std::unique_ptr<dds::DdsWriter> w) : w_(std::move(w)) {}
  Status write(const uint8_t* cdr, size_t size) override { return w_->write(cdr, size); }

 private:
  std::unique_ptr<dds::DdsWriter> w_;
};

// A plugin's input: one subscription to the topic's shared ingress.
class IngressReader final : public TransportReader {
 public:
  IngressReader(DdsTransport* transport, TopicIngress* ingress, TopicIngress::SubscriptionId id)
      : transport_(transport), ingress_(ingress), id_(id) {}
  ~IngressReader() override { transport_->release(ingress_->topic(), id_); }
  uint64_t lost() const override { return ingress_->lost(); }
  Status enable() override { return ingress_->enable(id_); }

 private:
  DdsTransport* transport_;
  TopicIngress* ingress_;
  TopicIngress::SubscriptionId id_;
};

DdsTransport::DdsTransport(dds::DdsContext& ctx, double idle_timeout_s, std::set<std::string> identified_topics)
    : ctx_(ctx), gate_(ctx.capacity(), idle_timeout_s), identified_topics_(std::move(identified_topics)) {}

DdsTransport::~DdsTransport() = default;

Result<std::unique_ptr<TransportWriter>> DdsTransport::open_writer(const std::string& topic,
                                                                   const std::string& type_name,
                                                                   const std::string& writer_tag) {
  auto w = ctx_.create_writer(topic, type_name, writer_tag);
  if (!w) return w.error();
  return std::unique_ptr<TransportWriter>(new Writer(std::move(*w)));
}

Result<std::unique_ptr<TransportReader>> DdsTransport::open_reader(const std::string& topic,
                                                                   const std::string& type_name,
                                                                   Delivery delivery) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = ingress_.find(topic);
  if (it == ingress_.end()) {
    auto in = TopicIngress::open(ctx_, topic, type_name, &gate_, identified_topics_.count(topic) > 0);
    if (!in) return in.error();
    it = ingress_.emplace(topic, std::move(*in)).first;
  } else if (it->second->type_name() != type_name) {
    return make_error("topic '" + topic + "' already carries " + it->second->type_name() +
                      ", not " + type_name);
  }
  const auto id = it->second->subscribe(std::move(delivery));
  return std::unique_ptr<TransportReader>(new IngressReader(this, it->second.get(), id));
}

void DdsTransport::release(const std::string& topic, TopicIngress::SubscriptionId id) {
  std::unique_ptr<TopicIngress> last;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = ingress_.find(topic);
    if (it == ingress_.end() || !it->second->unsubscribe(id)) return;
    last = std::move(it->second);
    ingress_.erase(it);
  }
  // Deleted outside the lock: it waits for a running DDS callback.
}

std::vector<msg::IngressDiagnostics> DdsTransport::ingress(const std::string& host_id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<msg::IngressDiagnostics> all;
  for (const auto& [topic, in] : ingress_) all.push_back(in->snapshot(host_id));
  return all;
}

}  // namespace earmag::host
