#include "lr_fusion.h"
#include "earmag/domain/units.h"
#include "util/idle_table.h"

#include "earmag/domain/heading_math.h"
#include "earmag/domain/ids.h"

#include <algorithm>
#include <cmath>

namespace earmag::fusion {
namespace {

using domain::kDegToRad;
using domain::kRadToDeg;

int64_t seconds_to_ns(double s) { return static_cast<int64_t>(std::llround(s * 1e9)); }

bool finite3(float a, float b, float c) {
  return std::isfinite(a) && std::isfinite(b) && std::isfinite(c);
}

// Headings computed with a calibration: they turn with the head whether or
// not they were valid, so the gyro check can use them.
bool follows_head(msg::HeadingInvalidReason r) {
  return r == msg::HEADING_OK || r == msg::HEADING_HEALTH_INVALID ||
         r == msg::HEADING_CALIBRATION_PROVISIONAL || r == msg::HEADING_FIELD_ANOMALY ||
         r == msg::HEADING_CONVERGING;
}

}  // namespace

LrFusion::LrFusion(FusionOptions options, Reject reject) : o_(options), reject_(std::move(reject)) {}

LrFusion::User* LrFusion::user_for(const std::string& device_id, Side** side, int64_t now_ns) {
  if (!domain::is_valid_device_id(device_id)) {
    reject_("bad_device_id");
    return nullptr;
  }
  const auto slash = device_id.find('/');
  const std::string user_id = device_id.substr(0, slash);
  auto it = users_.find(user_id);
  if (it == users_.end()) {
    if (!util::make_room(users_, o_.max_users, now_ns, o_.user_idle_timeout_s, reject_, "too_many_users",
                         "user_evicted_idle"))
      return nullptr;
    it = users_.emplace(user_id, User(o_.yaw)).first;
  }
  it->second.last_seen_ns = now_ns;
  *side = device_id.compare(slash + 1, std::string::npos, "left") == 0 ? &it->second.left : &it->second.right;
  return &it->second;
}

void LrFusion::drain_windows(Side& s) {
  for (const auto& w : s.yaw.take_windows()) {
    if (w.short_window) continue;
    const double tolerance = o_.gyro_abs_threshold_deg + o_.gyro_bias_allowance_dps * w.length_s +
                             o_.gyro_rel_threshold * w.max_rotation_deg;
    s.last_window_ns = w.end_ns;
    if (std::abs(w.max_discrepancy_deg) > tolerance) s.last_bad_ns = w.end_ns;
  }
}

bool LrFusion::consistent(const Side& s, int64_t t) const {
  return s.last_window_ns != INT64_MIN && t - s.last_window_ns <= seconds_to_ns(o_.gyro_stale_s) &&
         !inconsistent(s, t);
}

bool LrFusion::inconsistent(const Side& s, int64_t t) const {
  return s.last_bad_ns != INT64_MIN && t - s.last_bad_ns <= seconds_to_ns(o_.gyro_memory_s);
}

msg::HealthState LrFusion::effective_health(const Side& s) const {
  // A verdict on an older calibration says nothing about the one in use: a
  // new version starts VALID (as the drift monitor itself resets it).
  if (!s.health_known || s.health_version < s.version) return msg::HEALTH_VALID;
  return s.health;
}

void LrFusion::on_health(const msg::CalibrationHealth& h, int64_t now_ns) {
  if (static_cast<uint32_t>(h.state()) > msg::HEALTH_INVALID) {
    reject_("health_invalid_state");
    return;
  }
  Side* s = nullptr;
  if (user_for(h.device_id().to_string(), &s, now_ns) == nullptr) return;
  // Older than the last verdict is stale, unless it is about the version the
  // side's headings now carry: a fitter that restarted its numbering.
  if (s->health_known && h.calibration_version() < s->health_version && h.calibration_version() != s->version) {
    reject_("health_stale_version");
    return;
  }
  s->health_known = true;
  s->health = h.state();
  s->health_version = h.calibration_version();
}

void LrFusion::on_imu(const msg::ImuBatch& batch, int64_t now_ns) {
  Side* s = nullptr;
  if (user_for(batch.device_id().to_string(), &s, now_ns) == nullptr) return;
  for (const auto& x : batch.samples()) {
    if (!finite3(x.accel_x_mps2(), x.accel_y_mps2(), x.accel_z_mps2()) ||
        !finite3(x.gyro_x_radps(), x.gyro_y_radps(), x.gyro_z_radps())) {
      reject_("imu_not_finite");
      continue;
    }
    const Eigen::Vector3d a(x.accel_x_mps2(), x.accel_y_mps2(), x.accel_z_mps2());
    const Eigen::Vector3d g(x.gyro_x_radps(), x.gyro_y_radps(), x.gyro_z_radps());
    if (a.norm() > o_.max_accel_mps2 || g.norm() > o_.max_gyro_radps) {
      reject_("imu_out_of_range");
      continue;
    }
    if (x.sample_time_ns() <= s->last_imu_ns) {
      if (++s->imu_backwards_run < o_.time_reset_after) {
        reject_("imu_time_backwards");
        continue;
      }
      reject_("imu_time_reset");
      s->yaw = domain::YawConsistency(o_.yaw);
    }
    s->imu_backwards_run = 0;
    s->last_imu_ns = x.sample_time_ns();
    s->yaw.add_imu(a, g, x.sample_time_ns());
  }
  drain_windows(*s);
}

std::optional<msg::FusedHeading> LrFusion::on_heading(const msg::Heading& h, int64_t now_ns) {
  const std::string device_id = h.device_id().to_string();
  if (!std::isfinite(h.heading_deg()) || !std::isfinite(h.facing_heading_deg()) ||
      !std::isfinite(h.uncertainty_deg()) || !std::isfinite(h.mag_heading_deg())) {
    reject_("heading_not_finite");
    return std::nullopt;
  }
  if (h.heading_deg() < 0.0f || h.heading_deg() >= 360.0f || h.facing_heading_deg() < 0.0f ||
      h.facing_heading_deg() >= 360.0f || h.uncertainty_deg() < 0.0f || h.mag_heading_deg() < 0.0f ||
      h.mag_heading_deg() >= 360.0f) {
    reject_("heading_out_of_range");
    return std::nullopt;
  }
  const std::string user_id = h.user_id().to_string();
  if (!user_id.empty() && device_id.compare(0, user_id.size() + 1, user_id + "/") != 0) {
    reject_("user_mismatch");
    return std::nullopt;
  }
  Side* s = nullptr;
  User* u = user_for(device_id, &s, now_ns);
  if (u == nullptr) return std::nullopt;
  const int64_t t = h.sample_time_ns();
  if (t <= s->t) {
    if (++s->heading_backwards_run < o_.time_reset_after) {
      reject_("heading_time_backwards");
      return std::nullopt;
    }
    reject_("heading_time_reset");
    s->yaw.reset_series();
    u->last_output_ns = INT64_MIN;
  }
  s->heading_backwards_run = 0;
  s->has_heading = true;
  s->t = t;
  s->facing_deg = h.facing_heading_deg();
  s->uncertainty_deg = h.uncertainty_deg();
  s->valid = h.valid();
  s->provisional = h.valid() && h.provisional();
  s->version = h.calibration_version();
  if (follows_head(h.invalid_reason())) {
    // Headings of two calibrations must not be differenced.
    if (s->version != s->tracked_version) {
      s->yaw.reset_series();
      s->tracked_version = s->version;
    }
    s->yaw.add_heading(t, h.mag_heading_deg());  // the magnetometer's own, against the gyro
    drain_windows(*s);
  }
  const std::string uid = device_id.substr(0, device_id.find('/'));
  update_flag(*u, t);
  if (u->last_output_ns != INT64_MIN && t - u->last_output_ns < seconds_to_ns(o_.min_period_s))
    return std::nullopt;
  u->last_output_ns = t;
  return fuse(uid, *u, t, now_ns);
}

void LrFusion::update_flag(User& u, int64_t t) {
  Side& l = u.left;
  Side& r = u.right;
  // A refit of the flagged bud is a fresh start for it.
  if (u.flagged != 0 && (u.flagged == 1 ? l.version : r.version) != u.flagged_version) {
    u.flagged = 0;
    u.agree_since = INT64_MIN;
  }
  const bool both = l.has_heading && r.has_heading && l.valid && r.valid &&
                    std::abs(static_cast<double>(l.t - r.t)) * 1e-9 <= o_.flag_max_skew_s &&
                    std::abs(static_cast<double>(t - std::min(l.t, r.t))) * 1e-9 <= o_.max_skew_s;
  if (!both) return;
  const double d = domain::angle_diff_deg(domain::angle_diff_deg(l.facing_deg, r.facing_deg), u.bias_deg);
  if (u.flagged == 0) {
    if (std::abs(d) <= o_.flag_threshold_deg) {
      u.disagree_since = INT64_MIN;
    } else {
      if (u.disagree_since == INT64_MIN) u.disagree_since = t;
      if (t - u.disagree_since >= seconds_to_ns(o_.flag_persist_s)) {
        // Only the gyros can say which side moved: flag the side that stopped
        // turning with its gyro while the other still does.
        const bool left_bad = inconsistent(l, t) && consistent(r, t);
        const bool right_bad = inconsistent(r, t) && consistent(l, t);
        if (left_bad != right_bad) {
          u.flagged = left_bad ? 1 : 2;
          u.flagged_version = left_bad ? l.version : r.version;
          u.agree_since = INT64_MIN;
        }
      }
    }
  } else {
    if (std::abs(d) < o_.unflag_threshold_deg) {
      if (u.agree_since == INT64_MIN) u.agree_since = t;
      if (t - u.agree_since >= seconds_to_ns(o_.unflag_persist_s)) {
        u.flagged = 0;
        u.disagree_since = INT64_MIN;
      }
    } else {
      u.agree_since = INT64_MIN;
    }
  }
  // Learn the residual mounting bias only from a pair everyone trusts.
  if (o_.learn_bias && u.flagged == 0 && std::abs(d) < o_.unflag_threshold_deg &&
      effective_health(l) == msg::HEALTH_VALID && effective_health(r) == msg::HEALTH_VALID &&
      consistent(l, t) && consistent(r, t)) {
    if (u.last_bias_ns != INT64_MIN && t > u.last_bias_ns) {
      const double dt = std::min(1.0, static_cast<double>(t - u.last_bias_ns) * 1e-9);
      const double alpha = std::min(1.0, dt / o_.bias_time_constant_s);
      u.bias_deg = std::clamp(u.bias_deg + alpha * d, -o_.max_bias_deg, o_.max_bias_deg);
    }
    u.last_bias_ns = t;
  } else {
    u.last_bias_ns = INT64_MIN;
  }
}

msg::FusedHeading LrFusion::fuse(const std::string& user_id, User& u, int64_t t, int64_t now_ns) {
  msg::FusedHeading f;
  f.user_id(user_id);
  f.sample_time_ns(t);
  f.receive_time_ns(now_ns);
  const int64_t skew = seconds_to_ns(o_.max_skew_s);
  auto present = [&](const Side& s) { return s.has_heading && s.valid && std::llabs(t - s.t) <= skew; };
  const bool left_present = present(u.left), right_present = present(u.right);
  f.disagreement_deg(left_present && right_present
                         ? static_cast<float>(std::abs(domain::angle_diff_deg(u.left.facing_deg, u.right.facing_deg)))
                         : -1.0f);
  f.flagged_device(u.flagged == 0 ? std::string() : user_id + (u.flagged == 1 ? "/left" : "/right"));

  struct Term {
    double heading, weight;
  };
  std::vector<Term> terms;
  bool provisional = false;
  auto consider = [&](const Side& s, bool is_left, bool side_present) {
    if (!side_present || u.flagged == (is_left ? 1 : 2)) return false;
    const msg::HealthState health = effective_health(s);
    if (health == msg::HEALTH_INVALID) return false;
    const double sigma = std::max<double>(s.uncertainty_deg, o_.min_uncertainty_deg);
    double w = 1.0 / (sigma * sigma);
    if (health == msg::HEALTH_SUSPECT) w *= o_.suspect_weight;
    // Half the learnt L − R bias off each side puts both on their midpoint.
    const double corrected = s.facing_deg + (o_.learn_bias ? (is_left ? -0.5 : 0.5) * u.bias_deg : 0.0);
    terms.push_back({corrected, w});
    provisional = provisional || s.provisional;
    return true;
  };
  f.left_used(consider(u.left, true, left_present));
  f.right_used(consider(u.right, false, right_present));
  if (terms.empty()) {
    f.valid(false);
    f.heading_deg(0.0f);
    f.uncertainty_deg(180.0f);
    return f;
  }
  double sw = 0, ss = 0, sc = 0;
  for (const auto& x : terms) {
    sw += x.weight;
    ss += x.weight * std::sin(x.heading * kDegToRad);
    sc += x.weight * std::cos(x.heading * kDegToRad);
  }
  const double mean = domain::wrap_360(std::atan2(ss, sc) * kRadToDeg);
  double spread = 0;
  for (const auto& x : terms) {
    const double dev = domain::angle_diff_deg(x.heading, mean);
    spread += x.weight * dev * dev;
  }
  spread /= sw;
  float heading = static_cast<float>(mean);
  if (heading >= 360.0f) heading = 0.0f;  // a double just below 360 rounds up
  f.heading_deg(heading);
  f.uncertainty_deg(static_cast<float>(std::min(180.0, std::sqrt(1.0 / sw + spread))));
  f.valid(true);
  f.provisional(provisional);
  return f;
}

double LrFusion::bias_deg(const std::string& user_id) const {
  auto it = users_.find(user_id);
  return it == users_.end() ? 0.0 : it->second.bias_deg;
}

}  // namespace earmag::fusion
