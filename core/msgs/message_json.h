// JSON views of earmag messages, for `earmag echo`, logs and tests.
//
// Field names are the IDL names; enums are printed by name ("CALIBRATION_COMMITTED").
#pragma once

#include "earmag/messages.hpp"

#include <nlohmann/json.hpp>

#include <string>

namespace earmag::msgs {

nlohmann::json to_json(const msg::MagBatch& m);
nlohmann::json to_json(const msg::ImuBatch& m);
nlohmann::json to_json(const msg::PhoneState& m);
nlohmann::json to_json(const msg::PhoneEvent& m);
nlohmann::json to_json(const msg::AlignmentCandidate& m);
nlohmann::json to_json(const msg::CalibrationReference& m);
nlohmann::json to_json(const msg::Calibration& m);
nlohmann::json to_json(const msg::CalibrationHealth& m);
nlohmann::json to_json(const msg::InterferenceModel& m);
nlohmann::json to_json(const msg::Heading& m);
nlohmann::json to_json(const msg::HeadingBatch& m);
nlohmann::json to_json(const msg::Orientation& m);
nlohmann::json to_json(const msg::FusedHeading& m);
nlohmann::json to_json(const msg::FusedHeadingBatch& m);
nlohmann::json to_json(const msg::GroundTruth& m);
nlohmann::json to_json(const msg::Diagnostics& m);
nlohmann::json to_json(const msg::IngressDiagnostics& m);

const char* name_of(msg::RejectReason v);
const char* name_of(msg::PhoneEventKind v);
const char* name_of(msg::CandidateSource v);
const char* name_of(msg::CalibrationState v);
const char* name_of(msg::HealthState v);
const char* name_of(msg::HealthCause v);
const char* name_of(msg::HeadingInvalidReason v);
const char* name_of(msg::MagFieldState v);
const char* name_of(msg::PluginState v);

}  // namespace earmag::msgs
