#include "sim/head_motion.h"

#include "sim/frames.h"

#include <algorithm>
#include <cmath>

namespace earmag::sim {
namespace {

// chosen: walking starts and stops over a 1 s minimum-jerk ramp (a couple of
// steps), so the accelerometer does not jump.
constexpr double kWalkRampS = 1.0;
// chosen: the wander's three sines lie in 0.03-0.3 Hz (slow postural sway)
// with weights 1/2, 1/3, 1/6 of the amplitude, so their sum never exceeds it.
constexpr double kWanderMinHz = 0.03;
constexpr double kWanderMaxHz = 0.3;
constexpr std::array<double, 3> kWanderWeights{1.0 / 2.0, 1.0 / 3.0, 1.0 / 6.0};

double draw(Rng& rng, const Range& r) { return rng.uniform(r.min, r.max); }

// The next event of a Poisson process of `rate_per_min` after now_s.
double next_poisson(Rng& rng, double now_s, double rate_per_min) {
  return now_s + rng.exponential(60.0 / rate_per_min);
}

}  // namespace

bool overlaps_any(double begin_s, double end_s, const std::vector<TimeWindow>& windows) {
  for (const TimeWindow& w : windows)
    if (begin_s <= w.end_s && end_s >= w.begin_s) return true;
  return false;
}

HeadMotion::HeadMotion(const HeadParams& params, double duration_s, const MotionConstraints& constraints,
                       Rng rng)
    : p_(params) {
  // Every track draws from the one stream in a fixed order, so the motion is
  // a function of (parameters, duration, constraints, stream) only.
  initial_heading_deg_ = draw(rng, p_.initial_heading_deg);
  yaw_wander_ = draw_sines(p_.wander.yaw_deg, rng);
  pitch_wander_ = draw_sines(p_.wander.pitch_deg, rng);
  roll_wander_ = draw_sines(p_.wander.roll_deg, rng);
  build_walk(duration_s, rng);
  build_yaw(duration_s, constraints, rng);
  build_corners(duration_s, constraints, rng);
  build_dips(duration_s, constraints, rng);
}

HeadMotion::Sines HeadMotion::draw_sines(double amplitude_deg, Rng& rng) const {
  Sines s;
  for (size_t i = 0; i < 3; ++i) {
    s.amplitude_deg[i] = amplitude_deg * kWanderWeights[i];
    s.omega_radps[i] = 2.0 * M_PI * rng.uniform(kWanderMinHz, kWanderMaxHz);
    s.phase_rad[i] = rng.uniform(0.0, 2.0 * M_PI);
  }
  return s;
}

void HeadMotion::Sines::at(double t_s, double* value_deg, double* rate_degps) const {
  double v = 0.0, r = 0.0;
  for (size_t i = 0; i < 3; ++i) {
    const double arg = omega_radps[i] * t_s + phase_rad[i];
    v += amplitude_deg[i] * std::sin(arg);
    r += amplitude_deg[i] * omega_radps[i] * std::cos(arg);
  }
  *value_deg = v;
  *rate_degps = r;
}

void HeadMotion::build_walk(double duration_s, Rng& rng) {
  const WalkParams& w = p_.walk;
  if (w.walk_s.max <= 0.0) return;
  bool walking = w.start_walking;
  double t = 0.0;
  while (t < duration_s) {
    const double length = std::max(walking ? draw(rng, w.walk_s) : draw(rng, w.stand_s), 2.0 * kWalkRampS);
    const double step_hz = std::max(0.5, w.step_hz + rng.normal(w.step_hz_sigma));
    const double phase = rng.uniform(0.0, 2.0 * M_PI);
    if (walking) walk_.push_back(WalkSegment{t, t + length, step_hz, phase});
    t += length;
    walking = !walking;
  }
}

void HeadMotion::build_yaw(double duration_s, const MotionConstraints& c, Rng& rng) {
  // 1. Random moves, each with all of its draws taken now (kept or not).
  struct Candidate {
    double start_s, duration_s, amplitude_deg, sign, centre_draw;
    bool large;
    bool forced;
  };
  std::vector<Candidate> moves;
  const double rate = p_.small_yaw.rate_per_min + p_.large_yaw.rate_per_min;
  if (rate > 0.0) {
    double t = next_poisson(rng, 0.0, rate);
    while (t < duration_s) {
      const bool large = rng.uniform() * rate < p_.large_yaw.rate_per_min;
      const YawMoves& kind = large ? p_.large_yaw : p_.small_yaw;
      Candidate m{t, draw(rng, kind.duration_s), draw(rng, kind.amplitude_deg), rng.sign(), rng.uniform(),
                  large, false};
      moves.push_back(m);
      t = std::max(next_poisson(rng, t, rate), t + m.duration_s + p_.min_hold_s);
    }
  }
  // 2. Keep those clear of the quiet windows and of the forced turns.
  std::vector<TimeWindow> blocked = c.quiet;
  for (const ForcedTurn& f : c.turns)
    blocked.push_back({f.start_s - p_.min_hold_s, f.start_s + f.duration_s + p_.min_hold_s});
  std::vector<Candidate> kept;
  for (const Candidate& m : moves)
    if (!overlaps_any(m.start_s, m.start_s + m.duration_s, blocked)) kept.push_back(m);
  for (const ForcedTurn& f : c.turns)
    kept.push_back(Candidate{f.start_s, f.duration_s, std::abs(f.delta_deg), f.delta_deg < 0 ? -1.0 : 1.0, 1.0,
                             false, true});
  std::stable_sort(kept.begin(), kept.end(),
                   [](const Candidate& a, const Candidate& b) { return a.start_s < b.start_s; });
  // 3. Targets, in order: small moves and forced turns are relative (turned
  // back if they would pass the limit), large moves go to a side or back to
  // straight ahead.
  const double limit = p_.max_yaw_deg;
  double last_end = -1e300;
  for (const Candidate& m : kept) {
    if (m.start_s < last_end) continue;  // a forced turn took this slot
    const double now = head_yaw_.end_value();
    double target;
    if (m.large && !m.forced) {
      target = m.centre_draw < p_.centre_share ? 0.0 : m.sign * std::min(m.amplitude_deg, limit);
    } else {
      target = now + m.sign * m.amplitude_deg;
      if (std::abs(target) > limit) target = now - m.sign * m.amplitude_deg;
      if (!m.forced) target = std::clamp(target, -limit, limit);
    }
    head_yaw_.add(m.start_s, m.duration_s, target);
    last_end = m.start_s + m.duration_s;
  }
}

void HeadMotion::build_corners(double duration_s, const MotionConstraints& c, Rng& rng) {
  const CornerParams& k = p_.corners;
  if (k.rate_per_min <= 0.0) return;
  const bool need_walking = p_.walk.walk_s.max > 0.0;
  double t = next_poisson(rng, 0.0, k.rate_per_min);
  double last_end = -1e300;
  while (t < duration_s) {
    const double length = draw(rng, k.duration_s);
    const double sign = rng.sign();
    const WalkSegment* seg = segment_at(t);
    // A corner is turned while walking (when the scenario walks at all).
    const bool walking_ok = !need_walking || (seg != nullptr && t + length <= seg->end_s);
    if (t >= last_end && walking_ok && !overlaps_any(t, t + length, c.quiet)) {
      body_yaw_.add(t, length, body_yaw_.end_value() + sign * k.angle_deg);
      last_end = t + length;
    }
    t = std::max(next_poisson(rng, t, k.rate_per_min), t + length);
  }
}

void HeadMotion::build_dips(double duration_s, const MotionConstraints& c, Rng& rng) {
  const DipParams& d = p_.dips;
  if (d.rate_per_min <= 0.0) return;
  double t = next_poisson(rng, 0.0, d.rate_per_min);
  while (t < duration_s) {
    const double depth = draw(rng, d.depth_deg);
    const double down = draw(rng, d.move_s);
    const double hold = draw(rng, d.hold_s);
    const double up = draw(rng, d.move_s);
    const double end = t + down + hold + up;
    if (!overlaps_any(t, end, c.quiet)) {
      dip_.add(t, down, -depth);
      dip_.add(t + down + hold, up, 0.0);
    }
    t = std::max(next_poisson(rng, t, d.rate_per_min), end + p_.min_hold_s);
  }
}

const HeadMotion::WalkSegment* HeadMotion::segment_at(double t_s) const {
  auto it = std::upper_bound(walk_.begin(), walk_.end(), t_s,
                             [](double t, const WalkSegment& s) { return t < s.begin_s; });
  if (it == walk_.begin()) return nullptr;
  const WalkSegment& s = *(it - 1);
  return t_s < s.end_s ? &s : nullptr;
}

bool HeadMotion::walking(double t_s) const { return segment_at(t_s) != nullptr; }

HeadMotion::Gait HeadMotion::gait(double t_s) const {
  Gait g;
  const WalkSegment* s = segment_at(t_s);
  if (s == nullptr) return g;
  const WalkParams& w = p_.walk;
  // Envelope: up over the first second, down over the last.
  double up, up_slope, down, down_slope;
  min_jerk_ramp((t_s - s->begin_s) / kWalkRampS, &up, &up_slope);
  min_jerk_ramp((s->end_s - t_s) / kWalkRampS, &down, &down_slope);
  const double env = up * down;
  const double env_rate = (up_slope * down - up * down_slope) / kWalkRampS;
  const double step = 2.0 * M_PI * s->step_hz;  // rad/s
  const double arg = step * (t_s - s->begin_s) + s->phase_rad;
  const double stride = 0.5 * arg;  // left-right sway repeats every two steps
  g.envelope = env;
  g.pitch_deg = env * w.bob_pitch_deg * std::sin(arg);
  g.pitch_rate_degps = w.bob_pitch_deg * (env_rate * std::sin(arg) + env * step * std::cos(arg));
  g.roll_deg = env * w.sway_roll_deg * std::sin(stride);
  g.roll_rate_degps = w.sway_roll_deg * (env_rate * std::sin(stride) + env * 0.5 * step * std::cos(stride));
  g.vertical_mps2 = env * w.vertical_accel_mps2 * std::sin(arg);
  g.forward_mps2 = env * w.forward_accel_mps2 * std::cos(arg);  // surge leads the bob by a quarter step
  g.lateral_mps2 = env * w.lateral_accel_mps2 * std::sin(stride);
  return g;
}

double HeadMotion::body_heading_deg(double t_s) const {
  return wrap360(initial_heading_deg_ + body_yaw_.at(t_s).value);
}

double HeadMotion::heading_deg(double t_s) const {
  double wy, wy_rate;
  yaw_wander_.at(t_s, &wy, &wy_rate);
  return wrap360(initial_heading_deg_ + body_yaw_.at(t_s).value + head_yaw_.at(t_s).value + wy);
}

HeadPose HeadMotion::pose(double t_s) const {
  const MinJerkTrack::Sample body = body_yaw_.at(t_s);
  const MinJerkTrack::Sample head = head_yaw_.at(t_s);
  const MinJerkTrack::Sample dip = dip_.at(t_s);
  double wy, wy_rate, wp, wp_rate, wr, wr_rate;
  yaw_wander_.at(t_s, &wy, &wy_rate);
  pitch_wander_.at(t_s, &wp, &wp_rate);
  roll_wander_.at(t_s, &wr, &wr_rate);
  const Gait g = gait(t_s);

  const double yaw = initial_heading_deg_ + body.value + head.value + wy;
  const double yaw_rate = body.rate_per_s + head.rate_per_s + wy_rate;
  const double pitch = dip.value + wp + g.pitch_deg;
  const double pitch_rate = dip.rate_per_s + wp_rate + g.pitch_rate_degps;
  const double roll = wr + g.roll_deg;
  const double roll_rate = wr_rate + g.roll_rate_degps;

  HeadPose p;
  p.head_to_world = rotation_hpr(yaw, pitch, roll);
  // Body rate of R = Rz(a) Ry(b) Rx(c), a = -yaw, b = -pitch, c = roll: from
  // R^T dR/dt = [w]x, w = (c' - sin b a', cos c b' + sin c cos b a', -sin c b' + cos c cos b a').
  const double b = -pitch * kDegToRad, c = roll * kDegToRad;
  const double da = -yaw_rate * kDegToRad, db = -pitch_rate * kDegToRad, dc = roll_rate * kDegToRad;
  const double cb = std::cos(b), sb = std::sin(b), cc = std::cos(c), sc = std::sin(c);
  p.rate_body_radps = Eigen::Vector3d(dc - sb * da, cc * db + sc * cb * da, -sc * db + cc * cb * da);

  const double walk_dir = (initial_heading_deg_ + body.value) * kDegToRad;
  const Eigen::Vector3d forward(std::cos(walk_dir), -std::sin(walk_dir), 0.0);  // north-west-up
  const Eigen::Vector3d left(std::sin(walk_dir), std::cos(walk_dir), 0.0);
  p.accel_world_mps2 = g.forward_mps2 * forward + g.lateral_mps2 * left + Eigen::Vector3d(0, 0, g.vertical_mps2);
  p.heading_deg = wrap360(yaw);
  p.pitch_deg = pitch;
  p.roll_deg = roll;
  return p;
}

}  // namespace earmag::sim
