#include "sim/message_streams.h"

#include "earmag/messages.hpp"
#include "sim/frames.h"
#include "sim/rng.h"

#include <Eigen/Geometry>

#include <algorithm>

namespace earmag::sim {
namespace {

template <class T>
void encode(const T& msg, const char* topic, OutMessage* out) {
  out->topic = topic;
  out->type_name = sdk::MsgTraits<T>::type_name;
  sdk::cdr_encode(msg, out->cdr);
}

// The sample clock of one sensor: a free-running oscillator with a random
// phase, so buds and sensors are not artificially in step.
struct SampleClock {
  int64_t base_ns;
  double period_ns;
  int64_t at(uint64_t n) const { return base_ns + std::llround(static_cast<double>(n) * period_ns); }
};

SampleClock sample_clock(const Clock& c, double rate_hz, Rng& rng) {
  const double period_ns = 1e9 / rate_hz;
  return SampleClock{c.start_ns + static_cast<int64_t>(rng.uniform(0.0, period_ns)), period_ns};
}

// raw/mag or raw/imu packets of one bud: samples_per_packet samples each,
// delivered after a random radio latency, some lost (sequence gaps), none
// while the bud is in its case.
template <class Batch, bool kMag>
class BudStream : public Stream {
 public:
  BudStream(const UserWorld& u, size_t bud, const Scenario& s, const Clock& clock, uint64_t seed)
      : bud_(*u.buds[bud]),
        radio_(*u.radio),
        clock_(clock),
        per_packet_(static_cast<uint64_t>(kMag ? s.radio.mag_samples_per_packet : s.radio.imu_samples_per_packet)),
        loss_(s.radio.packet_loss),
        latency_ms_(s.radio.latency_ms),
        noise_(seed, u.device_ids[bud] + (kMag ? "/mag-noise" : "/imu-noise")),
        link_(seed, u.device_ids[bud] + (kMag ? "/mag-link" : "/imu-link")) {
    samples_ = sample_clock(clock, kMag ? s.mag.rate_hz : s.imu.rate_hz, link_);
    // Where in its packet cycle the bud starts (radio.spread_packet_phase): a
    // packet boundary at any of its samples, so a gateway's packets spread over
    // the packet period. A stream of its own: no other draw moves.
    if (s.radio.spread_packet_phase)
      first_sample_ =
          Rng(seed, u.device_ids[bud] + (kMag ? "/mag-packet-phase" : "/imu-packet-phase")).index(per_packet_);
    msg_.device_id(u.device_ids[bud]);
    msg_.user_id(u.user_id);
  }

  bool advance() override {
    for (;;) {
      const uint64_t first = first_sample_ + packet_ * per_packet_;
      const int64_t last_ns = samples_.at(first + per_packet_ - 1);
      if (last_ns >= clock_.end_ns) return false;
      ++packet_;
      if (bud_.in_case(clock_.seconds(last_ns))) continue;  // switched off: no packets, no sequence numbers
      const uint32_t sequence = sequence_++;
      const bool lost = link_.bernoulli(loss_);
      const double latency_ms = link_.uniform(latency_ms_.min, latency_ms_.max);
      if (lost) continue;
      msg_.packet_sequence(sequence);
      auto& samples = msg_.samples();
      samples.clear();
      for (uint64_t k = 0; k < per_packet_; ++k) {
        const int64_t ns = samples_.at(first + k);
        if constexpr (kMag)
          samples.push_back(bud_.mag_sample(clock_.seconds(ns), ns, noise_));
        else
          samples.push_back(bud_.imu_sample(clock_.seconds(ns), ns, noise_));
      }
      if constexpr (kMag) {
        const RadioAudioState st = radio_.state(clock_.seconds(last_ns));
        msg_.radio_active(st.radio_active);
        msg_.audio_active(st.audio_active);
        msg_.audio_volume(static_cast<float>(st.volume));
      }
      const int64_t receive_ns = last_ns + std::llround(latency_ms * 1e6);
      publish_at(receive_ns);
      msg_.receive_time_ns(log_ns_);
      return true;
    }
  }
  void emit(OutMessage* out) override {
    encode(msg_, kMag ? "raw/mag" : "raw/imu", out);
    out->log_time_ns = log_ns_;
  }

 private:
  const BudSensor& bud_;
  const RadioAudio& radio_;
  Clock clock_;
  uint64_t per_packet_;
  double loss_;
  Range latency_ms_;
  Rng noise_;
  Rng link_;
  SampleClock samples_{};
  uint64_t first_sample_ = 0;  // of the first packet, in [0, per_packet_)
  uint64_t packet_ = 0;
  uint32_t sequence_ = 0;  // wraps, like a bridge's counter
  Batch msg_;
};
using MagStream = BudStream<msg::MagBatch, true>;
using ImuStream = BudStream<msg::ImuBatch, false>;

// phone/state at the phone's rate, delivered after the bridge's latency.
class PhoneStateStream : public Stream {
 public:
  PhoneStateStream(const UserWorld& u, const Scenario& s, const Clock& clock, uint64_t seed)
      : phone_(*u.phone), clock_(clock), latency_ms_(s.phone.latency_ms), noise_(seed, u.user_id + "/phone-noise"),
        link_(seed, u.user_id + "/phone-link") {
    samples_ = sample_clock(clock, s.phone.state_rate_hz, link_);
    msg_.user_id(u.user_id);
  }
  bool advance() override {
    const int64_t ns = samples_.at(n_++);
    if (ns >= clock_.end_ns) return false;
    const PhoneModel::Reading r = phone_.reading(clock_.seconds(ns), noise_);
    msg_.sample_time_ns(ns);
    msg_.heading_deg(static_cast<float>(r.heading_deg));
    msg_.heading_accuracy_deg(static_cast<float>(r.heading_accuracy_deg));
    msg_.field_x_ut(static_cast<float>(r.field_ut.x()));
    msg_.field_y_ut(static_cast<float>(r.field_ut.y()));
    msg_.field_z_ut(static_cast<float>(r.field_ut.z()));
    msg_.gravity_x_mps2(static_cast<float>(r.gravity_mps2.x()));
    msg_.gravity_y_mps2(static_cast<float>(r.gravity_mps2.y()));
    msg_.gravity_z_mps2(static_cast<float>(r.gravity_mps2.z()));
    msg_.screen_on(r.screen_on);
    msg_.locked(r.locked);
    publish_at(ns + std::llround(link_.uniform(latency_ms_.min, latency_ms_.max) * 1e6));
    msg_.receive_time_ns(log_ns_);
    return true;
  }
  void emit(OutMessage* out) override {
    encode(msg_, "phone/state", out);
    out->log_time_ns = log_ns_;
  }

 private:
  const PhoneModel& phone_;
  Clock clock_;
  Range latency_ms_;
  Rng noise_;
  Rng link_;
  SampleClock samples_{};
  uint64_t n_ = 0;
  msg::PhoneState msg_;
};

// phone/event: screen on, unlock, lock, screen off, ids increasing per user.
class PhoneEventStream : public Stream {
 public:
  PhoneEventStream(const UserWorld& u, const Scenario& s, const Clock& clock, uint64_t seed)
      : events_(u.phone->events()), clock_(clock), latency_ms_(s.phone.latency_ms),
        link_(seed, u.user_id + "/event-link") {
    msg_.user_id(u.user_id);
  }
  bool advance() override {
    if (i_ >= events_.size()) return false;
    const PhoneModel::Event& e = events_[i_++];
    const int64_t ns = clock_.ns(e.time_s);
    if (ns >= clock_.end_ns) return false;
    msg_.sample_time_ns(ns);
    msg_.kind(e.kind);
    msg_.event_id(static_cast<uint32_t>(i_));
    publish_at(ns + std::llround(link_.uniform(latency_ms_.min, latency_ms_.max) * 1e6));
    msg_.receive_time_ns(log_ns_);
    return true;
  }
  void emit(OutMessage* out) override {
    encode(msg_, "phone/event", out);
    out->log_time_ns = log_ns_;
  }

 private:
  const std::vector<PhoneModel::Event>& events_;
  Clock clock_;
  Range latency_ms_;
  Rng link_;
  size_t i_ = 0;
  msg::PhoneEvent msg_;
};

// truth at its rate: the head, then each bud that is on the head.
class TruthStream : public Stream {
 public:
  TruthStream(const UserWorld& u, const Scenario& s, const Clock& clock) : user_(u), clock_(clock) {
    period_ns_ = 1e9 / s.truth.rate_hz;
  }
  bool advance() override {
    for (;;) {
      if (entity_ == 0) {
        tick_ns_ = clock_.start_ns + std::llround(static_cast<double>(n_++) * period_ns_);
        if (tick_ns_ >= clock_.end_ns) return false;
        pose_ = user_.head->pose(clock_.seconds(tick_ns_));
      }
      const int entity = entity_;
      entity_ = (entity_ + 1) % 3;
      if (fill(entity)) {
        publish_at(tick_ns_);
        return true;
      }
    }
  }
  void emit(OutMessage* out) override {
    encode(msg_, "truth", out);
    out->log_time_ns = log_ns_;
  }

 private:
  // Entity 0 is the head, 1 and 2 the buds; false for a bud in its case.
  bool fill(int entity) {
    const double t = clock_.seconds(tick_ns_);
    Eigen::Matrix3d r = pose_.head_to_world;
    msg_.sample_time_ns(tick_ns_);
    if (entity == 0) {
      msg_.entity_id(user_.head_id);
      msg_.has_calibration(false);  // a head has no magnetometer
      set_model(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones());
    } else {
      const BudSensor& bud = *user_.buds[static_cast<size_t>(entity - 1)];
      if (bud.in_case(t)) return false;
      r = bud.bud_to_world(pose_);
      msg_.entity_id(user_.device_ids[static_cast<size_t>(entity - 1)]);
      msg_.has_calibration(true);
      set_model(bud.true_offset_ut(t), bud.true_scale());
    }
    msg_.heading_deg(static_cast<float>(heading_of(r)));
    Eigen::Quaterniond q(r);
    q.normalize();
    if (q.w() < 0.0) q.coeffs() = -q.coeffs();  // one of the two equal quaternions: w >= 0
    msg_.qw(static_cast<float>(q.w()));
    msg_.qx(static_cast<float>(q.x()));
    msg_.qy(static_cast<float>(q.y()));
    msg_.qz(static_cast<float>(q.z()));
    return true;
  }
  void set_model(const Eigen::Vector3d& offset, const Eigen::Vector3d& scale) {
    msg_.offset_x_ut(static_cast<float>(offset.x()));
    msg_.offset_y_ut(static_cast<float>(offset.y()));
    msg_.offset_z_ut(static_cast<float>(offset.z()));
    msg_.scale_x(static_cast<float>(scale.x()));
    msg_.scale_y(static_cast<float>(scale.y()));
    msg_.scale_z(static_cast<float>(scale.z()));
  }

  const UserWorld& user_;
  Clock clock_;
  double period_ns_;
  uint64_t n_ = 0;
  int entity_ = 0;
  int64_t tick_ns_ = 0;
  HeadPose pose_{};
  msg::GroundTruth msg_;
};

}  // namespace

std::unique_ptr<Stream> make_mag_stream(const UserWorld& u, size_t bud, const Scenario& s, const Clock& clock,
                                        uint64_t seed) {
  return std::make_unique<MagStream>(u, bud, s, clock, seed);
}
std::unique_ptr<Stream> make_imu_stream(const UserWorld& u, size_t bud, const Scenario& s, const Clock& clock,
                                        uint64_t seed) {
  return std::make_unique<ImuStream>(u, bud, s, clock, seed);
}
std::unique_ptr<Stream> make_phone_state_stream(const UserWorld& u, const Scenario& s, const Clock& clock,
                                                uint64_t seed) {
  return std::make_unique<PhoneStateStream>(u, s, clock, seed);
}
std::unique_ptr<Stream> make_phone_event_stream(const UserWorld& u, const Scenario& s, const Clock& clock,
                                                uint64_t seed) {
  return std::make_unique<PhoneEventStream>(u, s, clock, seed);
}
std::unique_ptr<Stream> make_truth_stream(const UserWorld& u, const Scenario& s, const Clock& clock) {
  return std::make_unique<TruthStream>(u, s, clock);
}

}  // namespace earmag::sim
