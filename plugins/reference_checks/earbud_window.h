// An earbud's recent raw samples, and what they say about a time window.
//
// Why a buffer: a candidate names a window that is already in the past when
// it arrives (the detector waits for the phone's side of it), so the earbud
// samples of that window must still be at hand. Each device keeps the last
// keep_s seconds of magnetometer and IMU samples, bounded also by count so a
// device with a runaway rate cannot take the gateway's memory.
//
// How the window is judged: the mean raw field and accelerometer are what the
// fitter uses (paper eq. 2 on the window's mean, §V-A); the field's spread,
// the largest gyro rate and the change of the field across the window say
// whether the head moved. The field change is measured without a calibration
// (there may be none yet): a hard-iron offset is constant, so the distance
// between two raw field readings is the distance between the true fields. A
// yaw turn by ψ moves the horizontal field H by the chord 2·H·sin(ψ/2); the
// largest distance between any two (lightly smoothed) readings of the window is
// turned back into the yaw that would explain it, "mag_heading_change_deg".
// Pitch and roll move the field too, so this over-states a pure yaw change,
// which errs on the safe side for a check. Smoothing over a few samples
// (smoothing_s) keeps noise, radio noise and the speaker's tone (20 Hz at
// 80 Hz sampling: one period in 0.05 s) from looking like motion.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>

namespace earmag::reference_checks {

struct MagPoint {
  int64_t time_ns = 0;
  float x_ut = 0, y_ut = 0, z_ut = 0;
  bool radio = false;  // the batch had radio or audio active, not compensated by an interference model
};

struct ImuPoint {
  int64_t time_ns = 0;
  float ax_mps2 = 0, ay_mps2 = 0, az_mps2 = 0;
  float gyro_radps = 0;  // |omega|
  float gx_radps = 0, gy_radps = 0, gz_radps = 0;  // omega, body frame
};

// The heading stage's attitude of a bud (topic orientation): its up direction
// in the body frame, unit.
struct UpPoint {
  int64_t time_ns = 0;
  float ux = 0, uy = 0, uz = 1;
};

// Samples of one stream of one device, in increasing time, bounded by age and count.
template <typename P>
class SampleRing {
 public:
  struct Options {
    double keep_s = 10.0;
    uint32_t max_samples = 2048;
    uint32_t time_reset_after = 40;  // backward samples in a row taken as a clock reset
  };
  enum class Offer { kAccepted, kBackwards, kReset };

  explicit SampleRing(Options o) : o_(o) {}

  Offer offer(const P& p) {
    Offer result = Offer::kAccepted;
    if (p.time_ns <= last_ns_) {
      if (++backwards_run_ < o_.time_reset_after) return Offer::kBackwards;
      // The device's clock restarted; what is buffered belongs to the old timeline.
      samples_.clear();
      trimmed_until_ns_ = INT64_MIN;
      result = Offer::kReset;
    }
    backwards_run_ = 0;
    last_ns_ = p.time_ns;
    samples_.push_back(p);
    const auto keep_ns = static_cast<int64_t>(o_.keep_s * 1e9);
    while (!samples_.empty() &&
           (samples_.size() > o_.max_samples || samples_.front().time_ns < p.time_ns - keep_ns)) {
      trimmed_until_ns_ = samples_.front().time_ns;
      samples_.pop_front();
    }
    return result;
  }

  const std::deque<P>& samples() const { return samples_; }
  size_t size() const { return samples_.size(); }
  int64_t newest_ns() const { return samples_.empty() ? INT64_MIN : samples_.back().time_ns; }
  // Time of the newest sample dropped to keep the bounds; INT64_MIN if none.
  // A window starting at or before it may have lost samples.
  int64_t trimmed_until_ns() const { return trimmed_until_ns_; }

 private:
  Options o_;
  std::deque<P> samples_;
  int64_t last_ns_ = INT64_MIN;
  int64_t trimmed_until_ns_ = INT64_MIN;
  uint32_t backwards_run_ = 0;
};

struct WindowSummary {
  uint32_t mag_count = 0;
  double mean_field_ut[3] = {0, 0, 0};
  double field_spread_ut = 0;          // RMS distance of the readings from their mean
  double field_change_ut = 0;          // largest distance between two smoothed readings
  double mag_heading_change_deg = 0;   // the yaw that would explain field_change_ut
  bool radio_active = false;           // any reading taken with radio or audio active
  uint32_t imu_count = 0;
  double mean_accel_mps2[3] = {0, 0, 0};
  double max_gyro_radps = 0;
};

// Summarizes the samples with start_ns <= time <= end_ns. horizontal_ut is the
// expected horizontal field (World Magnetic Model) that converts the field
// change into a yaw angle.
WindowSummary summarize(const SampleRing<MagPoint>& mag, const SampleRing<ImuPoint>& imu, int64_t start_ns,
                        int64_t end_ns, double smoothing_s, double horizontal_ut);

}  // namespace earmag::reference_checks
