// What both event detectors know about a phone: its validated state history and
// the statistics of a time window of it.
//
// Why shared: `unlock_events` and `glance_events` are alternative detectors of
// the same moment (the user facing the phone) and publish the same
// AlignmentCandidate. If each validated phone states and averaged headings its
// own way, swapping one for the other by configuration would also change which
// inputs are rejected (and under which counter names) and what "phone heading
// over the window" means. So both use this one definition; reference_checks
// reads the numbers it produces.
//
// How: `validate_state` checks one PhoneState (id shape, finite values,
// ranges, plausible time) and names the reason when it fails. `History` keeps
// one user's accepted states in time order, bounded both by age and by count,
// and refuses samples whose time goes backwards (a long run of them is taken
// as the phone's clock being reset, which clears the history). `window_stats`
// reduces the states inside [start, end] to the candidate's numbers: the
// circular mean heading (so 359° and 1° average to 0°, not 180°), its circular
// standard deviation, the mean reported accuracy, the mean |B| and the mean
// gravity. `fill_candidate` copies them into the message.
#pragma once

#include "earmag/domain/ids.h"
#include "earmag/domain/units.h"
#include "earmag/messages.hpp"

#include <cstdint>
#include <deque>
#include <functional>
#include <string>
#include <vector>

namespace earmag::domain {

// Limits beyond which a phone state is not a reading but a fault.
struct Limits {
  double max_field_ut = 1000.0;     // per component; a phone magnetometer saturates well below
  double max_gravity_mps2 = 160.0;  // 16 g, the usual accelerometer range
  double max_accuracy_deg = 360.0;  // a reported 1-sigma accuracy beyond a full turn is nonsense
  double max_clock_skew_s = 600.0;  // sample time this far from the host clock: implausible
};

// One accepted phone state, reduced to what the detectors use.
struct Sample {
  int64_t time_ns = 0;
  double heading_deg = 0;   // [0, 360)
  double accuracy_deg = -1;  // negative when unknown
  double field_ut = 0;      // |B|
  double gravity_x_mps2 = 0;
  double gravity_y_mps2 = 0;
  double gravity_z_mps2 = 0;
  bool screen_on = false;
  bool locked = true;
};


// Returns nullptr when the state is usable, else the reject reason:
// "bad_user_id", "phone_state_not_finite", "phone_state_out_of_range",
// "phone_state_time_implausible".
const char* validate_state(const msg::PhoneState& s, const Limits& limits, int64_t now_ns);

Sample to_sample(const msg::PhoneState& s);


// One user's phone states, in increasing time, bounded by age and count.
class History {
 public:
  struct Options {
    double keep_s = 10.0;          // states older than the newest by more than this are dropped
    uint32_t max_samples = 512;    // hard bound whatever the rate
    uint32_t time_reset_after = 40;  // this many backward samples in a row: a clock reset
  };
  enum class Offer { kAccepted, kBackwards, kReset };

  explicit History(Options o) : o_(o) {}

  // Appends s if its time is after the newest. A backward (or repeated) time
  // is refused (kBackwards) unless it is the time_reset_after-th in a row, in
  // which case the history is cleared and s starts it again (kReset).
  Offer offer(const Sample& s);

  bool empty() const { return samples_.empty(); }
  size_t size() const { return samples_.size(); }
  int64_t newest_ns() const { return samples_.empty() ? INT64_MIN : samples_.back().time_ns; }
  const std::deque<Sample>& samples() const { return samples_; }

 private:
  Options o_;
  std::deque<Sample> samples_;
  int64_t last_ns_ = INT64_MIN;
  uint32_t backwards_run_ = 0;
};

struct WindowStats {
  uint32_t count = 0;
  double heading_deg = 0;          // circular mean, [0, 360)
  double heading_spread_deg = 0;   // circular standard deviation, capped at 180
  double heading_span_deg = 0;     // largest deviation from the mean on either side, summed
  double accuracy_deg = -1;        // mean of the reported accuracies; negative when none reported
  double field_ut = 0;             // mean |B|
  double gravity_x_mps2 = 0;
  double gravity_y_mps2 = 0;
  double gravity_z_mps2 = 0;
  int64_t first_ns = 0;
  int64_t last_ns = 0;
  double max_gap_s = 0;            // largest interval between consecutive states in the window
};

// Statistics of the states with start_ns <= time <= end_ns (count 0 if none).
WindowStats window_stats(const std::deque<Sample>& samples, int64_t start_ns, int64_t end_ns);

// Circular mean of headings in degrees, [0, 360); and the circular standard
// deviation sqrt(-2 ln R) in degrees, capped at 180 (R = mean resultant length).
struct CircularMean {
  double mean_deg = 0;
  double std_deg = 0;
};
CircularMean circular_mean(const double* headings_deg, size_t n);

// Returns nullptr when the event is well formed, else the reject reason:
// "bad_user_id", "phone_event_unknown_kind", "phone_event_time_implausible".
const char* validate_event(const msg::PhoneEvent& e, const Limits& limits, int64_t now_ns);

// One user's recent events, to refuse redeliveries and events going back in
// time. A redelivered event has the id and time of one already seen; ids
// alone do not identify an event, because a restarted phone bridge counts
// from 1 again. Equal times are allowed: a phone locks and turns its screen
// off at the same instant.
class EventLog {
 public:
  explicit EventLog(uint32_t remember = 32) : remember_(remember) {}
  // nullptr if accepted (and remembered), else "phone_event_duplicate" or
  // "phone_event_time_backwards".
  const char* offer(const msg::PhoneEvent& e);
  // Forgets the order, after the phone's clock was reset.
  void reset();

 private:
  struct Seen {
    uint32_t id;
    int64_t time_ns;
  };
  uint32_t remember_;
  std::deque<Seen> seen_;
  int64_t last_ns_ = INT64_MIN;
};

// One user's phone as a detector holds it (unlock_events, glance_events): its
// state history and its event order, and the one way states and events enter
// them. A detector's per-user record derives from it.
struct PhoneTrack {
  using Reject = std::function<void(const char*)>;
  PhoneTrack(const History::Options& o, uint32_t recent_events) : history(o), events(recent_events) {}

  enum class Taken { kRefused, kAccepted, kClockReset };
  // A valid state (validate_state) into the history. kRefused: counted
  // ("phone_state_time_backwards"). kClockReset: the phone's clock restarted
  // ("phone_state_time_reset" counted, the history and the event order start
  // again); what the detector keeps of the old timeline is its own to drop.
  Taken take_state(const msg::PhoneState& s, const Reject& reject);
  // A valid event (validate_event) into the order; false when refused (counted:
  // a redelivery or an event going back in time).
  bool take_event(const msg::PhoneEvent& e, const Reject& reject);

  History history;
  EventLog events;
};

inline const char* validate(const msg::PhoneState& s, const Limits& l, int64_t now_ns) { return validate_state(s, l, now_ns); }
inline const char* validate(const msg::PhoneEvent& e, const Limits& l, int64_t now_ns) { return validate_event(e, l, now_ns); }

// The record of a phone state's or event's user: nullptr (counted) when the
// message is invalid or its user refused. find: (user id, now_ns) -> record*,
// the detector's own admission (util::find_or_admit).
template <typename Msg, typename Find>
auto phone_user(const Msg& m, const Limits& limits, int64_t now_ns, const PhoneTrack::Reject& reject, Find find)
    -> decltype(find(std::string(), now_ns)) {
  if (const char* reason = validate(m, limits, now_ns)) {
    reject(reason);
    return nullptr;
  }
  return find(m.user_id().to_string(), now_ns);
}

// Fills the window and phone fields of a candidate (ids, times and source are the caller's).
void fill_candidate(const WindowStats& w, int64_t start_ns, int64_t end_ns, msg::AlignmentCandidate& c);

// Next id for a user: strictly increasing within a run and, because it is at
// least the window centre's time in ns, still increasing across a restart of
// the detector (so reference_checks never sees a restarted detector's ids as
// duplicates of old ones).
uint64_t next_candidate_id(uint64_t last_id, int64_t centre_ns);

}  // namespace earmag::domain
