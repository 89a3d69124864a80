// The glance detector: alignment candidates from the phone's own state, without
// unlock events.
//
// Why: not every phone reports face unlocks (PIN unlocks, phones already
// unlocked, bridges that forward no events), and the paper notes (§VII,
// "Interactions with the Phone") that unlocks are only one of the moments when
// head and phone align. What makes an unlock a good reference is the posture
// it forces: the phone held still, upright, in front of the face, screen
// towards the user. This detector looks for that posture directly, so it finds
// the moments unlock_events finds (a face unlock is such a posture) and also
// the ones without an unlock. It publishes the same AlignmentCandidate (source
// CANDIDATE_GLANCE) on the same topic, so reference_checks judges both alike,
// and replacing one detector by the other is a configuration change.
//
// How (each threshold is a parameter, see glance_events_plugin.cpp):
//  1. In use: the phone reports screen on and unlocked. A run of such states
//     without a gap longer than max_gap_s is a session; a lock, a screen off or
//     a gap ends it.
//  2. Window: on every state at time t, the window [t − window_s, t] must lie
//     inside the current session and hold at least min_samples states.
//  3. Still: the phone heading over the window has a circular standard
//     deviation of at most max_heading_spread_deg and a span (largest
//     deviation either side of the mean, summed) of at most
//     max_heading_span_deg — so a slow steady turn, which keeps the standard
//     deviation small, is still refused.
//  4. Held up in front of the face, from the mean gravity in the phone frame
//     (x right, y up the screen, z out of the screen; gravity as the phone
//     reports it points up): |g| within gravity_tolerance_mps2 of standard
//     gravity (not being swung); portrait and upright, the screen roll
//     atan2(|g_x|, g_y) at most max_screen_roll_deg; screen tilted back
//     towards the user, atan2(g_z, |(g_x, g_y)|) between min_tilt_deg and
//     max_tilt_deg (a phone read at the face is tilted back 20–50°; one flat
//     on a table is at 90°, one upright in a pocket at 0° and locked).
//  5. Not being put away: no PHONE_LOCK or PHONE_SCREEN_OFF event inside the
//     window. Events are reliable and exact in time where states are sampled
//     at 20 Hz and may be lost, so they veto a window the states alone would
//     pass. PHONE_UNLOCK and PHONE_SCREEN_ON are deliberately not used: the
//     detector must work without them.
//  6. Spacing: a candidate's centre is at least min_spacing_s after the
//     user's previous one, and a session gives at most max_per_session
//     candidates (0: no limit). With the default of one, a glance gives one
//     reference, at its first still moment — right after a face unlock, the
//     moment unlock_events would pick.
// Candidates are published as soon as their window's last state arrives (the
// window ends at a received state, so nothing is left to wait for).
//
// Rejected and counted like unlock_events (phone_window.h): malformed ids,
// non-finite or out-of-range states, time going backwards, bad or duplicate
// events, and inputs beyond the bound on users.
#pragma once

#include "earmag/messages.hpp"
#include "earmag/domain/phone_window.h"

#include <deque>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace earmag::glance_events {

struct StageOptions {
  double window_s = 0.5;                // paper §V-A: 0.5 s of samples suffices
  uint32_t min_samples = 5;
  double max_gap_s = 0.25;              // a longer silence between states ends the session
  double max_heading_spread_deg = 2.5;  // circular std over the window
  double max_heading_span_deg = 8.0;    // max − min deviation from the mean over the window
  double gravity_tolerance_mps2 = 2.0;  // | |g| − 9.81 | above this: the phone is moving
  double max_screen_roll_deg = 30.0;    // portrait: gravity within this of the screen's y axis
  double min_tilt_deg = 5.0;            // screen tilted back from vertical at least this
  double max_tilt_deg = 70.0;           // and at most this (flat is 90)
  double min_spacing_s = 10.0;          // between candidate centres, per user
  uint32_t max_per_session = 1;         // 0: unlimited
  domain::History::Options history{5.0, 256, 40};
  domain::Limits limits;
  uint32_t max_users = 1024;
  double user_idle_timeout_s = 600;
  uint32_t recent_events = 32;
};

// Why a window was not a glance; kGlance when it was. Exposed for tests and
// for the detector's own reasoning, not counted as rejects: a phone in a
// pocket is valid input, just not a glance.
enum class Verdict {
  kGlance,
  kNotInUse,          // not screen-on-and-unlocked for the whole window
  kTooFewSamples,
  kMoving,            // heading spread or span too large
  kNotHeldUp,         // gravity magnitude, roll or tilt outside the posture
  kPutAway,           // lock or screen-off event inside the window
  kTooSoon,           // spacing or per-session limit
};

class GlanceStage {
 public:
  using Reject = std::function<void(const char* reason)>;
  GlanceStage(StageOptions options, Reject reject) : o_(options), reject_(std::move(reject)) {}

  std::vector<msg::AlignmentCandidate> on_state(const msg::PhoneState& s, int64_t now_ns);
  void on_event(const msg::PhoneEvent& e, int64_t now_ns);

  size_t user_count() const { return users_.size(); }
  size_t buffered(const std::string& user) const;
  // The verdict on the user's latest window (kNotInUse for an unknown user).
  Verdict last_verdict(const std::string& user) const;

 private:
  struct User : domain::PhoneTrack {
    using PhoneTrack::PhoneTrack;
    std::deque<int64_t> put_away_ns;      // recent lock / screen-off event times
    int64_t session_start_ns = INT64_MIN;  // INT64_MIN: not in a session
    uint32_t session_candidates = 0;
    int64_t last_centre_ns = INT64_MIN;
    uint64_t last_candidate_id = 0;
    int64_t last_seen_ns = 0;             // host clock
    Verdict verdict = Verdict::kNotInUse;
  };

  User* user(const std::string& id, int64_t now_ns);
  Verdict judge(const User& u, const domain::WindowStats& w, int64_t start_ns, int64_t end_ns) const;

  StageOptions o_;
  Reject reject_;
  std::map<std::string, User> users_;
};

}  // namespace earmag::glance_events
