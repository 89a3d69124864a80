// The unlock event detector: a phone unlock becomes an alignment candidate.
//
// Why unlocks: a face unlock needs the user to face the phone (paper §IV-A),
// so at that moment the phone's trusted heading is also the head's. The
// candidate carries the phone's side of that moment averaged over a short
// window, because a single phone sample is noisy and the earbuds' side will be
// averaged over the same window by reference_checks (§V-A: 0.5 s of samples is
// enough).
//
// How: phone states are validated and kept per user in a bounded history
// (phone_window.h). A PHONE_UNLOCK at time t opens a window
// [t − before_s, t + after_s]. The window is closed as soon as a phone state
// later than its end has arrived (the window can no longer grow), or, if the
// phone stream has stopped, timeout_s after the event arrived (host clock) with
// whatever states are there. A window with fewer than min_samples states is not
// published (counted as "too_few_phone_samples"): a heading averaged from one
// sample is not a reference. Screen and lock events are valid input but start
// nothing here. Events may arrive before or after the states of their window
// (phone/event is reliable, phone/state best effort, with different latencies);
// either order gives the same candidate.
//
// Rejected and counted: malformed user ids, non-finite or out-of-range states,
// states or events going back in time, event kinds outside the enum, duplicate
// events, implausible times, and inputs beyond the bounds on users and open
// windows. Candidate ids are unique and increasing per user
// (domain::next_candidate_id).
#pragma once

#include "earmag/messages.hpp"
#include "earmag/domain/phone_window.h"

#include <functional>
#include <map>
#include <string>
#include <vector>

namespace earmag::unlock_events {

struct StageOptions {
  double before_s = 0.25;         // window start before the unlock
  double after_s = 0.25;          // window end after the unlock
  double timeout_s = 1.0;         // after the event arrived: close with what is there
  uint32_t min_samples = 3;       // fewer phone states in the window: no candidate
  domain::History::Options history;  // per-user phone state buffer
  domain::Limits limits;
  uint32_t max_users = 1024;
  double user_idle_timeout_s = 600;  // a full table evicts users silent this long
  uint32_t max_pending = 8;       // open windows per user
  uint32_t recent_events = 32;    // per user, remembered to drop duplicates
};

class UnlockStage {
 public:
  using Reject = std::function<void(const char* reason)>;
  UnlockStage(StageOptions options, Reject reject) : o_(options), reject_(std::move(reject)) {}

  // Each returns the candidates that became complete, in window order.
  std::vector<msg::AlignmentCandidate> on_state(const msg::PhoneState& s, int64_t now_ns);
  std::vector<msg::AlignmentCandidate> on_event(const msg::PhoneEvent& e, int64_t now_ns);
  // Closes windows whose timeout has passed.
  std::vector<msg::AlignmentCandidate> tick(int64_t now_ns);

  size_t user_count() const { return users_.size(); }
  size_t buffered(const std::string& user) const;
  size_t pending(const std::string& user) const;

 private:
  struct Pending {
    int64_t start_ns;
    int64_t end_ns;
    int64_t deadline_ns;  // host clock
  };
  struct User : domain::PhoneTrack {
    using PhoneTrack::PhoneTrack;
    std::vector<Pending> pending;           // in window order
    uint64_t last_candidate_id = 0;
    int64_t last_seen_ns = 0;               // host clock
  };

  User* user(const std::string& id, int64_t now_ns);
  // Closes pending windows for which `ready` holds, oldest first.
  template <typename Ready>
  void close(const std::string& id, User& u, int64_t now_ns, Ready ready,
             std::vector<msg::AlignmentCandidate>& out);
  void finish(const std::string& id, User& u, const Pending& p, int64_t now_ns,
              std::vector<msg::AlignmentCandidate>& out);

  StageOptions o_;
  Reject reject_;
  std::map<std::string, User> users_;
};

}  // namespace earmag::unlock_events
