#include "dds/qos.h"

#include <algorithm>

namespace earmag::dds {
namespace {

using namespace eprosima::fastdds::dds;

template <typename Qos>
Qos apply(const msgs::MessageType& type, const Capacity& capacity, Qos q) {
  switch (type.qos) {
    case msgs::QosClass::kSensor:
      q.reliability().kind = BEST_EFFORT_RELIABILITY_QOS;
      q.durability().kind = VOLATILE_DURABILITY_QOS;
      q.history().kind = KEEP_LAST_HISTORY_QOS;
      q.history().depth = kSensorDepth;
      break;
    case msgs::QosClass::kReliable:
      q.reliability().kind = RELIABLE_RELIABILITY_QOS;
      q.durability().kind = VOLATILE_DURABILITY_QOS;
      q.history().kind = KEEP_LAST_HISTORY_QOS;
      q.history().depth = kReliableDepth;
      break;
    case msgs::QosClass::kDurable:
      // A late joiner gets the current calibration of every device: one
      // sample per instance, kept by the writer.
      q.reliability().kind = RELIABLE_RELIABILITY_QOS;
      q.durability().kind = TRANSIENT_LOCAL_DURABILITY_QOS;
      q.history().kind = KEEP_LAST_HISTORY_QOS;
      q.history().depth = 1;
      break;
  }
  const int32_t instances = static_cast<int32_t>(instance_limit(capacity, type.key));
  const int32_t depth = q.history().depth;
  auto& limits = q.resource_limits();
  limits.max_instances = instances;
  limits.max_samples_per_instance = depth;
  limits.max_samples = static_cast<int32_t>(
      std::min<int64_t>(int64_t{instances} * depth, int64_t{1} << 30));
  // Memory grows with the devices actually present, not with the limit.
  limits.allocated_samples = std::min<int32_t>(limits.max_samples, 64);
  if (type.ownership == msgs::Ownership::kExclusive) q.ownership().kind = EXCLUSIVE_OWNERSHIP_QOS;
  return q;
}

}  // namespace

DataWriterQos writer_qos(const msgs::MessageType& type, const Capacity& capacity, DataWriterQos base,
                         uint32_t ownership_strength) {
  DataWriterQos q = apply(type, capacity, std::move(base));
  if (type.qos == msgs::QosClass::kSensor) {
    // No writer-side content filtering (dds/user_shard.h) on best-effort
    // streams: a sample such a writer leaves out is a hole in its sequence
    // numbers, which the reader counts as lost (Fast DDS 2.9 sends GAPs only
    // on reliable streams), and the host's loss accounting would count every
    // other shard's sample. The reader filters them on arrival instead.
    q.writer_resource_limits().reader_filters_allocation = eprosima::fastrtps::ResourceLimitedContainerConfig(0, 0, 0);
  }
  if (type.ownership == msgs::Ownership::kExclusive) q.ownership_strength().value = ownership_strength;
  return q;
}
DataReaderQos reader_qos(const msgs::MessageType& type, const Capacity& capacity, DataReaderQos base) {
  return apply(type, capacity, std::move(base));
}

}  // namespace earmag::dds
