#include "host/dds_transport.h"

namespace earmag::host {
namespace {

class Writer final : public TransportWriter {
 public:
  explicit Writer(std::unique_ptr<dds::DdsWriter> w) : w_(std::move(w)) {}
  Status write(const uint8_t* cdr, size_t size) override { return w_->write(cdr, size); }

 private:
  std::unique_ptr<dds::DdsWriter> w_;
};

class Reader final : public TransportReader {
 public:
  explicit Reader(std::unique_ptr<dds::DdsReader> r) : r_(std::move(r)) {}
  uint64_t lost() const override { return r_->lost() + r_->rejected(); }
  Status enable() override { return r_->enable(); }

 private:
  std::unique_ptr<dds::DdsReader> r_;
};

}  // namespace

Result<std::unique_ptr<TransportWriter>> DdsTransport::open_writer(const std::string& topic,
                                                                   const std::string& type_name) {
  auto w = ctx_.create_writer(topic, type_name);
  if (!w) return w.error();
  return std::unique_ptr<TransportWriter>(new Writer(std::move(*w)));
}

Result<std::unique_ptr<TransportReader>> DdsTransport::open_reader(const std::string& topic,
                                                                   const std::string& type_name,
                                                                   Delivery delivery) {
  auto r = ctx_.create_reader(topic, type_name, [d = std::move(delivery)](const dds::DdsReader::Sample& s) {
    d(s.cdr, s.source_time_ns);
  }, /*enabled=*/false);
  if (!r) return r.error();
  return std::unique_ptr<TransportReader>(new Reader(std::move(*r)));
}

}  // namespace earmag::host
