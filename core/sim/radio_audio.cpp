#include "sim/radio_audio.h"

#include <algorithm>
#include <cmath>

namespace earmag::sim {

LevelTimeline::LevelTimeline(const std::vector<Span>& sessions, double build_tau_s, double recover_tau_s) {
  double x = 0.0, t_prev = 0.0, drive = 0.0, tau = recover_tau_s;
  const auto relax_to = [&](double t) {
    x = drive + (x - drive) * std::exp(-(t - t_prev) / tau);
    t_prev = t;
  };
  for (const Span& s : sessions) {
    relax_to(s.start_s);
    drive = 1.0;
    tau = build_tau_s;
    knots_.push_back(Knot{s.start_s, x, drive, tau});
    relax_to(s.stop_s);
    drive = 0.0;
    tau = recover_tau_s;
    knots_.push_back(Knot{s.stop_s, x, drive, tau});
  }
}

double LevelTimeline::at(double t_s) const {
  auto it = std::upper_bound(knots_.begin(), knots_.end(), t_s,
                             [](double t, const Knot& k) { return t < k.time_s; });
  if (it == knots_.begin()) return 0.0;
  const Knot& k = *(it - 1);
  return k.drive + (k.x - k.drive) * std::exp(-(t_s - k.time_s) / k.tau_s);
}

RadioAudio::RadioAudio(const AudioParams& audio, const InterferenceParams& interference, double duration_s,
                       Rng rng, Rng players)
    : p_(interference) {
  const auto draw_player = [&] {
    return p_.players > 1 ? std::min(p_.players - 1, static_cast<int>(players.uniform(0.0, p_.players))) : 0;
  };
  const AlternatingAudio& alt = audio.alternating;
  if (alt.enabled) {
    for (double t = alt.first_on_s; t < duration_s;) {
      const double on = rng.uniform(alt.on_s.min, alt.on_s.max);
      const double off = rng.uniform(alt.off_s.min, alt.off_s.max);
      const double volume = rng.uniform(alt.volume.min, alt.volume.max);
      const AudioKind kind = rng.bernoulli(alt.call_share) ? AudioKind::kCall : AudioKind::kMusic;
      sessions_.push_back(Session{t, t + on, kind, volume, alt.tone_hz, draw_player()});
      t += on + off;
    }
  }
  for (const AudioSession& s : audio.sessions)
    sessions_.push_back(Session{s.start_s, s.start_s + s.duration_s, s.kind, s.volume, s.tone_hz,
                                s.player >= 0 ? std::min(s.player, p_.players - 1) : draw_player()});
  std::stable_sort(sessions_.begin(), sessions_.end(),
                   [](const Session& a, const Session& b) { return a.start_s < b.start_s; });
  // Overlapping sessions (explicit ones on top of alternating ones): the
  // earlier one stops when the later one starts.
  for (size_t i = 0; i + 1 < sessions_.size(); ++i)
    sessions_[i].stop_s = std::min(sessions_[i].stop_s, sessions_[i + 1].start_s);
  sessions_.erase(std::remove_if(sessions_.begin(), sessions_.end(),
                                 [](const Session& s) { return !(s.stop_s > s.start_s); }),
                  sessions_.end());

  level_ = LevelTimeline(spans(), p_.build_tau_s, p_.recover_tau_s);
}

std::vector<LevelTimeline::Span> RadioAudio::spans() const {
  std::vector<LevelTimeline::Span> v;
  v.reserve(sessions_.size());
  for (const Session& s : sessions_) v.push_back({s.start_s, s.stop_s});
  return v;
}

double RadioAudio::level(double t_s) const { return level_.at(t_s); }

const RadioAudio::Session* RadioAudio::session_at(double t_s) const {
  auto it = std::upper_bound(sessions_.begin(), sessions_.end(), t_s,
                             [](double t, const Session& s) { return t < s.start_s; });
  return it == sessions_.begin() ? nullptr : &*(it - 1);
}

RadioAudioState RadioAudio::state(double t_s) const {
  RadioAudioState st;
  st.level = level(t_s);
  const Session* s = session_at(t_s);
  if (s == nullptr) return st;
  st.kind = s->kind;
  st.player = s->player;
  st.session_volume = s->volume;
  st.radio_active = t_s < s->stop_s + p_.radio_tail_s;
  if (t_s < s->stop_s) {
    st.audio_active = true;
    st.volume = s->volume;
    st.tone_hz = s->tone_hz;
    st.tone_time_s = t_s - s->start_s;
    const double thr = p_.tone_volume_threshold;
    st.tone_gain = std::clamp((s->volume - thr) / (1.0 - thr), 0.0, 1.0);
  }
  return st;
}

}  // namespace earmag::sim
