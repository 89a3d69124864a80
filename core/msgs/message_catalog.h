// The catalogue of earmag message types: what the host knows about each IDL type.
//
// The host moves messages as CDR bytes; to put them on DDS it still needs each
// type's generated type support (key extraction, type object), its QoS class
// and, for the CLI, a way to print it. This catalogue is the one place that
// lists them. Topics are bound to types here too (raw/mag carries MagBatch),
// so `earmag echo raw/mag` needs no --type.
#pragma once

#include "util/result.h"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace eprosima::fastdds::dds {
class TopicDataType;
}

namespace earmag::msgs {

// How a type's topics are configured on DDS (docs/topics.md has the table).
enum class QosClass {
  kSensor,    // best effort, volatile, keep last: raw streams and headings
  kReliable,  // reliable, volatile, keep last: events, candidates, references, health
  kDurable,   // reliable, transient local, keep last 1 per instance: calibration
};

// Who a reader hears when several writers publish the same instance.
enum class Ownership {
  kShared,     // every writer (DDS SHARED): inputs, the pipeline's own topics
  // Only the strongest live writer of each instance (DDS EXCLUSIVE, strength
  // host.ownership_strength): what applications read, so that a hot standby
  // host publishes beside its primary and takes over when it dies
  // (docs/deployment.md). Readers and writers of these topics must all say so.
  kExclusive,
};

struct MessageType {
  const char* type_name;  // IDL name, "earmag::msg::MagBatch"
  const char* idl_file;   // base name of the IDL file defining it
  QosClass qos;
  const char* key;        // key field(s), for documentation and status output
  Ownership ownership;
  // A fresh generated type support; the caller owns it.
  std::unique_ptr<eprosima::fastdds::dds::TopicDataType> (*make_type_support)();
  // Decodes CDR bytes into JSON; an error for malformed bytes.
  Result<nlohmann::json> (*to_json)(const uint8_t* cdr, size_t size);
};

// Every type; stable order.
const std::vector<MessageType>& all_types();
// nullptr when unknown.
const MessageType* find_type(const std::string& type_name);

// The standard topics of the graph (logical names, before namespace/remap).
struct StandardTopic {
  const char* topic;      // "raw/mag"
  const char* type_name;
  const char* producer;
  const char* consumers;
};
const std::vector<StandardTopic>& standard_topics();
// The type carried by a standard logical topic, or nullptr.
const char* type_of_standard_topic(const std::string& logical_topic);

}  // namespace earmag::msgs
