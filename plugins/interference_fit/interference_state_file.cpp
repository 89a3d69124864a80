#include "interference_state_file.h"
#include "earmag/domain/interference_message.h"

#include "earmag/domain/ids.h"
#include "util/state_files.h"

#include <nlohmann/json.hpp>

#include <cmath>

namespace earmag::interference {
namespace {

constexpr const char* kFormat = "earmag-interference-state";
constexpr int kFormatVersion = 1;
constexpr size_t kMaxBytes = 64u << 10;  // a model is a few hundred bytes

nlohmann::json to_json(const msg::InterferenceModel& m) {
  return {{"format", kFormat},
          {"format_version", kFormatVersion},
          {"device_id", m.device_id().to_string()},
          {"sample_time_ns", m.sample_time_ns()},
          {"version", m.version()},
          {"identified", m.state() == msg::INTERFERENCE_IDENTIFIED},
          {"radio_offset_ut", {m.radio_offset_x_ut(), m.radio_offset_y_ut(), m.radio_offset_z_ut()}},
          {"audio_offset_ut", {m.audio_offset_x_ut(), m.audio_offset_y_ut(), m.audio_offset_z_ut()}},
          {"build_tau_s", m.build_tau_s()},
          {"recover_tau_s", m.recover_tau_s()},
          {"residual_ut", m.residual_ut()},
          {"edge_count", m.edge_count()},
          {"fitter", m.fitter().to_string()}};
}

bool number(const nlohmann::json& j, const char* key, double* out) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return false;
  *out = it->get<double>();
  return std::isfinite(*out);
}

bool vec3(const nlohmann::json& j, const char* key, double out[3]) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_array() || it->size() != 3) return false;
  for (size_t i = 0; i < 3; ++i) {
    if (!(*it)[i].is_number()) return false;
    out[i] = (*it)[i].get<double>();
    if (!std::isfinite(out[i])) return false;
  }
  return true;
}

// The model in j, or an empty string in *why when it is not one.
bool from_json(const nlohmann::json& j, msg::InterferenceModel* m, std::string* why) {
  auto s = [&](const char* key) {
    auto it = j.find(key);
    return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
  };
  if (!j.is_object() || s("format") != kFormat) return *why = "not an interference state file", false;
  double fv = 0, t = 0, version = 0, build = 0, recover = 0, residual = 0, edges = 0, r[3], a[3];
  if (!number(j, "format_version", &fv) || fv != kFormatVersion) return *why = "unknown format_version", false;
  const std::string id = s("device_id");
  if (!domain::is_valid_device_id(id)) return *why = "bad device_id", false;
  auto ident = j.find("identified");
  if (!number(j, "sample_time_ns", &t) || !number(j, "version", &version) || version < 0 || version > 4e9 ||
      !number(j, "build_tau_s", &build) || !number(j, "recover_tau_s", &recover) ||
      !number(j, "residual_ut", &residual) || !number(j, "edge_count", &edges) || edges < 0 || edges > 1e6 ||
      !vec3(j, "radio_offset_ut", r) || !vec3(j, "audio_offset_ut", a) || ident == j.end() || !ident->is_boolean())
    return *why = "a field is missing or not a finite number", false;
  m->device_id(id);
  m->sample_time_ns(static_cast<int64_t>(t));
  m->version(static_cast<uint32_t>(version));
  m->state(ident->get<bool>() ? msg::INTERFERENCE_IDENTIFIED : msg::INTERFERENCE_UNKNOWN);
  m->radio_offset_x_ut(static_cast<float>(r[0]));
  m->radio_offset_y_ut(static_cast<float>(r[1]));
  m->radio_offset_z_ut(static_cast<float>(r[2]));
  m->audio_offset_x_ut(static_cast<float>(a[0]));
  m->audio_offset_y_ut(static_cast<float>(a[1]));
  m->audio_offset_z_ut(static_cast<float>(a[2]));
  m->build_tau_s(static_cast<float>(build));
  m->recover_tau_s(static_cast<float>(recover));
  m->residual_ut(static_cast<float>(residual));
  m->edge_count(static_cast<uint32_t>(edges));
  m->fitter(s("fitter").substr(0, 32));
  // The numbers must make a model the heading stage would apply.
  if (ident->get<bool>() && !domain::interference_model_of(*m).identified)
    return *why = "implausible model (offsets or time constants out of range)", false;
  return true;
}

}  // namespace

std::vector<msg::InterferenceModel> StateFiles::load_all() {
  std::vector<msg::InterferenceModel> out;
  if (dir_.empty()) return out;
  std::string error;
  const std::vector<std::string> names = util::list_json_files(dir_, &error);
  if (!error.empty()) warn_(error);
  for (const std::string& name : names) {
    const std::string path = dir_ + "/" + name;
    auto corrupt = [&](const std::string& why) {
      reject_("state_file_corrupt");
      warn_("ignoring interference state file " + path + ": " + why);
    };
    std::string text;
    if (const std::string e = util::read_regular_file(path, kMaxBytes, &text); !e.empty()) {
      corrupt(e);
      continue;
    }
    const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
    msg::InterferenceModel m;
    std::string why;
    if (j.is_discarded() || !from_json(j, &m, &why)) {
      corrupt(j.is_discarded() ? "not JSON" : why);
      continue;
    }
    if (util::state_file_name(m.device_id().to_string()) != name) {
      corrupt("device id does not match the file name");
      continue;
    }
    out.push_back(m);
  }
  return out;
}

void StateFiles::save(const msg::InterferenceModel& m) {
  if (dir_.empty()) return;
  const std::string e =
      util::atomic_write_file(dir_, util::state_file_name(m.device_id().to_string()), to_json(m).dump(2) + "\n");
  if (!e.empty()) {
    reject_("state_write_failed");
    warn_(e);
  }
}

}  // namespace earmag::interference
