#include "earmag/domain/yaw_consistency.h"
#include "earmag/domain/units.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace earmag::domain {

YawConsistency::YawConsistency(Options o) : o_(o), gravity_(o.gravity) {}

void YawConsistency::set_up(int64_t t_ns, const Eigen::Vector3d& up_unit) {
  if (!up_unit.allFinite() || std::abs(up_unit.norm() - 1.0) > 1e-2) return;
  // Only an up for the IMU's present: one for a time the gyro has already passed
  // would have to be carried over rotation this class no longer holds.
  if (last_imu_ns_ != INT64_MIN && t_ns < last_imu_ns_) return;
  external_up_ = up_unit.normalized();
  external_up_ns_ = t_ns;
  external_up_valid_ = true;
}

void YawConsistency::add_imu(const Eigen::Vector3d& accel, const Eigen::Vector3d& gyro, int64_t t) {
  const int64_t max_gap = seconds_to_ns(o_.max_gap_s);
  if (!track_.empty() && t - last_imu_ns_ > max_gap) {
    // Nothing can be integrated across the hole: headings inside it have no
    // gyro to compare with, and the ones before it were either processed or
    // will find no bracket and restart the series.
    track_.clear();
  }
  gravity_.update(accel, gyro, t);
  if (external_up_valid_) {
    if (std::abs(static_cast<double>(t - external_up_ns_)) * 1e-9 > o_.external_up_max_age_s) {
      external_up_valid_ = false;
    } else if (t > external_up_ns_) {
      // Carried forward from where it stands (its own time or the last IMU
      // sample it was carried to): a world-fixed vector seen from a body
      // turning at ω changes as v' = −ω × v.
      const int64_t from = std::max(external_up_ns_, last_imu_ns_);
      const double w = gyro.norm(), dt = static_cast<double>(t - from) * 1e-9;
      if (t > from && w * dt > 1e-12) external_up_ = (Eigen::AngleAxisd(-w * dt, gyro / w) * external_up_).normalized();
    }
  }
  if (!track_.empty() && gravity_.initialized()) {
    const double dt = static_cast<double>(t - last_imu_ns_) * 1e-9;
    // Heading is clockwise from north while rotation about up is
    // counter-clockwise positive: heading change = −(ω·up)·dt.
    yaw_deg_ += -gyro.dot(up()) * dt * kRadToDeg;
    rot_deg_ += gyro.norm() * dt * kRadToDeg;
  }
  last_imu_ns_ = t;
  track_.push_back({t, yaw_deg_, rot_deg_});
  flush_pending();
  // Keep the track from the newest point at or before the oldest heading that
  // may still need it: the first pending one, or else the last one processed;
  // but never more than a window and a gap behind the newest IMU sample. Without
  // that bound, a bud whose headings stop while its IMU streams (the heading
  // stage refusing its magnetometer, say) grows the track without end.
  const int64_t needed = !pending_.empty() ? pending_.front().t
                         : !series_.empty() ? series_.back().t
                                            : t;
  const int64_t horizon = std::max(needed, t - track_keep_ns());
  while (track_.size() > 2 && track_[1].t <= horizon) track_.pop_front();
}

int64_t YawConsistency::track_keep_ns() const {
  return seconds_to_ns(std::max(o_.window_s, o_.jump_window_s) + o_.edge_s + o_.max_gap_s + 0.5);
}

void YawConsistency::add_heading(int64_t t, double heading_deg, double magnitude_ut) {
  if (pending_.size() >= o_.max_pending) {
    // The IMU stopped covering the headings: the oldest can never be judged.
    pending_.pop_front();
    restart_series();
  }
  pending_.push_back({t, heading_deg, magnitude_ut});
  flush_pending();
}

void YawConsistency::reset_series() {
  series_.clear();
}

void YawConsistency::restart_series() {
  if (!series_.empty()) ++gap_restarts_;
  series_.clear();
}

void YawConsistency::flush_pending() {
  while (!pending_.empty() && !track_.empty() && pending_.front().t <= last_imu_ns_) {
    process(pending_.front());
    pending_.pop_front();
  }
}

void YawConsistency::process(const Pending& p) {
  const int64_t max_gap = seconds_to_ns(o_.max_gap_s);
  auto b = std::lower_bound(track_.begin(), track_.end(), p.t,
                            [](const TrackPoint& tp, int64_t t) { return tp.t < t; });
  if (b == track_.end() || (b->t != p.t && b == track_.begin())) {
    restart_series();
    return;
  }
  double yaw = b->yaw;
  double rot = b->rot;
  if (b->t != p.t) {
    const auto a = b - 1;
    if (b->t - a->t > max_gap) {
      restart_series();
      return;
    }
    const double f = static_cast<double>(p.t - a->t) / static_cast<double>(b->t - a->t);
    yaw = a->yaw + f * (b->yaw - a->yaw);
    rot = a->rot + f * (b->rot - a->rot);
  }
  if (!series_.empty() && p.t - series_.back().t > max_gap) restart_series();

  const bool first = series_.empty();
  // Unwrap: at tens of Hz the head cannot turn 180° between two samples.
  const double mag = first ? p.heading : series_.back().mag + domain::angle_diff_deg(p.heading, series_.back().mag);
  series_.push_back({p.t, mag, yaw, rot, p.magnitude, up()});
  if (first) {
    next_long_end_ = p.t + seconds_to_ns(o_.window_s);
    next_short_end_ = p.t + seconds_to_ns(o_.jump_window_s);
  }
  const double longest = std::max(o_.window_s, o_.jump_window_s);
  const int64_t keep_from = p.t - seconds_to_ns(longest + o_.edge_s + 0.5);
  while (!series_.empty() && series_.front().t < keep_from) series_.pop_front();
  evaluate();
}

void YawConsistency::evaluate() {
  const int64_t last = series_.back().t;
  const int64_t hop = std::max<int64_t>(seconds_to_ns(o_.hop_s), 1);
  const bool use_short = o_.jump_window_s > 0;
  for (;;) {
    const bool long_due = next_long_end_ <= last;
    const bool short_due = use_short && next_short_end_ <= last;
    if (!long_due && !short_due) break;
    YawWindow w;
    if (long_due && (!short_due || next_long_end_ <= next_short_end_)) {
      if (window(next_long_end_, o_.window_s, false, &w)) {
        out_.push_back(w);
        learn_bias(w);
      }
      next_long_end_ += hop;
    } else {
      if (window(next_short_end_, o_.jump_window_s, true, &w)) out_.push_back(w);
      next_short_end_ += hop;
    }
  }
}

int YawConsistency::block_count(double length_s, bool is_short) const {
  const double edge_s = is_short ? o_.jump_edge_s : o_.edge_s;
  return std::clamp(static_cast<int>(std::lround(length_s / edge_s)), 2, 64);
}

namespace {

// One block of a window: sums of what fell into it.
struct Block {
  uint32_t n = 0, nm = 0;
  double mag = 0, yaw = 0, magnitude = 0;
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
};
struct Blocks {
  Block b[64];
  double rot_first = 0, rot_last = 0;  // the integrated rotation at the first and last point
};

// The series' points in [start, end] summed into `blocks` equal blocks.
template <typename Series>
void sum_blocks(const Series& series, int64_t start, int64_t end, int blocks, Blocks& out) {
  const double block_ns = static_cast<double>(end - start) / blocks;
  bool have_first = false;
  auto it = std::lower_bound(series.begin(), series.end(), start,
                             [](const auto& p, int64_t t) { return p.t < t; });
  for (; it != series.end() && it->t <= end; ++it) {
    const int k = std::min(blocks - 1, static_cast<int>(static_cast<double>(it->t - start) / block_ns));
    if (!have_first) {
      out.rot_first = it->rot;
      have_first = true;
    }
    out.rot_last = it->rot;
    Block& x = out.b[k];
    ++x.n;
    x.mag += it->mag;
    x.yaw += it->yaw;
    x.up += it->up;
    if (it->magnitude >= 0) {
      ++x.nm;
      x.magnitude += it->magnitude;
    }
  }
}

// The largest angle between the first block's up direction and a later one's.
double max_tilt_deg(const Blocks& x, int blocks) {
  double tilt = 0;
  const Eigen::Vector3d s_up = x.b[0].up.normalized();
  for (int k = 1; k < blocks; ++k) {
    if (x.b[k].n == 0) continue;
    const double c = std::clamp(s_up.dot(x.b[k].up.normalized()), -1.0, 1.0);
    tilt = std::max(tilt, std::acos(c) * kRadToDeg);
  }
  return tilt;
}

}  // namespace

bool YawConsistency::window(int64_t end, double length_s, bool is_short, YawWindow* out) const {
  const int64_t start = end - seconds_to_ns(length_s);
  const int blocks = block_count(length_s, is_short);
  Blocks x;
  sum_blocks(series_, start, end, blocks, x);
  const Block& s = x.b[0];
  const Block& e = x.b[blocks - 1];
  if (s.n < o_.min_edge_samples || e.n < o_.min_edge_samples) return false;
  // The bias correction of a block grows with its distance from the first.
  const double bias_per_block = bias_dps_ * length_s / blocks;
  const double s_mag = s.mag / s.n, s_yaw = s.yaw / s.n;
  out->end_ns = end;
  out->short_window = is_short;
  out->length_s = length_s;
  out->mag_change_deg = e.mag / e.n - s_mag;
  out->gyro_change_deg = e.yaw / e.n - s_yaw + bias_per_block * (blocks - 1);
  out->discrepancy_deg = out->mag_change_deg - out->gyro_change_deg;
  out->max_discrepancy_deg = out->discrepancy_deg;
  out->max_rotation_deg = std::abs(out->gyro_change_deg);
  out->max_tilt_deg = max_tilt_deg(x, blocks);
  for (int k = 1; k < blocks - 1; ++k) {  // the interior blocks: the largest disagreement and rotation
    const Block& m = x.b[k];
    if (m.n < o_.min_edge_samples) continue;
    const double rot = m.yaw / m.n - s_yaw + bias_per_block * k;
    const double disc = (m.mag / m.n - s_mag) - rot;
    if (std::abs(disc) > std::abs(out->max_discrepancy_deg)) out->max_discrepancy_deg = disc;
    out->max_rotation_deg = std::max(out->max_rotation_deg, std::abs(rot));
  }
  out->total_rotation_deg = x.rot_last - x.rot_first;
  out->yaw_deg = e.yaw / e.n;
  out->has_magnitude = s.nm >= o_.min_edge_samples && e.nm >= o_.min_edge_samples;
  out->magnitude_change_ut = out->has_magnitude ? e.magnitude / e.nm - s.magnitude / s.nm : 0.0;
  return true;
}

void YawConsistency::learn_bias(const YawWindow& w) {
  if (o_.bias_time_constant_s <= 0 || w.total_rotation_deg > o_.bias_max_rotation_deg) return;
  // w is already corrected by the current estimate: its slope is the innovation.
  const int blocks = block_count(w.length_s, false);
  const double span_s = w.length_s * (blocks - 1) / blocks;  // first to last block centre
  const double innovation =
      std::clamp(w.discrepancy_deg / span_s, -o_.bias_innovation_dps, o_.bias_innovation_dps);
  const double alpha = std::min(1.0, o_.hop_s / o_.bias_time_constant_s);
  bias_dps_ = std::clamp(bias_dps_ + alpha * innovation, -o_.max_bias_dps, o_.max_bias_dps);
}

std::vector<YawWindow> YawConsistency::take_windows() {
  std::vector<YawWindow> w;
  w.swap(out_);
  return w;
}

}  // namespace earmag::domain
