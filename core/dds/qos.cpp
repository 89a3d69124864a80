#include "dds/qos.h"

namespace earmag::dds {
namespace {

using namespace eprosima::fastdds::dds;

template <typename Qos>
Qos apply(msgs::QosClass c, Qos q) {
  switch (c) {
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
  return q;
}

}  // namespace

DataWriterQos writer_qos(msgs::QosClass c, DataWriterQos base) { return apply(c, std::move(base)); }
DataReaderQos reader_qos(msgs::QosClass c, DataReaderQos base) { return apply(c, std::move(base)); }

}  // namespace earmag::dds
