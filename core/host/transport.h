// How plugin instances reach their topics.
//
// Live, a host moves samples over DDS (DdsTransport). Lockstep replay moves
// them in process, in timestamp order, with no network. Plugin instances only
// see this interface, so the same instance code runs in both.
#pragma once

#include "util/result.h"

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace earmag::host {

class TransportWriter {
 public:
  virtual ~TransportWriter() = default;
  virtual Status write(const uint8_t* cdr, size_t size) = 0;
};

class TransportReader {
 public:
  virtual ~TransportReader() = default;
  // Samples the transport lost before they reached the host (DDS gaps).
  virtual uint64_t lost() const = 0;
  // Readers are opened paused; nothing is delivered before enable().
  virtual Status enable() = 0;
};

// One sample's CDR bytes, shared by every reader it is delivered to: a host
// fans a sample out to each plugin instance that reads its topic, and each
// queues it until its strand runs; sharing makes that one copy per sample,
// not one per instance (docs/performance.md: the copies were most of the
// loaded host's allocation). Immutable once delivered.
using Payload = std::shared_ptr<const std::vector<uint8_t>>;

class Transport {
 public:
  // Called for every sample, possibly on a transport thread; must be quick.
  // writer: who wrote it — the tag its writer was opened with (a plugin
  // instance's name), or dds/writer_tags.h's kForeignWriter / kUndiscoveredWriter.
  using Delivery = std::function<void(const Payload& cdr, int64_t source_time_ns, const std::string& writer)>;
  virtual ~Transport() = default;
  // topic is the resolved (namespaced, remapped) name. Readers open paused.
  // writer_tag: what readers are told wrote its samples (host.authority).
  virtual Result<std::unique_ptr<TransportWriter>> open_writer(const std::string& topic,
                                                               const std::string& type_name,
                                                               const std::string& writer_tag) = 0;
  virtual Result<std::unique_ptr<TransportReader>> open_reader(const std::string& topic,
                                                               const std::string& type_name,
                                                               Delivery delivery) = 0;
};

}  // namespace earmag::host
