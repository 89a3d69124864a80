#include "glance_events_stage.h"
#include "util/idle_table.h"

#include <algorithm>
#include <cmath>

namespace earmag::glance_events {
namespace {

using domain::kRadToDeg;
using domain::kStandardGravity;


}  // namespace

// Ids are checked before (domain::phone_user validates the message): a user here is well formed.
GlanceStage::User* GlanceStage::user(const std::string& id, int64_t now_ns) {
  return util::find_or_admit(users_, id, true, now_ns,
                             {o_.max_users, o_.user_idle_timeout_s, "bad_user_id", "too_many_users", "user_evicted_idle"},
                             reject_, [this] { return User(o_.history, o_.recent_events); });
}

void GlanceStage::on_event(const msg::PhoneEvent& e, int64_t now_ns) {
  User* u = domain::phone_user(e, o_.limits, now_ns, reject_,
                               [this](const std::string& id, int64_t t) { return user(id, t); });
  if (u == nullptr) return;
  if (!u->take_event(e, reject_)) return;
  if (e.kind() != msg::PHONE_LOCK && e.kind() != msg::PHONE_SCREEN_OFF) return;
  u->put_away_ns.push_back(e.sample_time_ns());
  while (u->put_away_ns.size() > o_.recent_events) u->put_away_ns.pop_front();
}

std::vector<msg::AlignmentCandidate> GlanceStage::on_state(const msg::PhoneState& s, int64_t now_ns) {
  std::vector<msg::AlignmentCandidate> out;
  User* u = domain::phone_user(s, o_.limits, now_ns, reject_,
                               [this](const std::string& id, int64_t t) { return user(id, t); });
  if (u == nullptr) return out;
  const std::string id = s.user_id().to_string();
  const int64_t previous_ns = u->history.newest_ns();
  switch (u->take_state(s, reject_)) {
    case domain::PhoneTrack::Taken::kRefused:
      return out;
    case domain::PhoneTrack::Taken::kClockReset:  // the session and the put-away times were the old timeline's
      u->put_away_ns.clear();
      u->session_start_ns = INT64_MIN;
      u->last_centre_ns = INT64_MIN;
      break;
    case domain::PhoneTrack::Taken::kAccepted:
      break;
  }
  const int64_t t = s.sample_time_ns();
  const bool in_use = s.screen_on() && !s.locked();
  const bool gap = previous_ns == INT64_MIN || t - previous_ns > domain::seconds_to_ns(o_.max_gap_s);
  if (!in_use) {
    u->session_start_ns = INT64_MIN;
  } else if (u->session_start_ns == INT64_MIN || gap) {
    // A new session: the phone came into use, or states were missing long
    // enough that we cannot tell it stayed in use.
    u->session_start_ns = t;
    u->session_candidates = 0;
  }

  const int64_t start = t - domain::seconds_to_ns(o_.window_s);
  if (u->session_start_ns == INT64_MIN || u->session_start_ns > start) {
    u->verdict = Verdict::kNotInUse;
    return out;
  }
  const domain::WindowStats w = domain::window_stats(u->history.samples(), start, t);
  u->verdict = judge(*u, w, start, t);
  if (u->verdict != Verdict::kGlance) return out;

  msg::AlignmentCandidate c;
  c.user_id(id);
  c.source(msg::CANDIDATE_GLANCE);
  c.receive_time_ns(now_ns);
  domain::fill_candidate(w, start, t, c);
  u->last_candidate_id = domain::next_candidate_id(u->last_candidate_id, c.sample_time_ns());
  c.candidate_id(u->last_candidate_id);
  u->last_centre_ns = c.sample_time_ns();
  ++u->session_candidates;
  out.push_back(c);
  return out;
}

Verdict GlanceStage::judge(const User& u, const domain::WindowStats& w, int64_t start_ns, int64_t end_ns) const {
  if (w.count < o_.min_samples || w.count == 0) return Verdict::kTooFewSamples;
  const int64_t centre = start_ns + (end_ns - start_ns) / 2;
  if ((o_.max_per_session > 0 && u.session_candidates >= o_.max_per_session) ||
      (u.last_centre_ns != INT64_MIN && centre - u.last_centre_ns < domain::seconds_to_ns(o_.min_spacing_s)))
    return Verdict::kTooSoon;
  if (w.heading_spread_deg > o_.max_heading_spread_deg || w.heading_span_deg > o_.max_heading_span_deg)
    return Verdict::kMoving;
  const double gx = w.gravity_x_mps2, gy = w.gravity_y_mps2, gz = w.gravity_z_mps2;
  const double g = std::sqrt(gx * gx + gy * gy + gz * gz);
  const double in_screen = std::hypot(gx, gy);
  const double roll_deg = std::atan2(std::abs(gx), gy) * kRadToDeg;  // 0 upright portrait, 90 landscape, 180 upside down
  const double tilt_deg = std::atan2(gz, in_screen) * kRadToDeg;    // 0 screen vertical, 90 flat face up
  if (std::abs(g - kStandardGravity) > o_.gravity_tolerance_mps2 || roll_deg > o_.max_screen_roll_deg ||
      tilt_deg < o_.min_tilt_deg || tilt_deg > o_.max_tilt_deg)
    return Verdict::kNotHeldUp;
  for (const int64_t e : u.put_away_ns)
    if (e >= start_ns && e <= end_ns) return Verdict::kPutAway;
  return Verdict::kGlance;
}

size_t GlanceStage::buffered(const std::string& user) const {
  auto it = users_.find(user);
  return it == users_.end() ? 0 : it->second.history.size();
}

Verdict GlanceStage::last_verdict(const std::string& user) const {
  auto it = users_.find(user);
  return it == users_.end() ? Verdict::kNotInUse : it->second.verdict;
}

}  // namespace earmag::glance_events
