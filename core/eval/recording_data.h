// What `earmag eval` needs from a recording, decoded and in sample-time order.
//
// Why: a recording holds CDR bytes per logical topic in the order the recorder
// received them, and log_time order is not sample order across topics (truth
// runs ahead of headings, a fitter publishes a calibration seconds after the
// reference it used). Every metric of the evaluation protocol is defined on
// sample times, so this step decodes each message the protocol uses once, keeps
// the fields that matter, and sorts each per-entity series by sample time.
// Nothing is scored here.
//
// How: load_recording(reader) reads the channels named by logical topic
// (`truth`, `heading`, `heading/fused`, `calibration`, `calibration/reference`,
// `raw/mag`, `raw/imu`) whose schema is the matching earmag type and whose
// message encoding is cdr. Other topics are ignored (counted). A message that
// does not decode, or names no entity, is counted per topic in `undecodable`
// and skipped: one bad message must not hide an hour of good ones. A heading
// whose value is NaN while it claims to be valid is counted in
// `rejected_headings` of its entity and not kept (an invalid heading needs no
// value). A truth sample with a NaN heading is counted in `rejected_truth`.
//
// Units: times int64 ns (sample time unless named otherwise), angles degrees,
// field µT, acceleration m/s², rotation rate rad/s.
#pragma once

#include "mcap/mcap_reader.h"

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace earmag::eval {

// The series below keep values as the messages carry them, float32: exact, and
// an hour of a hundred users' samples is held at once (24-40 bytes a sample).

struct TruthSample {
  int64_t t_ns = 0;
  float heading_deg = 0;        // of the entity's x axis (a head: the facing direction)
  bool scored = true;           // !GroundTruth.unscored
  bool has_calibration = false; // offset/scale below are the true sensor model
  std::array<float, 3> offset_ut{};
  std::array<float, 3> scale{};
};

// A heading as a pipeline published it (Heading or FusedHeading).
struct EstimateSample {
  int64_t t_ns = 0;
  float heading_deg = 0;       // may be NaN when !valid
  bool valid = false;
  int16_t invalid_reason = 0;  // msg::HeadingInvalidReason (-1: out of range); 0 for fused headings
};

struct MagSample {
  int64_t t_ns = 0;
  std::array<float, 3> field_ut{};  // raw, body frame
  bool streaming = false;           // its batch had radio_active or audio_active
};

struct ImuSample {
  int64_t t_ns = 0;
  std::array<float, 3> accel_mps2{};
  std::array<float, 3> gyro_radps{};
};

struct CalibrationEvent {
  int64_t t_ns = 0;    // Calibration.sample_time_ns: the newest reference it used
  int state = 0;       // msg::CalibrationState
  uint32_t version = 0;
};

struct ReferenceEvent {
  int64_t t_ns = 0;
  uint64_t candidate_id = 0;
  bool accepted = false;
  int reason = 0;      // msg::RejectReason
};

struct DeviceData {
  std::vector<EstimateSample> headings;
  std::vector<MagSample> mag;
  std::vector<ImuSample> imu;
  std::vector<CalibrationEvent> calibrations;
  std::vector<ReferenceEvent> references;
  uint64_t rejected_headings = 0;
};

struct UserData {
  std::vector<EstimateSample> fused;
  uint64_t rejected_headings = 0;
};

struct RecordingData {
  std::string name;                       // the recording's path (or reader name)
  std::optional<std::string> damage;      // set when the reader recovered a damaged file
  uint64_t messages = 0;                  // every message the reader kept
  uint64_t ignored_messages = 0;          // on topics eval does not use
  std::map<std::string, uint64_t> decoded;      // topic -> messages used
  std::map<std::string, uint64_t> undecodable;  // topic -> messages skipped
  std::vector<std::string> warnings;      // one line each, e.g. a topic with the wrong type
  std::map<std::string, std::vector<TruthSample>> truth;  // entity id -> samples
  std::map<std::string, DeviceData> devices;              // "<user>/<side>"
  std::map<std::string, UserData> users;                  // users with fused headings
  uint64_t rejected_truth = 0;
  std::optional<int64_t> first_truth_ns;  // earliest truth sample of any entity
};

// Everything above, each series sorted by sample time (stable: equal times
// keep recording order). Problems in messages are counted in the result; the
// one error is a file that cannot be read again as it validated (truncated or
// changed since the Reader opened it). The recording is read chunk by chunk, so
// memory is what the decoded series take, not the file's size.
Result<RecordingData> load_recording(const mcap::Reader& reader);

// "u0/left" -> "u0"; an id without '/' is its own user.
std::string user_of(const std::string& entity_id);

}  // namespace earmag::eval
