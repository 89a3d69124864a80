#include "calibration_book.h"
#include "earmag/domain/calibration_message.h"

#include "earmag/domain/ids.h"
#include "util/state_files.h"

#include <algorithm>
#include <cmath>

namespace earmag::fit {
namespace {

// A device's state is a calibration and its references: kilobytes.
constexpr size_t kMaxStateFileBytes = 4u << 20;

constexpr const char* kFormat = "earmag.fit_state";
constexpr int kFormatVersion = 1;

const char* state_name(msg::CalibrationState s) {
  switch (s) {
    case msg::CALIBRATION_PROVISIONAL: return "PROVISIONAL";
    case msg::CALIBRATION_COMMITTED: return "COMMITTED";
    case msg::CALIBRATION_DROPPED: return "DROPPED";
  }
  return "?";
}

// Typed getters that say what is wrong instead of throwing.
bool get_number(const nlohmann::json& j, const char* key, double* out, std::string* error) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_number()) {
    *error = std::string("'") + key + "' missing or not a number";
    return false;
  }
  *out = it->get<double>();
  if (!std::isfinite(*out)) {
    *error = std::string("'") + key + "' not finite";
    return false;
  }
  return true;
}

bool get_int(const nlohmann::json& j, const char* key, int64_t min, int64_t max, int64_t* out,
             std::string* error) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_number_integer()) {
    *error = std::string("'") + key + "' missing or not an integer";
    return false;
  }
  // Unsigned values above INT64_MAX would wrap in get<int64_t>().
  if (it->is_number_unsigned() && it->get<uint64_t>() > static_cast<uint64_t>(INT64_MAX)) {
    *error = std::string("'") + key + "' out of range";
    return false;
  }
  *out = it->get<int64_t>();
  if (*out < min || *out > max) {
    *error = std::string("'") + key + "' out of range";
    return false;
  }
  return true;
}

bool get_string(const nlohmann::json& j, const char* key, size_t max_len, std::string* out,
                std::string* error) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_string()) {
    *error = std::string("'") + key + "' missing or not a string";
    return false;
  }
  *out = it->get<std::string>();
  if (out->size() > max_len) {
    *error = std::string("'") + key + "' too long";
    return false;
  }
  return true;
}

bool get_bool(const nlohmann::json& j, const char* key, bool* out, std::string* error) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_boolean()) {
    *error = std::string("'") + key + "' missing or not a boolean";
    return false;
  }
  *out = it->get<bool>();
  return true;
}


}  // namespace

nlohmann::json calibration_to_json(const msg::Calibration& c) {
  return nlohmann::json{
      {"device_id", c.device_id().to_string()},
      {"sample_time_ns", c.sample_time_ns()},
      {"receive_time_ns", c.receive_time_ns()},
      {"version", c.version()},
      {"state", state_name(c.state())},
      {"offset_x_ut", c.offset_x_ut()},
      {"offset_y_ut", c.offset_y_ut()},
      {"offset_z_ut", c.offset_z_ut()},
      {"scale_ratio", c.scale_ratio()},
      {"scale_ratio_estimated", c.scale_ratio_estimated()},
      {"residual_deg", c.residual_deg()},
      {"reference_count", c.reference_count()},
      {"heading_spread_deg", c.heading_spread_deg()},
      {"facing_offset_deg", c.facing_offset_deg()},
      {"fitter", c.fitter().to_string()},
      {"reason", c.reason().to_string()},
      {"usable", c.usable()},
      {"heading_sigma_deg", c.heading_sigma_deg()},
  };
}

namespace {

// Which device, when, which version, in which state.
bool read_identity(const nlohmann::json& j, msg::Calibration& c, std::string* error) {
  std::string s;
  int64_t i = 0;
  if (!get_string(j, "device_id", 64, &s, error)) return false;
  if (!domain::is_valid_device_id(s)) {
    *error = "bad device_id '" + s + "'";
    return false;
  }
  c.device_id(s);
  if (!get_int(j, "sample_time_ns", INT64_MIN, INT64_MAX, &i, error)) return false;
  c.sample_time_ns(i);
  if (!get_int(j, "receive_time_ns", INT64_MIN, INT64_MAX, &i, error)) return false;
  c.receive_time_ns(i);
  if (!get_int(j, "version", 1, UINT32_MAX, &i, error)) return false;
  c.version(static_cast<uint32_t>(i));
  if (!get_string(j, "state", 16, &s, error)) return false;
  if (s == "PROVISIONAL") c.state(msg::CALIBRATION_PROVISIONAL);
  else if (s == "COMMITTED") c.state(msg::CALIBRATION_COMMITTED);
  else if (s == "DROPPED") c.state(msg::CALIBRATION_DROPPED);
  else {
    *error = "unknown state '" + s + "'";
    return false;
  }
  return true;
}

// The fit: offsets, R, residual, span, φ within what a calibration can be;
// how many references, by which fitter, why.
bool read_fit(const nlohmann::json& j, msg::Calibration& c, std::string* error) {
  // Offsets beyond a magnetometer's full scale, or a ratio the heading stage
  // refuses, are not a calibration anyone wrote.
  const struct { const char* key; float& (msg::Calibration::*field)(); double lo, hi; } numbers[] = {
      {"offset_x_ut", &msg::Calibration::offset_x_ut, -1000, 1000},
      {"offset_y_ut", &msg::Calibration::offset_y_ut, -1000, 1000},
      {"offset_z_ut", &msg::Calibration::offset_z_ut, -1000, 1000},
      {"scale_ratio", &msg::Calibration::scale_ratio, 0.5, 2.0},
      {"residual_deg", &msg::Calibration::residual_deg, 0, 180},
      {"heading_spread_deg", &msg::Calibration::heading_spread_deg, 0, 360},
      {"facing_offset_deg", &msg::Calibration::facing_offset_deg, -180, 180},
  };
  double d = 0;
  for (const auto& n : numbers) {
    if (!get_number(j, n.key, &d, error)) return false;
    if (d < n.lo || d > n.hi) {
      *error = std::string("'") + n.key + "' out of range";
      return false;
    }
    (c.*n.field)() = static_cast<float>(d);
  }
  bool b = false;
  int64_t i = 0;
  std::string s;
  if (!get_bool(j, "scale_ratio_estimated", &b, error)) return false;
  c.scale_ratio_estimated(b);
  if (!get_int(j, "reference_count", 0, UINT32_MAX, &i, error)) return false;
  c.reference_count(static_cast<uint32_t>(i));
  if (!get_string(j, "fitter", 32, &s, error)) return false;
  c.fitter(s);
  if (!get_string(j, "reason", 128, &s, error)) return false;
  c.reason(s);
  return true;
}

// IDL 3's usable and heading_sigma_deg. Absent from state written before: a
// committed calibration was the only usable one then, with its residual for a sigma.
bool read_usability(const nlohmann::json& j, msg::Calibration& c, std::string* error) {
  c.usable(c.state() == msg::CALIBRATION_COMMITTED);
  bool b = false;
  double d = 0;
  if (j.contains("usable")) {
    if (!get_bool(j, "usable", &b, error)) return false;
    c.usable(b && c.state() != msg::CALIBRATION_DROPPED);
  }
  if (j.contains("heading_sigma_deg")) {
    if (!get_number(j, "heading_sigma_deg", &d, error)) return false;
    if (!(d >= 0 && d <= 180)) {
      *error = "'heading_sigma_deg' out of range";
      return false;
    }
    c.heading_sigma_deg(static_cast<float>(d));
  }
  return true;
}

}  // namespace

std::optional<msg::Calibration> calibration_from_json(const nlohmann::json& j, std::string* error) {
  if (!j.is_object()) {
    *error = "calibration is not an object";
    return std::nullopt;
  }
  msg::Calibration c;
  if (!read_identity(j, c, error) || !read_fit(j, c, error) || !read_usability(j, c, error)) return std::nullopt;
  return c;
}

nlohmann::json reference_to_json(const Reference& r) {
  return nlohmann::json{
      {"candidate_id", r.candidate_id},
      {"sample_time_ns", r.sample_time_ns},
      {"phone_heading_deg", r.phone_heading_deg},
      {"field_ut", {r.field_ut.x(), r.field_ut.y(), r.field_ut.z()}},
      {"up", {r.up.x(), r.up.y(), r.up.z()}},
      {"sample_count", r.sample_count},
      {"radio_active", r.radio_active},
      {"phone_field_ut", r.phone_field_ut},
      {"phone_heading_sigma_deg", r.phone_heading_sigma_deg},
  };
}

std::optional<Reference> reference_from_json(const nlohmann::json& j, std::string* error) {
  if (!j.is_object()) {
    *error = "reference is not an object";
    return std::nullopt;
  }
  Reference r;
  int64_t i = 0;
  if (!get_int(j, "candidate_id", 0, INT64_MAX, &i, error)) return std::nullopt;
  r.candidate_id = static_cast<uint64_t>(i);
  if (!get_int(j, "sample_time_ns", INT64_MIN, INT64_MAX, &r.sample_time_ns, error)) return std::nullopt;
  if (!get_number(j, "phone_heading_deg", &r.phone_heading_deg, error)) return std::nullopt;
  if (r.phone_heading_deg < 0 || r.phone_heading_deg >= 360) {
    *error = "'phone_heading_deg' out of range";
    return std::nullopt;
  }
  for (const char* key : {"field_ut", "up"}) {
    auto it = j.find(key);
    if (it == j.end() || !it->is_array() || it->size() != 3) {
      *error = std::string("'") + key + "' is not a 3-vector";
      return std::nullopt;
    }
    Eigen::Vector3d v;
    for (int k = 0; k < 3; ++k) {
      if (!(*it)[k].is_number()) {
        *error = std::string("'") + key + "' is not a 3-vector";
        return std::nullopt;
      }
      v(k) = (*it)[k].get<double>();
    }
    if (!v.allFinite()) {
      *error = std::string("'") + key + "' not finite";
      return std::nullopt;
    }
    (std::string(key) == "up" ? r.up : r.field_ut) = v;
  }
  if (std::abs(r.up.norm() - 1.0) > 1e-3 || r.field_ut.cwiseAbs().maxCoeff() > 1000) {
    *error = "implausible field or up vector";
    return std::nullopt;
  }
  if (!get_int(j, "sample_count", 1, UINT32_MAX, &i, error)) return std::nullopt;
  r.sample_count = static_cast<uint32_t>(i);
  if (!get_bool(j, "radio_active", &r.radio_active, error)) return std::nullopt;
  // Absent in state files written before the field existed: unknown.
  if (j.contains("phone_field_ut")) {
    if (!get_number(j, "phone_field_ut", &r.phone_field_ut, error)) return std::nullopt;
    if (r.phone_field_ut < 0) r.phone_field_ut = 0;
  }
  if (j.contains("phone_heading_sigma_deg")) {
    if (!get_number(j, "phone_heading_sigma_deg", &r.phone_heading_sigma_deg, error)) return std::nullopt;
    if (!(r.phone_heading_sigma_deg >= 0 && r.phone_heading_sigma_deg <= 180)) r.phone_heading_sigma_deg = -1;
  }
  return r;
}

CalibrationBook::CalibrationBook(Options options, RejectFn reject, LogFn warn)
    : options_(std::move(options)), reject_(std::move(reject)), warn_(std::move(warn)) {}

std::map<std::string, CalibrationBook::Loaded> CalibrationBook::load() {
  std::map<std::string, Loaded> out;
  if (options_.state_dir.empty()) return out;
  std::string dir_error;
  const std::vector<std::string> names = util::list_json_files(options_.state_dir, &dir_error);
  if (!dir_error.empty()) warn_(dir_error);
  for (const std::string& name : names) {
    const std::string path = options_.state_dir + "/" + name;
    auto corrupt = [&](const std::string& why) {
      reject_("state_file_corrupt");
      warn_("ignoring state file " + path + ": " + why);
    };
    std::string text;
    if (const std::string e = util::read_regular_file(path, kMaxStateFileBytes, &text); !e.empty()) {
      corrupt(e);
      continue;
    }
    const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded() || !j.is_object()) {
      corrupt("not a JSON object");
      continue;
    }
    std::string error, fitter;
    int64_t version = 0;
    auto fmt = j.find("format");
    if (fmt == j.end() || !fmt->is_string() || fmt->get<std::string>() != kFormat ||
        !get_int(j, "format_version", kFormatVersion, kFormatVersion, &version, &error)) {
      corrupt("not an earmag fit state file (format, format_version)");
      continue;
    }
    if (!get_string(j, "fitter", 32, &fitter, &error) || fitter != options_.fitter) {
      // Another fitter's file in a shared directory is a configuration slip.
      corrupt("written by fitter '" + fitter + "', not '" + options_.fitter + "'");
      continue;
    }
    auto cal = j.find("calibration");
    std::optional<msg::Calibration> c;
    std::string id;
    if (cal != j.end()) {
      c = calibration_from_json(*cal, &error);
      if (!c) {
        corrupt(error);
        continue;
      }
      id = c->device_id().to_string();
    } else if (!get_string(j, "device_id", 64, &id, &error) || !domain::is_valid_device_id(id) ||
               j.find("extra") == j.end()) {
      corrupt("neither a calibration nor a device id with state");
      continue;
    }
    if (state_file_name(id) != name) {
      corrupt("device id '" + id + "' does not match the file name");
      continue;
    }
    Loaded l;
    l.calibration = c;
    if (auto x = j.find("extra"); x != j.end()) l.extra = *x;
    Device& dev = devices_[id];
    if (c) {
      dev.version = std::max(dev.version, c->version());
      dev.current = *c;
    }
    out[id] = std::move(l);
  }
  return out;
}

msg::Calibration CalibrationBook::publish(msg::Calibration c, int64_t now_ns, const nlohmann::json& extra) {
  c = publish_unpersisted(std::move(c), now_ns);
  persist(c.device_id().to_string(), &c, extra);
  return c;
}

msg::Calibration CalibrationBook::publish_unpersisted(msg::Calibration c, int64_t now_ns) {
  const std::string id = c.device_id().to_string();
  Device& d = devices_[id];
  c.version(++d.version);
  set_text(c.fitter(), options_.fitter);
  // Usable by state, whatever the fitter set: a commit always is, a drop never;
  // only a PROVISIONAL one is the fitter's call.
  if (c.state() == msg::CALIBRATION_COMMITTED) c.usable(true);
  if (c.state() == msg::CALIBRATION_DROPPED) c.usable(false);
  c.receive_time_ns(now_ns);
  d.current = c;
  return c;
}

void CalibrationBook::persist_state(const std::string& id, const nlohmann::json& extra) {
  persist(id, current(id), extra);
}

void CalibrationBook::persist(const std::string& id, const msg::Calibration* c, const nlohmann::json& extra) {
  if (options_.state_dir.empty()) return;
  nlohmann::json j = {{"format", kFormat}, {"format_version", kFormatVersion}, {"fitter", options_.fitter}};
  if (c != nullptr) j["calibration"] = calibration_to_json(*c);
  else j["device_id"] = id;
  if (!extra.is_null()) j["extra"] = extra;
  const std::string error = atomic_write_file(options_.state_dir, state_file_name(id), j.dump(2) + "\n");
  if (!error.empty()) {
    ++write_failures_;
    reject_("state_write_failed");
    warn_("cannot persist the calibration of " + id + ": " + error);
  }
}

const msg::Calibration* CalibrationBook::current(const std::string& id) const {
  auto it = devices_.find(id);
  return it != devices_.end() && it->second.current ? &*it->second.current : nullptr;
}

bool CalibrationBook::committed(const std::string& id) const {
  const msg::Calibration* c = current(id);
  return c != nullptr && c->state() == msg::CALIBRATION_COMMITTED;
}

std::vector<msg::Calibration> CalibrationBook::usable_calibrations() const {
  std::vector<msg::Calibration> out;
  for (const auto& [id, d] : devices_)
    if (d.current && domain::headings_may_use(*d.current)) out.push_back(*d.current);
  return out;
}

bool CalibrationBook::invalidates(const msg::CalibrationHealth& h) const {
  if (static_cast<uint32_t>(h.state()) > msg::HEALTH_INVALID) {
    reject_("health_invalid_state");
    return false;
  }
  if (!domain::is_valid_device_id(h.device_id().to_string())) {
    reject_("bad_device_id");
    return false;
  }
  if (h.state() != msg::HEALTH_INVALID) return false;  // VALID and SUSPECT change nothing here
  if (h.cause() == msg::HEALTH_CAUSE_RADIO) {
    // Streaming adds an interference offset that goes when it stops: the
    // offsets did not move, and the heading stage holds headings invalid meanwhile.
    reject_("health_radio_transient");
    return false;
  }
  const msg::Calibration* c = current(h.device_id().to_string());
  if (c == nullptr || c->state() == msg::CALIBRATION_DROPPED) {
    reject_("health_no_calibration");
    return false;
  }
  // A verdict on an older version judged a calibration that is no longer in
  // force; on a higher one, a calibration of an earlier incarnation of this
  // fitter (restarted without its state_dir) that a monitor still holds.
  if (h.calibration_version() != c->version()) {
    reject_("health_stale_version");
    return false;
  }
  return true;
}

msg::Calibration dropped_from(const msg::Calibration& in_force, int64_t sample_time_ns,
                              const std::string& reason) {
  msg::Calibration c = in_force;
  c.state(msg::CALIBRATION_DROPPED);
  c.sample_time_ns(sample_time_ns);
  set_text(c.reason(), reason);
  return c;
}

}  // namespace earmag::fit
