// QoS of each message class, in one place (docs/topics.md mirrors it).
#pragma once

#include "dds/capacity.h"
#include "msgs/message_catalog.h"

#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>

namespace earmag::dds {

// Depths per instance (per device or user). Sensor streams keep a short
// history: late samples are worth less than fresh ones. Reliable streams keep
// enough to ride out a burst of references from many users.
constexpr int kSensorDepth = 32;
constexpr int kReliableDepth = 256;

// The QoS of an endpoint of `type`: its class's reliability, durability and
// history, and resource limits sized for `capacity` (instances from
// instance_limit, samples = instances x depth, so no instance starves another);
// for an exclusively owned type, EXCLUSIVE ownership with `ownership_strength`.
eprosima::fastdds::dds::DataWriterQos writer_qos(const msgs::MessageType& type,
                                                 const Capacity& capacity,
                                                 eprosima::fastdds::dds::DataWriterQos base,
                                                 uint32_t ownership_strength = 0);
eprosima::fastdds::dds::DataReaderQos reader_qos(const msgs::MessageType& type,
                                                 const Capacity& capacity,
                                                 eprosima::fastdds::dds::DataReaderQos base);

}  // namespace earmag::dds
