#include "msgs/message_catalog.h"

#include "msgs/message_json.h"

#include <earmag/msg/calibrationPubSubTypes.h>
#include <earmag/msg/diagnosticsPubSubTypes.h>
#include <earmag/msg/headingPubSubTypes.h>
#include <earmag/msg/phonePubSubTypes.h>
#include <earmag/msg/sensorsPubSubTypes.h>
#include <earmag/msg/truthPubSubTypes.h>


namespace earmag::msgs {
namespace {

template <typename PubSub>
std::unique_ptr<eprosima::fastdds::dds::TopicDataType> make() {
  return std::make_unique<PubSub>();
}

template <typename T>
Result<nlohmann::json> decode_json(const uint8_t* cdr, size_t size) {
  T msg;
  if (!sdk::cdr_decode(cdr, size, msg))
    return make_error("malformed CDR (" + std::to_string(size) + " bytes)");
  return to_json(msg);
}

#define EARMAG_TYPE_OWNED(T, file, qos, key, ownership) \
  MessageType { "earmag::msg::" #T, file, qos, key, ownership, &make<msg::T##PubSubType>, &decode_json<msg::T> }
#define EARMAG_TYPE(T, file, qos, key) EARMAG_TYPE_OWNED(T, file, qos, key, Ownership::kShared)

}  // namespace

const std::vector<MessageType>& all_types() {
  static const std::vector<MessageType> types = {
      EARMAG_TYPE(MagBatch, "sensors", QosClass::kSensor, "device_id"),
      EARMAG_TYPE(ImuBatch, "sensors", QosClass::kSensor, "device_id"),
      EARMAG_TYPE(PhoneState, "phone", QosClass::kSensor, "user_id"),
      EARMAG_TYPE(PhoneEvent, "phone", QosClass::kReliable, "user_id"),
      EARMAG_TYPE(AlignmentCandidate, "calibration", QosClass::kReliable, "user_id"),
      EARMAG_TYPE(CalibrationReference, "calibration", QosClass::kReliable, "device_id"),
      EARMAG_TYPE(Calibration, "calibration", QosClass::kDurable, "device_id"),
      EARMAG_TYPE(CalibrationHealth, "calibration", QosClass::kReliable, "device_id"),
      EARMAG_TYPE(InterferenceModel, "calibration", QosClass::kDurable, "device_id"),
      EARMAG_TYPE_OWNED(HeadingBatch, "heading", QosClass::kSensor, "device_id", Ownership::kExclusive),
      // A single heading: what a batch holds, and what recordings before IDL 4 carry on `heading`.
      EARMAG_TYPE_OWNED(Heading, "heading", QosClass::kSensor, "device_id", Ownership::kExclusive),
      EARMAG_TYPE_OWNED(FusedHeadingBatch, "heading", QosClass::kSensor, "user_id", Ownership::kExclusive),
      // What a batch holds, and what recordings before IDL 4 carry on `heading/fused`.
      EARMAG_TYPE_OWNED(FusedHeading, "heading", QosClass::kSensor, "user_id", Ownership::kExclusive),
      EARMAG_TYPE(Orientation, "heading", QosClass::kSensor, "device_id"),
      EARMAG_TYPE(GroundTruth, "truth", QosClass::kSensor, "entity_id"),
      EARMAG_TYPE(Diagnostics, "diagnostics", QosClass::kReliable, "host_id, plugin"),
      EARMAG_TYPE(IngressDiagnostics, "diagnostics", QosClass::kReliable, "host_id, topic"),
  };
  return types;
}

const MessageType* find_type(const std::string& type_name) {
  for (const auto& t : all_types())
    if (type_name == t.type_name) return &t;
  return nullptr;
}

const std::vector<StandardTopic>& standard_topics() {
  static const std::vector<StandardTopic> topics = {
      {"raw/mag", "earmag::msg::MagBatch", "earbud bridge, simulator, replay", "reference_checks, heading, drift_monitor"},
      {"raw/imu", "earmag::msg::ImuBatch", "earbud bridge, simulator, replay", "reference_checks, heading, drift_monitor"},
      {"phone/state", "earmag::msg::PhoneState", "phone bridge, simulator, replay", "event detection"},
      {"phone/event", "earmag::msg::PhoneEvent", "phone bridge, simulator, replay", "event detection, drift_monitor"},
      {"alignment/candidate", "earmag::msg::AlignmentCandidate", "event detection", "reference_checks"},
      {"calibration/reference", "earmag::msg::CalibrationReference", "reference_checks", "fitting, drift_monitor"},
      {"calibration", "earmag::msg::Calibration", "fitting", "heading, drift_monitor, applications"},
      {"calibration/health", "earmag::msg::CalibrationHealth", "drift_monitor", "fitting, heading, lr_fusion"},
      {"calibration/interference", "earmag::msg::InterferenceModel", "interference_fit",
       "heading, drift_monitor, reference_checks"},
      {"heading", "earmag::msg::HeadingBatch", "heading", "lr_fusion, drift_monitor, applications"},
      {"heading/fused", "earmag::msg::FusedHeadingBatch", "lr_fusion", "applications"},
      {"orientation", "earmag::msg::Orientation", "heading", "reference_checks, applications"},
      {"truth", "earmag::msg::GroundTruth", "simulator, importer", "eval, demo"},
      {"diagnostics", "earmag::msg::Diagnostics", "every host", "earmag status, monitoring"},
      {"diagnostics/ingress", "earmag::msg::IngressDiagnostics", "every host", "earmag status, monitoring"},
  };
  return topics;
}

const char* type_of_standard_topic(const std::string& logical_topic) {
  for (const auto& t : standard_topics())
    if (logical_topic == t.topic) return t.type_name;
  return nullptr;
}

}  // namespace earmag::msgs
