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
  if (type.ownership == msgs::Ownership::kExclusive) {
    q.ownership_strength().value = ownership_strength;
    // Ownership passes on when the owner's liveliness is lost; DDS's default
    // lease is infinite, so a killed primary would own its instances for ever.
    // MANUAL_BY_TOPIC: every write asserts the writer's own liveliness. With
    // AUTOMATIC, Fast DDS 2.9 takes any participant's liveliness message as
    // an assertion of every automatic writer it knows (LivelinessManager::
    // assert_liveliness(kind)), so a dead primary stays alive as long as its
    // standby lives, and ownership only moved at the participant's lease.
    q.liveliness().kind = MANUAL_BY_TOPIC_LIVELINESS_QOS;
    q.liveliness().lease_duration = eprosima::fastrtps::Duration_t(kOwnerLeaseMs / 1000.0);
    q.liveliness().announcement_period = eprosima::fastrtps::Duration_t(kOwnerAssertMs / 1000.0);
  }
  return q;
}
DataReaderQos reader_qos(const msgs::MessageType& type, const Capacity& capacity, DataReaderQos base) {
  DataReaderQos q = apply(type, capacity, std::move(base));
  if (type.ownership == msgs::Ownership::kExclusive) {
    // Fast DDS watches a writer's lease only for a reader that asks for a
    // finite one (StatelessReader::matched_writer_add), and only then hands
    // a dead owner's instances to the next writer; before that, only the
    // participant's lease (10 s in udp_loopback.xml) would.
    q.liveliness().kind = MANUAL_BY_TOPIC_LIVELINESS_QOS;
    q.liveliness().lease_duration = eprosima::fastrtps::Duration_t(kOwnerLeaseMs / 1000.0);
  }
  return q;
}

}  // namespace earmag::dds
