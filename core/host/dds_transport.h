// Transport over a DdsContext: every plugin reader and writer is a real DDS
// endpoint, so any stage can move to another process by configuration.
//
// A host reads each topic through one DDS reader (host/topic_ingress.h) and
// fans the samples out to the plugins that read it; what was lost on the way
// in, and which ids were refused at capacity, is kept per topic for
// diagnostics/ingress.
#pragma once

#include "dds/dds_context.h"
#include "host/capacity_gate.h"
#include "host/topic_ingress.h"
#include "host/transport.h"

#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

namespace earmag::host {

class DdsTransport final : public Transport {
 public:
  // idle_timeout_s: how long a silent device or user keeps its place at capacity.
  // identified_topics: the topics whose deliveries name each sample's writer
  // (those with a host.authority); the others' name none.
  explicit DdsTransport(dds::DdsContext& ctx, double idle_timeout_s = 600.0,
                        std::set<std::string> identified_topics = {});
  ~DdsTransport() override;
  Result<std::unique_ptr<TransportWriter>> open_writer(const std::string& topic,
                                                       const std::string& type_name,
                                                       const std::string& writer_tag) override;
  Result<std::unique_ptr<TransportReader>> open_reader(const std::string& topic,
                                                       const std::string& type_name,
                                                       Delivery delivery) override;

  // One entry per topic the host reads, in topic order.
  std::vector<msg::IngressDiagnostics> ingress(const std::string& host_id) const;

 private:
  friend class IngressReader;
  void release(const std::string& topic, TopicIngress::SubscriptionId id);

  dds::DdsContext& ctx_;
  CapacityGate gate_;
  const std::set<std::string> identified_topics_;
  mutable std::mutex mutex_;  // guards ingress_
  std::map<std::string, std::unique_ptr<TopicIngress>> ingress_;
};

}  // namespace earmag::host
