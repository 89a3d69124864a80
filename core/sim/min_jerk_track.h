// A scalar that moves from value to value along minimum-jerk profiles.
//
// Why minimum jerk: voluntary head and body rotations follow it closely
// (Flash & Hogan's model of smooth point-to-point movement), and it is
// smooth to the second derivative, so the gyro signal (the rate) is
// continuous and a move has a clear peak rate (1.875 x the mean rate).
// How: a sorted list of non-overlapping moves; value and rate at any time are
// closed-form, so every sensor can evaluate the track at its own sample
// times in any order.
#pragma once

#include <algorithm>
#include <vector>

namespace earmag::sim {

class MinJerkTrack {
 public:
  struct Move {
    double start_s;
    double duration_s;
    double from;
    double to;
  };
  struct Sample {
    double value;
    double rate_per_s;
  };

  explicit MinJerkTrack(double initial = 0.0) : initial_(initial) {}

  // Appends a move from the current end value to `to`. Moves must be added in
  // time order and must not overlap (start_s >= end of the previous move).
  void add(double start_s, double duration_s, double to) {
    moves_.push_back(Move{start_s, duration_s, end_value(), to});
  }
  double end_value() const { return moves_.empty() ? initial_ : moves_.back().to; }
  const std::vector<Move>& moves() const { return moves_; }

  Sample at(double t_s) const {
    auto it = std::upper_bound(moves_.begin(), moves_.end(), t_s,
                               [](double t, const Move& m) { return t < m.start_s; });
    if (it == moves_.begin()) return {initial_, 0.0};
    const Move& m = *(it - 1);
    const double tau = (t_s - m.start_s) / m.duration_s;
    if (tau >= 1.0) return {m.to, 0.0};
    // s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, s'(tau) = 30 tau^2 (1 - tau)^2.
    const double tau2 = tau * tau;
    const double s = tau2 * tau * (10.0 - 15.0 * tau + 6.0 * tau2);
    const double ds = 30.0 * tau2 * (1.0 - tau) * (1.0 - tau);
    const double span = m.to - m.from;
    return {m.from + span * s, span * ds / m.duration_s};
  }

 private:
  double initial_;
  std::vector<Move> moves_;
};

// The minimum-jerk ramp 0 -> 1 and its derivative, for envelopes.
inline void min_jerk_ramp(double tau, double* value, double* slope_per_tau) {
  if (tau <= 0.0 || tau >= 1.0) {
    *value = tau <= 0.0 ? 0.0 : 1.0;
    *slope_per_tau = 0.0;
    return;
  }
  const double tau2 = tau * tau;
  *value = tau2 * tau * (10.0 - 15.0 * tau + 6.0 * tau2);
  *slope_per_tau = 30.0 * tau2 * (1.0 - tau) * (1.0 - tau);
}

}  // namespace earmag::sim
