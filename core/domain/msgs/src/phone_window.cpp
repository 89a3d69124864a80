#include "earmag/domain/phone_window.h"

#include <algorithm>
#include <cmath>

namespace earmag::domain {
namespace {


bool finite(float v) { return std::isfinite(v); }

}  // namespace

const char* validate_state(const msg::PhoneState& s, const Limits& limits, int64_t now_ns) {
  if (!is_valid_user_id(s.user_id().to_string())) return "bad_user_id";
  if (!finite(s.heading_deg()) || !finite(s.heading_accuracy_deg()) || !finite(s.field_x_ut()) ||
      !finite(s.field_y_ut()) || !finite(s.field_z_ut()) || !finite(s.gravity_x_mps2()) ||
      !finite(s.gravity_y_mps2()) || !finite(s.gravity_z_mps2()))
    return "phone_state_not_finite";
  const double g = std::sqrt(double(s.gravity_x_mps2()) * s.gravity_x_mps2() +
                             double(s.gravity_y_mps2()) * s.gravity_y_mps2() +
                             double(s.gravity_z_mps2()) * s.gravity_z_mps2());
  if (s.heading_deg() < 0.0f || s.heading_deg() >= 360.0f ||
      s.heading_accuracy_deg() > limits.max_accuracy_deg ||
      std::abs(s.field_x_ut()) > limits.max_field_ut || std::abs(s.field_y_ut()) > limits.max_field_ut ||
      std::abs(s.field_z_ut()) > limits.max_field_ut || g > limits.max_gravity_mps2)
    return "phone_state_out_of_range";
  if (!plausible_time(s.sample_time_ns(), now_ns, limits.max_clock_skew_s)) return "phone_state_time_implausible";
  return nullptr;
}

const char* validate_event(const msg::PhoneEvent& e, const Limits& limits, int64_t now_ns) {
  if (!is_valid_user_id(e.user_id().to_string())) return "bad_user_id";
  if (static_cast<uint32_t>(e.kind()) > static_cast<uint32_t>(msg::PHONE_SCREEN_OFF)) return "phone_event_unknown_kind";
  if (!plausible_time(e.sample_time_ns(), now_ns, limits.max_clock_skew_s)) return "phone_event_time_implausible";
  return nullptr;
}

const char* EventLog::offer(const msg::PhoneEvent& e) {
  for (const Seen& s : seen_)
    if (s.id == e.event_id() && s.time_ns == e.sample_time_ns()) return "phone_event_duplicate";
  if (e.sample_time_ns() < last_ns_) return "phone_event_time_backwards";
  last_ns_ = e.sample_time_ns();
  seen_.push_back({e.event_id(), e.sample_time_ns()});
  while (seen_.size() > remember_) seen_.pop_front();
  return nullptr;
}

void EventLog::reset() {
  seen_.clear();
  last_ns_ = INT64_MIN;
}

Sample to_sample(const msg::PhoneState& s) {
  Sample r;
  r.time_ns = s.sample_time_ns();
  r.heading_deg = s.heading_deg();
  // Any negative accuracy means "not reported"; keep one sentinel.
  r.accuracy_deg = s.heading_accuracy_deg() < 0.0f ? -1.0 : s.heading_accuracy_deg();
  r.field_ut = std::sqrt(double(s.field_x_ut()) * s.field_x_ut() + double(s.field_y_ut()) * s.field_y_ut() +
                         double(s.field_z_ut()) * s.field_z_ut());
  r.gravity_x_mps2 = s.gravity_x_mps2();
  r.gravity_y_mps2 = s.gravity_y_mps2();
  r.gravity_z_mps2 = s.gravity_z_mps2();
  r.screen_on = s.screen_on();
  r.locked = s.locked();
  return r;
}

History::Offer History::offer(const Sample& s) {
  Offer result = Offer::kAccepted;
  if (s.time_ns <= last_ns_) {
    // One stray sample is noise to drop; a long run is the phone's clock
    // having jumped back (a reboot, a replay looping), after which refusing
    // everything would silence the user for good.
    if (++backwards_run_ < o_.time_reset_after) return Offer::kBackwards;
    samples_.clear();
    result = Offer::kReset;
  }
  backwards_run_ = 0;
  last_ns_ = s.time_ns;
  samples_.push_back(s);
  const auto keep_ns = static_cast<int64_t>(o_.keep_s * 1e9);
  while (!samples_.empty() && (samples_.size() > o_.max_samples || samples_.front().time_ns < s.time_ns - keep_ns))
    samples_.pop_front();
  return result;
}

CircularMean circular_mean(const double* headings_deg, size_t n) {
  CircularMean r;
  if (n == 0) return r;
  double s = 0, c = 0;
  for (size_t i = 0; i < n; ++i) {
    s += std::sin(headings_deg[i] * kDegToRad);
    c += std::cos(headings_deg[i] * kDegToRad);
  }
  s /= static_cast<double>(n);
  c /= static_cast<double>(n);
  const double resultant = std::sqrt(s * s + c * c);
  r.mean_deg = resultant > 0 ? wrap_360(std::atan2(s, c) * kRadToDeg) : 0.0;
  // Headings spread evenly round the circle have no mean direction; the
  // standard deviation then grows without bound, so cap it at half a turn.
  r.std_deg = resultant > 1e-12 ? std::min(std::sqrt(std::max(0.0, -2.0 * std::log(std::min(resultant, 1.0)))) *
                                               kRadToDeg,
                                           180.0)
                                : 180.0;
  return r;
}

WindowStats window_stats(const std::deque<Sample>& samples, int64_t start_ns, int64_t end_ns) {
  WindowStats w;
  auto first = std::lower_bound(samples.begin(), samples.end(), start_ns,
                                [](const Sample& s, int64_t t) { return s.time_ns < t; });
  auto last = std::upper_bound(first, samples.end(), end_ns,
                               [](int64_t t, const Sample& s) { return t < s.time_ns; });
  if (first == last) return w;
  std::vector<double> headings;
  headings.reserve(static_cast<size_t>(last - first));
  double accuracy_sum = 0;
  uint32_t accuracy_count = 0;
  int64_t prev = first->time_ns;
  for (auto it = first; it != last; ++it) {
    headings.push_back(it->heading_deg);
    if (it->accuracy_deg >= 0) {
      accuracy_sum += it->accuracy_deg;
      ++accuracy_count;
    }
    w.field_ut += it->field_ut;
    w.gravity_x_mps2 += it->gravity_x_mps2;
    w.gravity_y_mps2 += it->gravity_y_mps2;
    w.gravity_z_mps2 += it->gravity_z_mps2;
    w.max_gap_s = std::max(w.max_gap_s, static_cast<double>(it->time_ns - prev) * 1e-9);
    prev = it->time_ns;
  }
  const double n = static_cast<double>(headings.size());
  w.count = static_cast<uint32_t>(headings.size());
  const CircularMean cm = circular_mean(headings.data(), headings.size());
  w.heading_deg = cm.mean_deg;
  w.heading_spread_deg = cm.std_deg;
  double lo = 0, hi = 0;
  for (const double h : headings) {
    const double d = angle_diff_deg(h, cm.mean_deg);
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  w.heading_span_deg = hi - lo;
  w.accuracy_deg = accuracy_count > 0 ? accuracy_sum / accuracy_count : -1.0;
  w.field_ut /= n;
  w.gravity_x_mps2 /= n;
  w.gravity_y_mps2 /= n;
  w.gravity_z_mps2 /= n;
  w.first_ns = first->time_ns;
  w.last_ns = (last - 1)->time_ns;
  return w;
}

void fill_candidate(const WindowStats& w, int64_t start_ns, int64_t end_ns, msg::AlignmentCandidate& c) {
  c.window_start_ns(start_ns);
  c.window_end_ns(end_ns);
  c.sample_time_ns(start_ns + (end_ns - start_ns) / 2);
  c.phone_heading_deg(static_cast<float>(wrap_360(w.heading_deg)));
  c.phone_heading_spread_deg(static_cast<float>(w.heading_spread_deg));
  c.phone_heading_accuracy_deg(static_cast<float>(w.accuracy_deg));
  c.phone_field_magnitude_ut(static_cast<float>(w.field_ut));
  c.phone_gravity_x_mps2(static_cast<float>(w.gravity_x_mps2));
  c.phone_gravity_y_mps2(static_cast<float>(w.gravity_y_mps2));
  c.phone_gravity_z_mps2(static_cast<float>(w.gravity_z_mps2));
  c.phone_sample_count(w.count);
}

uint64_t next_candidate_id(uint64_t last_id, int64_t centre_ns) {
  const uint64_t by_time = centre_ns > 0 ? static_cast<uint64_t>(centre_ns) : 1;
  return std::max(last_id + 1, by_time);
}

PhoneTrack::Taken PhoneTrack::take_state(const msg::PhoneState& s, const Reject& reject) {
  switch (history.offer(to_sample(s))) {
    case History::Offer::kBackwards:
      reject("phone_state_time_backwards");
      return Taken::kRefused;
    case History::Offer::kReset:
      reject("phone_state_time_reset");
      events.reset();
      return Taken::kClockReset;
    case History::Offer::kAccepted:
      break;
  }
  return Taken::kAccepted;
}

bool PhoneTrack::take_event(const msg::PhoneEvent& e, const Reject& reject) {
  if (const char* reason = events.offer(e)) {
    reject(reason);
    return false;
  }
  return true;
}

}  // namespace earmag::domain
