#include "unlock_events_stage.h"
#include "util/idle_table.h"

#include <algorithm>
#include <cmath>

namespace earmag::unlock_events {

// Ids are checked before (domain::phone_user validates the message): a user here is well formed.
UnlockStage::User* UnlockStage::user(const std::string& id, int64_t now_ns) {
  return util::find_or_admit(users_, id, true, now_ns,
                             {o_.max_users, o_.user_idle_timeout_s, "bad_user_id", "too_many_users", "user_evicted_idle"},
                             reject_, [this] { return User(o_.history, o_.recent_events); });
}

std::vector<msg::AlignmentCandidate> UnlockStage::on_state(const msg::PhoneState& s, int64_t now_ns) {
  std::vector<msg::AlignmentCandidate> out;
  User* u = domain::phone_user(s, o_.limits, now_ns, reject_,
                               [this](const std::string& id, int64_t t) { return user(id, t); });
  if (u == nullptr) return out;
  const std::string id = s.user_id().to_string();
  switch (u->take_state(s, reject_)) {
    case domain::PhoneTrack::Taken::kRefused:
      return out;
    case domain::PhoneTrack::Taken::kClockReset:
      // Open windows refer to the old timeline and can never be completed on the new one.
      u->pending.clear();
      break;
    case domain::PhoneTrack::Taken::kAccepted:
      break;
  }
  const int64_t newest = u->history.newest_ns();
  close(id, *u, now_ns, [newest](const Pending& p) { return newest > p.end_ns; }, out);
  return out;
}

std::vector<msg::AlignmentCandidate> UnlockStage::on_event(const msg::PhoneEvent& e, int64_t now_ns) {
  std::vector<msg::AlignmentCandidate> out;
  User* u = domain::phone_user(e, o_.limits, now_ns, reject_,
                               [this](const std::string& id, int64_t t) { return user(id, t); });
  if (u == nullptr) return out;
  const std::string id = e.user_id().to_string();
  if (!u->take_event(e, reject_)) return out;
  if (e.kind() != msg::PHONE_UNLOCK) return out;

  if (u->pending.size() >= o_.max_pending) {
    reject_("too_many_pending_windows");
    return out;
  }
  const int64_t t = e.sample_time_ns();
  u->pending.push_back({t - domain::seconds_to_ns(o_.before_s), t + domain::seconds_to_ns(o_.after_s), now_ns + domain::seconds_to_ns(o_.timeout_s)});
  // The event may come after the states that close its window.
  const int64_t newest = u->history.newest_ns();
  close(id, *u, now_ns, [newest](const Pending& p) { return newest > p.end_ns; }, out);
  return out;
}

std::vector<msg::AlignmentCandidate> UnlockStage::tick(int64_t now_ns) {
  std::vector<msg::AlignmentCandidate> out;
  for (auto& [id, u] : users_)
    close(id, u, now_ns, [now_ns](const Pending& p) { return now_ns >= p.deadline_ns; }, out);
  return out;
}

template <typename Ready>
void UnlockStage::close(const std::string& id, User& u, int64_t now_ns, Ready ready,
                        std::vector<msg::AlignmentCandidate>& out) {
  std::vector<Pending> keep;
  for (const Pending& p : u.pending) {
    if (ready(p)) {
      finish(id, u, p, now_ns, out);
    } else {
      keep.push_back(p);
    }
  }
  u.pending.swap(keep);
}

void UnlockStage::finish(const std::string& id, User& u, const Pending& p, int64_t now_ns,
                         std::vector<msg::AlignmentCandidate>& out) {
  const domain::WindowStats w = domain::window_stats(u.history.samples(), p.start_ns, p.end_ns);
  if (w.count < o_.min_samples || w.count == 0) {
    reject_("too_few_phone_samples");
    return;
  }
  msg::AlignmentCandidate c;
  c.user_id(id);
  c.source(msg::CANDIDATE_UNLOCK);
  c.receive_time_ns(now_ns);
  domain::fill_candidate(w, p.start_ns, p.end_ns, c);
  u.last_candidate_id = domain::next_candidate_id(u.last_candidate_id, c.sample_time_ns());
  c.candidate_id(u.last_candidate_id);
  out.push_back(c);
}

size_t UnlockStage::buffered(const std::string& user) const {
  auto it = users_.find(user);
  return it == users_.end() ? 0 : it->second.history.size();
}

size_t UnlockStage::pending(const std::string& user) const {
  auto it = users_.find(user);
  return it == users_.end() ? 0 : it->second.pending.size();
}

}  // namespace earmag::unlock_events
