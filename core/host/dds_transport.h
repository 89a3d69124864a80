// Transport over a DdsContext: every plugin reader and writer is a real DDS
// endpoint, so any stage can move to another process by configuration.
#pragma once

#include "dds/dds_context.h"
#include "host/transport.h"

namespace earmag::host {

class DdsTransport final : public Transport {
 public:
  explicit DdsTransport(dds::DdsContext& ctx) : ctx_(ctx) {}
  Result<std::unique_ptr<TransportWriter>> open_writer(const std::string& topic,
                                                       const std::string& type_name) override;
  Result<std::unique_ptr<TransportReader>> open_reader(const std::string& topic,
                                                       const std::string& type_name,
                                                       Delivery delivery) override;

 private:
  dds::DdsContext& ctx_;
};

}  // namespace earmag::host
