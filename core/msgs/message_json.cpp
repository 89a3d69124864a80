#include "msgs/message_json.h"

namespace earmag::msgs {
namespace {

template <size_t N, typename E>
const char* lookup(const char* const (&names)[N], E v) {
  const auto i = static_cast<size_t>(v);
  return i < N ? names[i] : "UNKNOWN";
}

std::string str(const msg::Id& id) { return id.to_string(); }

}  // namespace

const char* name_of(msg::RejectReason v) {
  static const char* const n[] = {"REJECT_NONE", "REJECT_FIELD_MAGNITUDE", "REJECT_LANDSCAPE",
                                  "REJECT_HEAD_MOVEMENT", "REJECT_TOO_FEW_SAMPLES",
                                  "REJECT_RADIO_ACTIVE", "REJECT_PHONE_ACCURACY",
                                  "REJECT_INVALID_INPUT", "REJECT_STALE", "REJECT_OTHER"};
  return lookup(n, v);
}
const char* name_of(msg::PhoneEventKind v) {
  static const char* const n[] = {"PHONE_UNLOCK", "PHONE_LOCK", "PHONE_SCREEN_ON", "PHONE_SCREEN_OFF"};
  return lookup(n, v);
}
const char* name_of(msg::CandidateSource v) {
  static const char* const n[] = {"CANDIDATE_UNLOCK", "CANDIDATE_GLANCE"};
  return lookup(n, v);
}
const char* name_of(msg::CalibrationState v) {
  static const char* const n[] = {"CALIBRATION_PROVISIONAL", "CALIBRATION_COMMITTED",
                                  "CALIBRATION_DROPPED"};
  return lookup(n, v);
}
const char* name_of(msg::HealthState v) {
  static const char* const n[] = {"HEALTH_VALID", "HEALTH_SUSPECT", "HEALTH_INVALID"};
  return lookup(n, v);
}
const char* name_of(msg::HealthCause v) {
  static const char* const n[] = {"HEALTH_CAUSE_NONE",      "HEALTH_CAUSE_GYRO", "HEALTH_CAUSE_JUMP",
                                  "HEALTH_CAUSE_MAGNITUDE", "HEALTH_CAUSE_PHONE", "HEALTH_CAUSE_GAP",
                                  "HEALTH_CAUSE_RADIO"};
  return lookup(n, v);
}
const char* name_of(msg::InterferenceState v) {
  static const char* const n[] = {"INTERFERENCE_UNKNOWN", "INTERFERENCE_IDENTIFIED"};
  return lookup(n, v);
}
const char* name_of(msg::HeadingInvalidReason v) {
  static const char* const n[] = {"HEADING_OK", "HEADING_NO_CALIBRATION",
                                  "HEADING_CALIBRATION_DROPPED", "HEADING_HEALTH_INVALID",
                                  "HEADING_NO_GRAVITY", "HEADING_DEGENERATE_TILT",
                                  "HEADING_BAD_INPUT", "HEADING_CALIBRATION_PROVISIONAL",
                                  "HEADING_FIELD_ANOMALY", "HEADING_CONVERGING"};
  return lookup(n, v);
}
const char* name_of(msg::MagFieldState v) {
  static const char* const n[] = {"MAG_FIELD_UNDISTURBED", "MAG_FIELD_DISTURBED_COASTING",
                                  "MAG_FIELD_RECONVERGING", "MAG_FIELD_NOT_ESTIMATED"};
  return lookup(n, v);
}
const char* name_of(msg::PluginState v) {
  static const char* const n[] = {"PLUGIN_UNCONFIGURED", "PLUGIN_INACTIVE", "PLUGIN_ACTIVE",
                                  "PLUGIN_ERROR", "PLUGIN_FINALIZED"};
  return lookup(n, v);
}

nlohmann::json to_json(const msg::MagBatch& m) {
  nlohmann::json samples = nlohmann::json::array();
  for (const auto& s : m.samples())
    samples.push_back({{"sample_time_ns", s.sample_time_ns()}, {"x_ut", s.x_ut()},
                       {"y_ut", s.y_ut()}, {"z_ut", s.z_ut()}});
  return {{"device_id", str(m.device_id())}, {"user_id", str(m.user_id())},
          {"receive_time_ns", m.receive_time_ns()}, {"packet_sequence", m.packet_sequence()},
          {"radio_active", m.radio_active()}, {"audio_active", m.audio_active()},
          {"audio_volume", m.audio_volume()}, {"samples", samples}};
}

nlohmann::json to_json(const msg::ImuBatch& m) {
  nlohmann::json samples = nlohmann::json::array();
  for (const auto& s : m.samples())
    samples.push_back({{"sample_time_ns", s.sample_time_ns()},
                       {"accel_x_mps2", s.accel_x_mps2()}, {"accel_y_mps2", s.accel_y_mps2()},
                       {"accel_z_mps2", s.accel_z_mps2()}, {"gyro_x_radps", s.gyro_x_radps()},
                       {"gyro_y_radps", s.gyro_y_radps()}, {"gyro_z_radps", s.gyro_z_radps()}});
  return {{"device_id", str(m.device_id())}, {"user_id", str(m.user_id())},
          {"receive_time_ns", m.receive_time_ns()}, {"packet_sequence", m.packet_sequence()},
          {"samples", samples}};
}

nlohmann::json to_json(const msg::PhoneState& m) {
  return {{"user_id", str(m.user_id())}, {"sample_time_ns", m.sample_time_ns()},
          {"receive_time_ns", m.receive_time_ns()}, {"heading_deg", m.heading_deg()},
          {"heading_accuracy_deg", m.heading_accuracy_deg()}, {"field_x_ut", m.field_x_ut()},
          {"field_y_ut", m.field_y_ut()}, {"field_z_ut", m.field_z_ut()},
          {"gravity_x_mps2", m.gravity_x_mps2()}, {"gravity_y_mps2", m.gravity_y_mps2()},
          {"gravity_z_mps2", m.gravity_z_mps2()}, {"screen_on", m.screen_on()},
          {"locked", m.locked()}};
}

nlohmann::json to_json(const msg::PhoneEvent& m) {
  return {{"user_id", str(m.user_id())}, {"sample_time_ns", m.sample_time_ns()},
          {"receive_time_ns", m.receive_time_ns()}, {"kind", name_of(m.kind())},
          {"event_id", m.event_id()}};
}

nlohmann::json to_json(const msg::AlignmentCandidate& m) {
  return {{"user_id", str(m.user_id())}, {"candidate_id", m.candidate_id()},
          {"sample_time_ns", m.sample_time_ns()}, {"window_start_ns", m.window_start_ns()},
          {"window_end_ns", m.window_end_ns()}, {"receive_time_ns", m.receive_time_ns()},
          {"source", name_of(m.source())}, {"phone_heading_deg", m.phone_heading_deg()},
          {"phone_heading_spread_deg", m.phone_heading_spread_deg()},
          {"phone_heading_accuracy_deg", m.phone_heading_accuracy_deg()},
          {"phone_field_magnitude_ut", m.phone_field_magnitude_ut()},
          {"phone_gravity_x_mps2", m.phone_gravity_x_mps2()},
          {"phone_gravity_y_mps2", m.phone_gravity_y_mps2()},
          {"phone_gravity_z_mps2", m.phone_gravity_z_mps2()},
          {"phone_sample_count", m.phone_sample_count()}};
}

nlohmann::json to_json(const msg::CalibrationReference& m) {
  return {{"device_id", str(m.device_id())}, {"user_id", str(m.user_id())},
          {"candidate_id", m.candidate_id()}, {"sample_time_ns", m.sample_time_ns()},
          {"receive_time_ns", m.receive_time_ns()}, {"accepted", m.accepted()},
          {"reason", name_of(m.reason())}, {"detail", m.detail().to_string()},
          {"radio_active", m.radio_active()}, {"phone_heading_deg", m.phone_heading_deg()},
          {"mean_field_x_ut", m.mean_field_x_ut()}, {"mean_field_y_ut", m.mean_field_y_ut()},
          {"mean_field_z_ut", m.mean_field_z_ut()},
          {"mean_gravity_x_mps2", m.mean_gravity_x_mps2()},
          {"mean_gravity_y_mps2", m.mean_gravity_y_mps2()},
          {"mean_gravity_z_mps2", m.mean_gravity_z_mps2()}, {"sample_count", m.sample_count()},
          {"field_spread_ut", m.field_spread_ut()}, {"max_gyro_radps", m.max_gyro_radps()},
          {"phone_field_magnitude_ut", m.phone_field_magnitude_ut()},
          {"phone_heading_accuracy_deg", m.phone_heading_accuracy_deg()}};
}

nlohmann::json to_json(const msg::Calibration& m) {
  return {{"device_id", str(m.device_id())}, {"sample_time_ns", m.sample_time_ns()},
          {"receive_time_ns", m.receive_time_ns()}, {"version", m.version()},
          {"state", name_of(m.state())}, {"offset_x_ut", m.offset_x_ut()},
          {"offset_y_ut", m.offset_y_ut()}, {"offset_z_ut", m.offset_z_ut()},
          {"scale_ratio", m.scale_ratio()}, {"scale_ratio_estimated", m.scale_ratio_estimated()},
          {"residual_deg", m.residual_deg()}, {"reference_count", m.reference_count()},
          {"heading_spread_deg", m.heading_spread_deg()},
          {"facing_offset_deg", m.facing_offset_deg()}, {"fitter", m.fitter().to_string()},
          {"reason", m.reason().to_string()}, {"usable", m.usable()},
          {"heading_sigma_deg", m.heading_sigma_deg()}};
}

nlohmann::json to_json(const msg::CalibrationHealth& m) {
  return {{"device_id", str(m.device_id())}, {"sample_time_ns", m.sample_time_ns()},
          {"receive_time_ns", m.receive_time_ns()}, {"state", name_of(m.state())},
          {"calibration_version", m.calibration_version()},
          {"discrepancy_deg", m.discrepancy_deg()}, {"reason", m.reason().to_string()},
          {"cause", name_of(m.cause())}, {"confirmed", m.confirmed()}};
}

nlohmann::json to_json(const msg::InterferenceModel& m) {
  return {{"device_id", str(m.device_id())}, {"sample_time_ns", m.sample_time_ns()},
          {"receive_time_ns", m.receive_time_ns()}, {"version", m.version()}, {"state", name_of(m.state())},
          {"radio_offset_x_ut", m.radio_offset_x_ut()}, {"radio_offset_y_ut", m.radio_offset_y_ut()},
          {"radio_offset_z_ut", m.radio_offset_z_ut()}, {"audio_offset_x_ut", m.audio_offset_x_ut()},
          {"audio_offset_y_ut", m.audio_offset_y_ut()}, {"audio_offset_z_ut", m.audio_offset_z_ut()},
          {"build_tau_s", m.build_tau_s()}, {"recover_tau_s", m.recover_tau_s()},
          {"residual_ut", m.residual_ut()}, {"edge_count", m.edge_count()},
          {"fitter", m.fitter().to_string()}, {"reason", m.reason().to_string()}};
}

nlohmann::json to_json(const msg::Heading& m) {
  return {{"device_id", str(m.device_id())}, {"user_id", str(m.user_id())},
          {"sample_time_ns", m.sample_time_ns()}, {"receive_time_ns", m.receive_time_ns()},
          {"heading_deg", m.heading_deg()}, {"facing_heading_deg", m.facing_heading_deg()},
          {"uncertainty_deg", m.uncertainty_deg()},
          {"valid", m.valid()}, {"invalid_reason", name_of(m.invalid_reason())},
          {"calibration_version", m.calibration_version()}, {"pitch_deg", m.pitch_deg()},
          {"roll_deg", m.roll_deg()}, {"mag_heading_deg", m.mag_heading_deg()},
          {"provisional", m.provisional()}};
}

nlohmann::json to_json(const msg::HeadingBatch& m) {
  nlohmann::json headings = nlohmann::json::array();
  for (const auto& h : m.headings()) headings.push_back(to_json(h));
  return {{"device_id", str(m.device_id())}, {"user_id", str(m.user_id())},
          {"receive_time_ns", m.receive_time_ns()}, {"headings", std::move(headings)}};
}

nlohmann::json to_json(const msg::Orientation& m) {
  return {{"device_id", str(m.device_id())}, {"user_id", str(m.user_id())},
          {"sample_time_ns", m.sample_time_ns()}, {"receive_time_ns", m.receive_time_ns()},
          {"qw", m.qw()}, {"qx", m.qx()}, {"qy", m.qy()}, {"qz", m.qz()},
          {"heading_deg", m.heading_deg()}, {"pitch_deg", m.pitch_deg()}, {"roll_deg", m.roll_deg()},
          {"tilt_sigma_deg", m.tilt_sigma_deg()}, {"heading_sigma_deg", m.heading_sigma_deg()},
          {"tilt_valid", m.tilt_valid()}, {"heading_valid", m.heading_valid()},
          {"invalid_reason", name_of(m.invalid_reason())},
          {"calibration_version", m.calibration_version()}, {"mag_state", name_of(m.mag_state())},
          {"mag_latency_ms", m.mag_latency_ms()},
          {"gyro_bias_x_radps", m.gyro_bias_x_radps()}, {"gyro_bias_y_radps", m.gyro_bias_y_radps()},
          {"gyro_bias_z_radps", m.gyro_bias_z_radps()},
          {"at_rest", m.at_rest()}};
}

nlohmann::json to_json(const msg::FusedHeading& m) {
  return {{"user_id", str(m.user_id())}, {"sample_time_ns", m.sample_time_ns()},
          {"receive_time_ns", m.receive_time_ns()}, {"heading_deg", m.heading_deg()},
          {"uncertainty_deg", m.uncertainty_deg()}, {"valid", m.valid()},
          {"left_used", m.left_used()}, {"right_used", m.right_used()},
          {"disagreement_deg", m.disagreement_deg()},
          {"flagged_device", str(m.flagged_device())}, {"provisional", m.provisional()}};
}

nlohmann::json to_json(const msg::FusedHeadingBatch& m) {
  nlohmann::json headings = nlohmann::json::array();
  for (const auto& f : m.headings()) headings.push_back(to_json(f));
  return {{"user_id", str(m.user_id())}, {"receive_time_ns", m.receive_time_ns()}, {"headings", std::move(headings)}};
}

nlohmann::json to_json(const msg::GroundTruth& m) {
  return {{"entity_id", str(m.entity_id())}, {"sample_time_ns", m.sample_time_ns()},
          {"heading_deg", m.heading_deg()}, {"qw", m.qw()}, {"qx", m.qx()}, {"qy", m.qy()},
          {"qz", m.qz()}, {"has_calibration", m.has_calibration()},
          {"offset_x_ut", m.offset_x_ut()}, {"offset_y_ut", m.offset_y_ut()},
          {"offset_z_ut", m.offset_z_ut()}, {"scale_x", m.scale_x()}, {"scale_y", m.scale_y()},
          {"scale_z", m.scale_z()},
          {"unscored", m.unscored()}};
}

nlohmann::json to_json(const msg::Diagnostics& m) {
  nlohmann::json rejected = nlohmann::json::object();
  for (const auto& r : m.rejected()) rejected[r.reason().to_string()] = r.count();
  return {{"host_id", str(m.host_id())}, {"plugin", str(m.plugin())},
          {"sample_time_ns", m.sample_time_ns()}, {"receive_time_ns", m.receive_time_ns()},
          {"library", m.library().to_string()}, {"library_version", m.library_version().to_string()},
          {"state", name_of(m.state())}, {"received", m.received()}, {"published", m.published()},
          {"suppressed", m.suppressed()}, {"dropped", m.dropped()}, {"errors", m.errors()},
          {"rejected", rejected}, {"last_error", m.last_error().to_string()},
          {"uptime_ms", m.uptime_ms()}};
}

nlohmann::json to_json(const msg::IngressDiagnostics& m) {
  nlohmann::json refused = nlohmann::json::array();
  for (const auto& id : m.refused()) refused.push_back(id.to_string());
  nlohmann::json worst = nlohmann::json::array();
  for (const auto& w : m.worst())
    worst.push_back({{"id", w.id().to_string()}, {"missing_packets", w.missing_packets()},
                     {"reordered_packets", w.reordered_packets()}});
  return {{"host_id", str(m.host_id())}, {"topic", m.topic().to_string()},
          {"sample_time_ns", m.sample_time_ns()}, {"receive_time_ns", m.receive_time_ns()},
          {"type_name", m.type_name().to_string()}, {"readers", m.readers()},
          {"received", m.received()}, {"delivered", m.delivered()}, {"dds_lost", m.dds_lost()},
          {"dds_rejected_instances", m.dds_rejected_instances()},
          {"dds_rejected_samples", m.dds_rejected_samples()},
          {"dds_rejected_per_instance", m.dds_rejected_per_instance()},
          {"over_capacity", m.over_capacity()}, {"missing_packets", m.missing_packets()},
          {"reordered_packets", m.reordered_packets()}, {"sequence_resets", m.sequence_resets()},
          {"capacity", m.capacity()}, {"admitted", m.admitted()}, {"refused", refused},
          {"worst", worst}};
}

}  // namespace earmag::msgs
