#include "sim/unlock_plan.h"

#include <algorithm>
#include <cmath>

namespace earmag::sim {
namespace {

std::vector<double> unlock_times(const UnlockParams& u, double duration_s, Rng& rng) {
  std::vector<double> times;
  // The last unlock leaves room for its quiet window inside the run, and a
  // second of data after it.
  const double last = duration_s - u.quiet_after_s - 1.0;
  if (!u.times_s.empty()) {
    for (double t : u.times_s)
      if (t <= last) times.push_back(t);
    std::sort(times.begin(), times.end());
    return times;
  }
  if (u.rate_per_min <= 0.0) return times;
  // Poisson with a dead time: spacing = min_spacing + Exp(mean - min_spacing),
  // so the mean spacing is 60 / rate whenever that exceeds min_spacing.
  const double extra_mean = std::max(60.0 / u.rate_per_min - u.min_spacing_s, 0.0);
  for (double t = u.first_s; t <= last; t += u.min_spacing_s + rng.exponential(extra_mean)) times.push_back(t);
  return times;
}

}  // namespace

std::vector<PlannedUnlock> plan_unlocks(const UnlockParams& u, const PhoneParams& phone, double duration_s,
                                        Rng rng) {
  const std::vector<double> times = unlock_times(u, duration_s, rng);
  const size_t n = times.size();
  std::vector<PlannedUnlock> plan(n);

  // Exact counts of each bad kind, in a random order (Fisher-Yates).
  std::vector<size_t> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = i;
  for (size_t i = n; i > 1; --i) std::swap(order[i - 1], order[rng.index(i)]);
  const auto count = [n](double share) { return static_cast<size_t>(std::lround(share * static_cast<double>(n))); };
  const size_t n_land = std::min(count(u.landscape_share), n);
  const size_t n_anom = std::min(count(u.anomaly_share), n - n_land);
  const size_t n_turn = std::min(count(u.head_turn_share), n - n_land - n_anom);
  for (size_t k = 0; k < n; ++k) {
    UnlockKind kind = UnlockKind::kNormal;
    if (k < n_land)
      kind = UnlockKind::kLandscape;
    else if (k < n_land + n_anom)
      kind = UnlockKind::kAnomaly;
    else if (k < n_land + n_anom + n_turn)
      kind = UnlockKind::kHeadTurn;
    plan[order[k]].kind = kind;
  }
  if (n > 0 && u.first_kind != FirstUnlock::kAsDrawn)
    plan[0].kind = u.first_kind == FirstUnlock::kLandscape ? UnlockKind::kLandscape
                   : u.first_kind == FirstUnlock::kAnomaly ? UnlockKind::kAnomaly
                                                           : UnlockKind::kHeadTurn;

  for (size_t i = 0; i < n; ++i) {
    PlannedUnlock& p = plan[i];
    // Every unlock takes the same draws whatever its kind, so changing the
    // shares does not change the other unlocks.
    p.time_s = times[i];
    p.screen_on_s = std::max(0.0, p.time_s - phone.screen_lead_s);
    p.end_s = p.time_s + rng.uniform(phone.interaction_s.min, phone.interaction_s.max);
    p.alignment_error_deg = rng.normal(phone.alignment_sigma_deg);
    p.tilt_deg = rng.uniform(phone.tilt_deg.min, phone.tilt_deg.max);
    const double side = rng.sign();
    const double anomaly = rng.uniform(u.anomaly_heading_deg.min, u.anomaly_heading_deg.max);
    const double turn = rng.uniform(u.head_turn_deg.min, u.head_turn_deg.max);
    if (p.kind == UnlockKind::kLandscape) p.landscape_sign = side;
    if (p.kind == UnlockKind::kAnomaly) p.anomaly_turn_deg = side * anomaly;
    if (p.kind == UnlockKind::kHeadTurn) {
      // Centred on the unlock: the yaw rate peaks at it and is high within
      // +-head_turn_duration_s / 2.
      p.turn_start_s = p.time_s - 0.5 * u.head_turn_duration_s;
      p.turn_delta_deg = side * turn;
    }
  }
  return plan;
}

MotionConstraints motion_constraints(const std::vector<PlannedUnlock>& plan, const UnlockParams& u) {
  MotionConstraints c;
  for (const PlannedUnlock& p : plan) {
    c.quiet.push_back({p.time_s - u.quiet_before_s, p.time_s + u.quiet_after_s});
    if (p.kind == UnlockKind::kHeadTurn) c.turns.push_back({p.turn_start_s, u.head_turn_duration_s, p.turn_delta_deg});
  }
  return c;
}

}  // namespace earmag::sim
