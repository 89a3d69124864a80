#include "reference_checks_stage.h"
#include "earmag/domain/interference_message.h"
#include "earmag/domain/attitude_frames.h"
#include "earmag/domain/expected_field.h"
#include "earmag/domain/ids.h"
#include "earmag/domain/units.h"
#include "util/idle_table.h"

#include "wmm/wmm.h"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <ctime>

namespace earmag::reference_checks {
namespace {

using domain::kRadToDeg;
using domain::kStandardGravity;  // the length given to an attitude's up direction
constexpr size_t kDetailMax = 128;  // the IDL bound of CalibrationReference.detail
const char* const kSides[2] = {"left", "right"};



__attribute__((format(printf, 1, 2))) std::string format(const char* fmt, ...) {
  char buf[256];
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, args);
  va_end(args);
  return buf;
}

// Why a stream of the bud has no data for the window, or an empty string:
// nothing buffered, nothing since before the window, a window older than the
// buffer, or a gap in the stream spanning the whole window (the bud in its
// case, or a run of lost packets). Whether the verdict comes at the timeout
// or when data resume after the gap, the reason is the same.
template <typename P>
std::string stream_gap(const SampleRing<P>& ring, const char* name, int64_t start_ns, int64_t end_ns) {
  if (ring.newest_ns() == INT64_MIN) return format("no %s samples buffered", name);
  if (ring.newest_ns() < start_ns)
    return format("no %s samples since %.1f s before the window", name,
                  static_cast<double>(start_ns - ring.newest_ns()) * 1e-9);
  if (start_ns <= ring.trimmed_until_ns()) return format("window older than the buffered %s samples", name);
  const auto& d = ring.samples();
  auto next = std::lower_bound(d.begin(), d.end(), start_ns, [](const P& p, int64_t t) { return p.time_ns < t; });
  if (next == d.end() || next->time_ns <= end_ns) return {};  // at least one sample in the window
  if (next == d.begin())
    return format("no %s samples in the window, the next %.1f s after it", name,
                  static_cast<double>(next->time_ns - end_ns) * 1e-9);
  return format("no %s samples from %.1f s before to %.1f s after the window", name,
                static_cast<double>(start_ns - (next - 1)->time_ns) * 1e-9,
                static_cast<double>(next->time_ns - end_ns) * 1e-9);
}

const char* counter_name(msg::RejectReason r) {
  switch (r) {
    case msg::REJECT_NONE: return "reference_none";
    case msg::REJECT_FIELD_MAGNITUDE: return "reference_field_magnitude";
    case msg::REJECT_LANDSCAPE: return "reference_landscape";
    case msg::REJECT_HEAD_MOVEMENT: return "reference_head_movement";
    case msg::REJECT_TOO_FEW_SAMPLES: return "reference_too_few_samples";
    case msg::REJECT_RADIO_ACTIVE: return "reference_radio_active";
    case msg::REJECT_PHONE_ACCURACY: return "reference_phone_accuracy";
    case msg::REJECT_INVALID_INPUT: return "reference_invalid_input";
    case msg::REJECT_STALE: return "reference_stale";
    case msg::REJECT_OTHER: return "reference_other";
  }
  return "reference_other";
}

const char* short_name(msg::RejectReason r) { return counter_name(r) + 10; }  // without "reference_"

struct Failure {
  msg::RejectReason reason;
  std::string detail;
};

// The first failure's detail, then the other failures' names, within the IDL bound.
std::string compose_detail(const std::vector<Failure>& fs) {
  std::string d = fs.front().detail;
  if (fs.size() > 1) {
    d += "; also:";
    for (size_t i = 1; i < fs.size(); ++i) {
      d += i == 1 ? " " : ", ";
      d += short_name(fs[i].reason);
    }
  }
  if (d.size() > kDetailMax) d.resize(kDetailMax);
  return d;
}

// --- The data checks of one reference (paper §IV-C), in the order their
// reasons take precedence: each adds its failures to the list, the verdict
// is the first one's reason, and the detail names the others.

struct CheckInput {
  const msg::AlignmentCandidate& c;
  const WindowSummary& w;
  const ExpectedField& field;
  const StageOptions& o;
  const std::string& stream_gap;  // why a stream has no data for the window; "" when both have
};
using Check = void (*)(const CheckInput&, std::vector<Failure>&);

// The phone in an undisturbed field ("matches that of the Earth's field").
void phone_field_magnitude(const CheckInput& in, std::vector<Failure>& fs) {
  const double phone_b = in.c.phone_field_magnitude_ut();
  const double off = in.field.total_ut > 0 ? std::abs(phone_b - in.field.total_ut) / in.field.total_ut : 1.0;
  if (off > in.o.field_tolerance)
    fs.push_back({msg::REJECT_FIELD_MAGNITUDE,
                  format("phone |B| %.1f uT vs WMM %.1f uT: %.0f%% off (tolerance %.0f%%)", phone_b,
                         in.field.total_ut, off * 100, in.o.field_tolerance * 100)});
}

// Portrait ("a reference off by 90 deg").
void phone_portrait(const CheckInput& in, std::vector<Failure>& fs) {
  const double gx = in.c.phone_gravity_x_mps2(), gy = in.c.phone_gravity_y_mps2(), gz = in.c.phone_gravity_z_mps2();
  const double tilt_deg = std::atan2(std::abs(gz), std::hypot(gx, gy)) * kRadToDeg;
  const double roll_deg = std::atan2(std::abs(gx), gy) * kRadToDeg;
  if (tilt_deg > in.o.max_flat_tilt_deg) {
    fs.push_back({msg::REJECT_LANDSCAPE,
                  format("phone lies flat (%.0f deg from vertical): portrait cannot be told", tilt_deg)});
  } else if (roll_deg > in.o.max_screen_roll_deg) {
    fs.push_back({msg::REJECT_LANDSCAPE,
                  roll_deg > 135 ? format("phone upside down (gravity %.0f deg from screen up)", roll_deg)
                                 : format("phone in landscape: gravity %.0f deg from screen up, |gx| %.1f > |gy| %.1f",
                                          roll_deg, std::abs(gx), std::abs(gy))});
  }
}

// The phone's own heading quality: its reported accuracy, and its heading held in the window.
void phone_heading_quality(const CheckInput& in, std::vector<Failure>& fs) {
  if (in.c.phone_heading_accuracy_deg() >= 0 && in.c.phone_heading_accuracy_deg() > in.o.max_phone_accuracy_deg)
    fs.push_back({msg::REJECT_PHONE_ACCURACY, format("phone reports accuracy %.1f deg > %.1f deg",
                                                     double(in.c.phone_heading_accuracy_deg()),
                                                     in.o.max_phone_accuracy_deg)});
  if (in.c.phone_heading_spread_deg() > in.o.max_phone_spread_deg)
    fs.push_back({msg::REJECT_PHONE_ACCURACY,
                  format("phone heading spread %.1f deg > %.1f deg: the phone moved in the window",
                         double(in.c.phone_heading_spread_deg()), in.o.max_phone_spread_deg)});
}

// The bud's data are there and, when they are, the head held still ("no sharp
// head movements occurred"): the gyro first, then the field's own change.
void bud_data_and_stillness(const CheckInput& in, std::vector<Failure>& fs) {
  if (!in.stream_gap.empty()) {
    fs.push_back({msg::REJECT_STALE, in.stream_gap});
    return;
  }
  if (in.w.mag_count < in.o.min_mag_samples || in.w.imu_count < in.o.min_imu_samples) {
    const double window_s = static_cast<double>(in.c.window_end_ns() - in.c.window_start_ns()) * 1e-9;
    fs.push_back({msg::REJECT_TOO_FEW_SAMPLES,
                  format("%u mag / %u imu samples in %.2f s (need %u / %u)", in.w.mag_count, in.w.imu_count,
                         window_s, in.o.min_mag_samples, in.o.min_imu_samples)});
    return;
  }
  if (in.w.max_gyro_radps > in.o.max_gyro_radps)
    fs.push_back({msg::REJECT_HEAD_MOVEMENT,
                  format("head moved: gyro %.2f rad/s > %.2f rad/s", in.w.max_gyro_radps, in.o.max_gyro_radps)});
  else if (in.w.mag_heading_change_deg > in.o.max_mag_heading_change_deg)
    fs.push_back({msg::REJECT_HEAD_MOVEMENT,
                  format("head moved: field changed %.1f uT (~%.0f deg) > %.0f deg", in.w.field_change_ut,
                         in.w.mag_heading_change_deg, in.o.max_mag_heading_change_deg)});
}

// Radio and audio (§III: a streaming radio offsets the field by ~10 uT).
void radio_quiet(const CheckInput& in, std::vector<Failure>& fs) {
  if (in.w.radio_active && in.o.radio_policy == RadioPolicy::kReject)
    fs.push_back({msg::REJECT_RADIO_ACTIVE, "radio/audio active during the window"});
}

constexpr Check kChecks[] = {phone_field_magnitude, phone_portrait, phone_heading_quality, bud_data_and_stillness,
                             radio_quiet};

}  // namespace


Result<FieldReference> FieldReference::create(double latitude_deg, double longitude_deg, double altitude_km,
                                              double decimal_year) {
  FieldReference f;
  f.latitude_deg_ = latitude_deg;
  f.longitude_deg_ = longitude_deg;
  f.altitude_km_ = altitude_km;
  f.decimal_year_ = decimal_year;
  const auto& wmm = wmm::Model::wmm2025();
  // Check the place (and a fixed date) now, so a bad configuration is refused
  // before anything runs rather than turning every candidate into REJECT_OTHER.
  const double year = decimal_year > 0 ? decimal_year : wmm.epoch();
  auto e = wmm.evaluate({latitude_deg, longitude_deg, altitude_km}, year);
  if (!e) return Error{"World Magnetic Model: " + e.error().message};
  f.fixed_ = {e->total_nt * 1e-3, e->horizontal_nt * 1e-3};
  return f;
}

Result<ExpectedField> FieldReference::at(int64_t time_ns) const {
  if (decimal_year_ > 0) return fixed_;
  auto e = wmm::Model::wmm2025().evaluate({latitude_deg_, longitude_deg_, altitude_km_}, domain::decimal_year_from_unix_ns(time_ns),
                                          /*allow_extrapolation=*/true);
  if (!e) return Error{e.error().message};
  return ExpectedField{e->total_nt * 1e-3, e->horizontal_nt * 1e-3};
}

int device_side(const std::string& device_id) {
  const auto slash = device_id.find('/');
  if (slash == std::string::npos || !domain::is_valid_user_id(device_id.substr(0, slash))) return -1;
  const std::string side = device_id.substr(slash + 1);
  if (side == "left") return 0;
  if (side == "right") return 1;
  return -1;
}

std::string candidate_problem(const msg::AlignmentCandidate& c, double max_window_s, double max_clock_skew_s,
                              int64_t now_ns) {
  const float vals[] = {c.phone_heading_deg(),       c.phone_heading_spread_deg(), c.phone_heading_accuracy_deg(),
                        c.phone_field_magnitude_ut(), c.phone_gravity_x_mps2(),     c.phone_gravity_y_mps2(),
                        c.phone_gravity_z_mps2()};
  for (const float v : vals)
    if (!std::isfinite(v)) return "candidate has a non-finite value";
  if (c.candidate_id() == 0) return "candidate_id 0";
  if (static_cast<uint32_t>(c.source()) > static_cast<uint32_t>(msg::CANDIDATE_GLANCE))
    return format("unknown candidate source %u", static_cast<unsigned>(c.source()));
  if (c.phone_heading_deg() < 0.0f || c.phone_heading_deg() >= 360.0f)
    return format("phone heading %.1f deg outside [0, 360)", double(c.phone_heading_deg()));
  if (c.phone_heading_spread_deg() < 0.0f) return "negative phone heading spread";
  if (c.phone_field_magnitude_ut() < 0.0f || c.phone_field_magnitude_ut() > 10000.0f)
    return format("phone |B| %.1f uT out of range", double(c.phone_field_magnitude_ut()));
  if (c.phone_heading_accuracy_deg() > 360.0f) return "phone accuracy above 360 deg";
  const double g = std::sqrt(double(c.phone_gravity_x_mps2()) * c.phone_gravity_x_mps2() +
                             double(c.phone_gravity_y_mps2()) * c.phone_gravity_y_mps2() +
                             double(c.phone_gravity_z_mps2()) * c.phone_gravity_z_mps2());
  if (g > 160.0) return format("phone gravity %.1f m/s^2 out of range", g);
  if (c.phone_sample_count() == 0) return "no phone samples";
  if (c.window_end_ns() < c.window_start_ns() || c.sample_time_ns() < c.window_start_ns() ||
      c.sample_time_ns() > c.window_end_ns())
    return "window inverted or centre outside it";
  if (static_cast<double>(c.window_end_ns() - c.window_start_ns()) * 1e-9 > max_window_s)
    return format("window %.2f s longer than %.2f s",
                  static_cast<double>(c.window_end_ns() - c.window_start_ns()) * 1e-9, max_window_s);
  if (!domain::plausible_time(c.sample_time_ns(), now_ns, max_clock_skew_s)) return "candidate time far from the host clock";
  return {};
}

ReferenceChecksStage::Device* ReferenceChecksStage::device(const std::string& id, int64_t now_ns) {
  return util::find_or_admit(devices_, id, device_side(id) >= 0, now_ns,
                             {o_.max_devices, o_.device_idle_timeout_s, "bad_device_id", "too_many_devices",
                              "device_evicted_idle"},
                             reject_, [this] { return Device(o_); });
}

ReferenceChecksStage::User* ReferenceChecksStage::user(const std::string& id, int64_t now_ns) {
  auto it = users_.find(id);
  if (it != users_.end()) {
    it->second.last_seen_ns = now_ns;
    return &it->second;
  }
  // Only a user with nothing pending may make room: its state is just the
  // memory of old candidate ids.
  if (!util::make_room(users_, o_.max_users, now_ns, o_.device_idle_timeout_s, reject_, "too_many_users",
                       "user_evicted_idle", [](const User& u) { return u.pending.empty(); }))
    return nullptr;
  User& u = users_[id];
  u.last_seen_ns = now_ns;
  return &u;
}

std::vector<std::pair<int, std::string>> ReferenceChecksStage::buds_of(const std::string& user,
                                                                       int64_t now_ns) const {
  std::vector<std::pair<int, std::string>> r;
  for (int side = 0; side < 2; ++side) {
    const std::string id = user + "/" + kSides[side];
    auto it = devices_.find(id);
    if (it != devices_.end() &&
        static_cast<double>(now_ns - it->second.last_seen_ns) * 1e-9 <= o_.device_idle_timeout_s)
      r.emplace_back(side, id);
  }
  return r;
}

bool ReferenceChecksStage::batch_ids_ok(const std::string& device_id, const std::string& user_id) {
  if (domain::user_matches_device(device_id, user_id)) return true;
  reject_("user_mismatch");
  return false;
}

std::vector<msg::CalibrationReference> ReferenceChecksStage::on_mag(const msg::MagBatch& b, int64_t now_ns) {
  std::vector<msg::CalibrationReference> out;
  const std::string id = b.device_id().to_string();
  Device* d = device(id, now_ns);
  if (d == nullptr || !batch_ids_ok(id, b.user_id().to_string())) return out;
  const bool streaming = b.radio_active() || b.audio_active();
  for (const auto& s : b.samples()) {
    if (!std::isfinite(s.x_ut()) || !std::isfinite(s.y_ut()) || !std::isfinite(s.z_ut())) {
      reject_("mag_not_finite");
      continue;
    }
    if (std::abs(s.x_ut()) > o_.max_field_ut || std::abs(s.y_ut()) > o_.max_field_ut ||
        std::abs(s.z_ut()) > o_.max_field_ut) {
      reject_("mag_out_of_range");
      continue;
    }
    if (!domain::plausible_time(s.sample_time_ns(), now_ns, o_.max_clock_skew_s)) {
      reject_("mag_time_implausible");
      continue;
    }
    // Compensated with an identified model, a streaming sample is a quiet
    // one once the transient has settled: a shape the model does not know (an
    // overshoot, a second time constant) is largest in the seconds after an
    // edge, and a reference there would carry it into the calibration.
    const domain::InterferenceLevel& level = d->interference_level;
    d->interference_level.advance(s.sample_time_ns(), b.audio_active(), b.audio_volume(), d->interference);
    const bool settled = level.edge_ns() == INT64_MIN ||
                         static_cast<double>(s.sample_time_ns() - level.edge_ns()) * 1e-9 >= o_.interference_settle_s;
    const bool compensated = d->interference.identified && settled && !d->committed;
    const Eigen::Vector3d c = Eigen::Vector3d(s.x_ut(), s.y_ut(), s.z_ut()) -
                              (d->committed ? Eigen::Vector3d::Zero() : level.offset_ut(d->interference));
    const bool radio = streaming && !compensated;
    switch (d->mag.offer({s.sample_time_ns(), static_cast<float>(c.x()), static_cast<float>(c.y()),
                          static_cast<float>(c.z()), radio})) {
      case SampleRing<MagPoint>::Offer::kBackwards: reject_("mag_time_backwards"); break;
      case SampleRing<MagPoint>::Offer::kReset: reject_("mag_time_reset"); break;
      case SampleRing<MagPoint>::Offer::kAccepted: break;
    }
  }
  serve(id, now_ns, out);
  return out;
}

void ReferenceChecksStage::on_interference(const msg::InterferenceModel& m, int64_t now_ns) {
  domain::InterferenceModel model;
  if (const char* why = domain::read_interference_model(m, &model)) {
    reject_(why);
    return;
  }
  Device* d = device(m.device_id().to_string(), now_ns);
  if (d == nullptr) return;
  d->interference = model;
}

void ReferenceChecksStage::on_calibration(const msg::Calibration& c, int64_t now_ns) {
  if (static_cast<uint32_t>(c.state()) > msg::CALIBRATION_DROPPED) {
    reject_("calibration_invalid_state");
    return;
  }
  Device* d = device(c.device_id().to_string(), now_ns);
  if (d == nullptr) return;
  d->committed = d->committed || c.state() == msg::CALIBRATION_COMMITTED;
}

std::vector<msg::CalibrationReference> ReferenceChecksStage::on_imu(const msg::ImuBatch& b, int64_t now_ns) {
  std::vector<msg::CalibrationReference> out;
  const std::string id = b.device_id().to_string();
  Device* d = device(id, now_ns);
  if (d == nullptr || !batch_ids_ok(id, b.user_id().to_string())) return out;
  for (const auto& s : b.samples()) {
    const float v[] = {s.accel_x_mps2(), s.accel_y_mps2(), s.accel_z_mps2(),
                       s.gyro_x_radps(), s.gyro_y_radps(), s.gyro_z_radps()};
    if (!std::all_of(std::begin(v), std::end(v), [](float x) { return std::isfinite(x); })) {
      reject_("imu_not_finite");
      continue;
    }
    const double a = std::sqrt(double(v[0]) * v[0] + double(v[1]) * v[1] + double(v[2]) * v[2]);
    const double w = std::sqrt(double(v[3]) * v[3] + double(v[4]) * v[4] + double(v[5]) * v[5]);
    if (a > o_.max_accel_mps2 || w > o_.max_gyro_range_radps) {
      reject_("imu_out_of_range");
      continue;
    }
    if (!domain::plausible_time(s.sample_time_ns(), now_ns, o_.max_clock_skew_s)) {
      reject_("imu_time_implausible");
      continue;
    }
    switch (d->imu.offer({s.sample_time_ns(), v[0], v[1], v[2], static_cast<float>(w), v[3], v[4], v[5]})) {
      case SampleRing<ImuPoint>::Offer::kBackwards: reject_("imu_time_backwards"); break;
      case SampleRing<ImuPoint>::Offer::kReset: reject_("imu_time_reset"); break;
      case SampleRing<ImuPoint>::Offer::kAccepted: break;
    }
  }
  serve(id, now_ns, out);
  return out;
}

std::vector<msg::CalibrationReference> ReferenceChecksStage::on_orientation(const msg::Orientation& o,
                                                                            int64_t now_ns) {
  std::vector<msg::CalibrationReference> out;
  if (!o_.use_orientation || !o.tilt_valid()) return out;
  switch (domain::check_unit_quaternion(o.qw(), o.qx(), o.qy(), o.qz())) {
    case domain::QuaternionCheck::kNotFinite: reject_("orientation_not_finite"); return out;
    case domain::QuaternionCheck::kNotUnit: reject_("orientation_not_unit"); return out;
    case domain::QuaternionCheck::kUnit: break;
  }
  if (!domain::plausible_time(o.sample_time_ns(), now_ns, o_.max_clock_skew_s)) {
    reject_("orientation_time_implausible");
    return out;
  }
  // Only buds whose samples came: an attitude alone neither judges nor takes a place.
  const std::string id = o.device_id().to_string();
  auto it = devices_.find(id);
  if (it == devices_.end() || !batch_ids_ok(id, o.user_id().to_string())) return out;
  Device* d = &it->second;
  const Eigen::Vector3d up = domain::up_in_body(Eigen::Quaterniond(o.qw(), o.qx(), o.qy(), o.qz()));
  const UpPoint p{o.sample_time_ns(), static_cast<float>(up.x()), static_cast<float>(up.y()),
                  static_cast<float>(up.z())};
  switch (d->up.offer(p)) {
    case SampleRing<UpPoint>::Offer::kBackwards: reject_("orientation_time_backwards"); break;
    case SampleRing<UpPoint>::Offer::kReset: reject_("orientation_time_reset"); break;
    case SampleRing<UpPoint>::Offer::kAccepted: d->up_arrived_ns = now_ns; break;
  }
  serve(id, now_ns, out);
  return out;
}

bool ReferenceChecksStage::orientation_up(const Device& d, int64_t t_ns, double up[3]) const {
  if (!o_.use_orientation) return false;
  const auto& ups = d.up.samples();
  const auto after = std::lower_bound(ups.begin(), ups.end(), t_ns,
                                      [](const UpPoint& p, int64_t t) { return p.time_ns < t; });
  if (after == ups.end()) return false;
  if (after->time_ns == t_ns) {
    up[0] = after->ux, up[1] = after->uy, up[2] = after->uz;
    return true;
  }
  if (after == ups.begin()) return false;
  const UpPoint& b = *after;
  const UpPoint& a = *(after - 1);
  if (static_cast<double>(b.time_ns - a.time_ns) * 1e-9 > o_.orientation_max_gap_s) return false;
  const double f = static_cast<double>(t_ns - a.time_ns) / static_cast<double>(b.time_ns - a.time_ns);
  const double v[3] = {a.ux + f * (b.ux - a.ux), a.uy + f * (b.uy - a.uy), a.uz + f * (b.uz - a.uz)};
  const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (!(n > 0.5)) return false;
  for (int k = 0; k < 3; ++k) up[k] = v[k] / n;
  return true;
}

std::vector<msg::CalibrationReference> ReferenceChecksStage::on_candidate(const msg::AlignmentCandidate& c,
                                                                          int64_t now_ns) {
  std::vector<msg::CalibrationReference> out;
  const std::string uid = c.user_id().to_string();
  if (!domain::is_valid_user_id(uid)) {
    reject_("bad_user_id");
    return out;
  }
  User* u = user(uid, now_ns);
  if (u == nullptr) return out;
  const std::string problem = candidate_problem(c, o_.max_window_s, o_.max_clock_skew_s, now_ns);
  if (!problem.empty()) {
    reject_("candidate_invalid");
    for (const auto& [side, id] : buds_of(uid, now_ns)) {
      out.push_back(invalid(c, id, problem, now_ns));
      count(out.back());
    }
    return out;
  }
  if (std::find(u->recent_ids.begin(), u->recent_ids.end(), c.candidate_id()) != u->recent_ids.end()) {
    reject_("candidate_duplicate");
    return out;
  }
  if (u->pending.size() >= o_.max_pending_per_user) {
    reject_("too_many_pending_candidates");
    return out;
  }
  u->recent_ids.push_back(c.candidate_id());
  while (u->recent_ids.size() > o_.recent_candidates) u->recent_ids.pop_front();

  Pending p;
  p.candidate = c;
  p.deadline_ns = now_ns + domain::seconds_to_ns(o_.timeout_s);
  auto f = field_.at(c.sample_time_ns());
  if (!f) {
    // Only reachable with an automatic date the model cannot evaluate.
    for (const auto& [side, id] : buds_of(uid, now_ns)) {
      msg::CalibrationReference r = invalid(c, id, "", now_ns);
      r.reason(msg::REJECT_OTHER);
      r.detail(("World Magnetic Model: " + f.error().message).substr(0, kDetailMax));
      out.push_back(r);
      count(r);
    }
    return out;
  }
  p.field = *f;
  u->pending.push_back(p);
  for (const auto& [side, id] : buds_of(uid, now_ns)) serve(id, now_ns, out);
  return out;
}

std::vector<msg::CalibrationReference> ReferenceChecksStage::tick(int64_t now_ns) {
  std::vector<msg::CalibrationReference> out;
  for (auto& [uid, u] : users_) {
    std::vector<Pending> keep;
    for (Pending& p : u.pending) {
      if (now_ns < p.deadline_ns) {
        keep.push_back(p);
        continue;
      }
      const auto buds = buds_of(uid, now_ns);
      bool any = p.done[0] || p.done[1];
      for (const auto& [side, id] : buds) {
        if (p.done[side]) continue;
        out.push_back(judge(p, id, devices_.at(id), now_ns));
        count(out.back());
        any = true;
      }
      if (!any) reject_("candidate_no_devices");
    }
    u.pending.swap(keep);
  }
  return out;
}

void ReferenceChecksStage::serve(const std::string& device_id, int64_t now_ns,
                                 std::vector<msg::CalibrationReference>& out) {
  const int side = device_side(device_id);
  const std::string uid = device_id.substr(0, device_id.find('/'));
  auto uit = users_.find(uid);
  auto dit = devices_.find(device_id);
  if (side < 0 || uit == users_.end() || dit == devices_.end()) return;
  const Device& d = dit->second;
  std::vector<Pending>& pending = uit->second.pending;
  for (Pending& p : pending) {
    const int64_t end = p.candidate.window_end_ns();
    // Covered: both streams have reached the window's end, so nothing more can
    // fall into it (samples of a device arrive in time order).
    if (p.done[side] || d.mag.newest_ns() < end || d.imu.newest_ns() < end) continue;
    // The heading stage's attitude is on its way (it flows, but not yet past the reference).
    const int64_t up_ns = d.up.newest_ns();
    if (o_.use_orientation && up_ns != INT64_MIN && up_ns < p.candidate.sample_time_ns() &&
        static_cast<double>(now_ns - d.up_arrived_ns) * 1e-9 <= o_.orientation_live_s)
      continue;
    out.push_back(judge(p, device_id, d, now_ns));
    count(out.back());
    p.done[side] = true;
  }
  pending.erase(std::remove_if(pending.begin(), pending.end(), [](const Pending& p) { return p.done[0] && p.done[1]; }),
                pending.end());
}

namespace {

// A reference's identity: the candidate it answers, for which bud, when judged.
msg::CalibrationReference reference_for(const msg::AlignmentCandidate& c, const std::string& device_id,
                                        int64_t now_ns) {
  msg::CalibrationReference r;
  r.device_id(device_id);
  r.user_id(c.user_id());
  r.candidate_id(c.candidate_id());
  r.sample_time_ns(c.sample_time_ns());
  r.receive_time_ns(now_ns);
  return r;
}

}  // namespace

msg::CalibrationReference ReferenceChecksStage::invalid(const msg::AlignmentCandidate& c,
                                                        const std::string& device_id, const std::string& why,
                                                        int64_t now_ns) {
  msg::CalibrationReference r = reference_for(c, device_id, now_ns);
  r.accepted(false);
  r.reason(msg::REJECT_INVALID_INPUT);
  r.detail(("invalid candidate: " + why).substr(0, kDetailMax));
  r.radio_active(false);
  r.phone_heading_deg(std::isfinite(c.phone_heading_deg()) ? c.phone_heading_deg() : 0.0f);
  r.phone_heading_accuracy_deg(-1.0f);
  return r;
}

void ReferenceChecksStage::count(const msg::CalibrationReference& r) {
  if (!r.accepted()) reject_(counter_name(r.reason()));
}

msg::CalibrationReference ReferenceChecksStage::judge(const Pending& p, const std::string& device_id,
                                                      const Device& d, int64_t now_ns) {
  const msg::AlignmentCandidate& c = p.candidate;
  const WindowSummary w = summarize(d.mag, d.imu, c.window_start_ns(), c.window_end_ns(), o_.mag_smoothing_s,
                                    p.field.horizontal_ut);
  msg::CalibrationReference r = reference_for(c, device_id, now_ns);
  r.phone_heading_deg(c.phone_heading_deg());
  r.mean_field_x_ut(static_cast<float>(w.mean_field_ut[0]));
  r.mean_field_y_ut(static_cast<float>(w.mean_field_ut[1]));
  r.mean_field_z_ut(static_cast<float>(w.mean_field_ut[2]));
  // The up direction: the heading stage's attitude at the reference; else the
  // accelerometer over a longer span, when the IMU has one; else the window's own mean.
  double filtered[3];
  const WindowGravity up = window_gravity(d.imu, c.sample_time_ns(), o_.gravity_half_window_s, o_.gravity_max_gap_s);
  const double* gravity = up.samples > w.imu_count ? up.up_mps2 : w.mean_accel_mps2;
  if (orientation_up(d, c.sample_time_ns(), filtered)) {
    for (double& g : filtered) g *= kStandardGravity;
    gravity = filtered;
  }
  r.mean_gravity_x_mps2(static_cast<float>(gravity[0]));
  r.mean_gravity_y_mps2(static_cast<float>(gravity[1]));
  r.mean_gravity_z_mps2(static_cast<float>(gravity[2]));
  r.sample_count(w.mag_count);
  r.field_spread_ut(static_cast<float>(w.field_spread_ut));
  r.max_gyro_radps(static_cast<float>(w.max_gyro_radps));
  r.phone_field_magnitude_ut(c.phone_field_magnitude_ut());
  r.phone_heading_accuracy_deg(c.phone_heading_accuracy_deg());

  const std::string gap = [&] {
    const std::string mag_gap = stream_gap(d.mag, "mag", c.window_start_ns(), c.window_end_ns());
    return mag_gap.empty() ? stream_gap(d.imu, "imu", c.window_start_ns(), c.window_end_ns()) : mag_gap;
  }();
  const CheckInput in{c, w, p.field, o_, gap};
  std::vector<Failure> fs;
  for (const Check check : kChecks) check(in, fs);
  r.radio_active(w.radio_active && o_.radio_policy != RadioPolicy::kAccept);

  if (fs.empty()) {
    r.accepted(true);
    r.reason(msg::REJECT_NONE);
    r.detail(r.radio_active() ? "accepted; radio/audio active during the window (flagged)" : "accepted");
  } else {
    r.accepted(false);
    r.reason(fs.front().reason);
    r.detail(compose_detail(fs));
  }
  return r;
}

size_t ReferenceChecksStage::mag_buffered(const std::string& device) const {
  auto it = devices_.find(device);
  return it == devices_.end() ? 0 : it->second.mag.size();
}

size_t ReferenceChecksStage::imu_buffered(const std::string& device) const {
  auto it = devices_.find(device);
  return it == devices_.end() ? 0 : it->second.imu.size();
}

size_t ReferenceChecksStage::pending(const std::string& user) const {
  auto it = users_.find(user);
  return it == users_.end() ? 0 : it->second.pending.size();
}

}  // namespace earmag::reference_checks
