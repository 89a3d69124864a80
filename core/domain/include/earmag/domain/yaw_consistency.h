// Does a device's magnetometer heading turn the way its gyroscope says it turns?
//
// Why: a calibration can go wrong between phone unlocks (the buds come back
// from the charging case re-magnetised, an offset creeps, a magnet sits next
// to the ear). The paper (§IV-C, §VII) checks it between unlocks by comparing
// the rotation the gyroscope measured with the rotation the calibrated
// magnetometer shows: with a right calibration the two agree up to gyro bias
// and noise; with a wrong offset the magnetometer's heading error changes as
// the head turns or tilts, and a sudden offset step moves the heading while
// the gyro says nothing happened. The drift monitor judges calibrations with
// this, and left/right fusion asks it which bud still agrees with its gyro.
//
// How: the gyro is integrated about the up direction, estimated from the same
// IMU with the heading stage's GravityEstimator, into a cumulative yaw
// G(t) = Σ −(ω·up)·dt (a yaw to the right, clockwise seen from above, is a
// negative rotation about up and a positive heading change), together with
// the total rotation angle Q(t) = Σ |ω|·dt. Each heading sample waits until
// the IMU covers its time, then G and Q are interpolated at it and the
// heading is unwrapped into M(t). On a grid of window end times (every hop_s)
// a window [end − length, end] is cut into blocks of edge_s; the means of M
// and G over the first and last block give discrepancy = ΔM − ΔG, and every
// block against the first gives the largest discrepancy and rotation inside
// the window (a wrong offset's error can go and come back within one turn).
// Averaging blocks (not single samples) removes the magnetometer's white
// noise and the 20 Hz audio tone. Blocks also average the up direction, so a
// window tells how far the head tilted (the magnitude-step gate needs it).
// Two window lengths are produced: the long one for the gyro-vs-magnetometer
// state machine, the short one for jump detection. A gap in either stream
// longer than max_gap_s restarts the series, since nothing can be integrated
// across it; so does reset_series() (a new calibration version: headings of
// two calibrations must not be differenced).
//
// Gyro bias: a constant yaw-rate bias makes the gyro's heading drift by
// bias·window_s (the BMI270's zero-rate offset is ±0.5 °/s typical, so up to
// several degrees over a window), which would eat most of the tolerance. With
// a right calibration and a still head the magnetometer heading holds, so the
// slope of M − G over windows in which the gyro saw almost no rotation is the
// bias; it is tracked slowly (bias_time_constant_s), each window's update is
// limited to bias_innovation_dps from the estimate (a heading step in a
// window then barely moves it), the estimate stays within max_bias_dps, and
// every window is corrected by it. While the head is still a constant wrong
// offset produces no slope, so the estimate learns the gyro, not the
// calibration; a slowly creeping offset does look like bias while the head is
// still, and shows only when it turns, as it would without the estimate.
//
// The tracker is pure bookkeeping: the caller validates inputs (finite, in
// range, time increasing) and decides what a discrepancy means.
#pragma once

#include "earmag/domain/heading_math.h"

#include <Eigen/Core>

#include <cstdint>
#include <deque>
#include <vector>

namespace earmag::domain {

struct YawWindow {
  int64_t end_ns = 0;
  bool short_window = false;      // jump_window_s long instead of window_s
  double length_s = 0;
  double mag_change_deg = 0;      // heading change the magnetometer shows
  double gyro_change_deg = 0;     // heading change the gyro measured, bias removed
  double discrepancy_deg = 0;     // mag_change − gyro_change
  // The window is cut into blocks of edge length; these compare every block
  // with the first, so a turn out and back (whose ends agree) still shows:
  double max_discrepancy_deg = 0; // the block discrepancy of largest magnitude (signed)
  double max_rotation_deg = 0;    // largest |gyro heading change| of a block from the first
  double total_rotation_deg = 0;  // gyro path length over the window, all axes
  double max_tilt_deg = 0;        // largest change of the up direction of a block from the first
  bool has_magnitude = false;     // both edges carried a calibrated field magnitude
  double magnitude_change_ut = 0; // end-edge minus start-edge mean |field|
  double yaw_deg = 0;             // cumulative gyro yaw at the window end (for span tracking)
};

class YawConsistency {
 public:
  struct Options {
    domain::GravityEstimator::Options gravity;
    double window_s = 3.0;        // long window
    double jump_window_s = 1.0;   // short window; 0 disables it
    double hop_s = 0.25;          // spacing of window end times
    double edge_s = 0.5;          // averaging segment at each end of a long window
    double jump_edge_s = 0.25;    // ... of a short window
    double max_gap_s = 0.5;       // a longer gap in IMU or heading restarts the series
    uint32_t min_edge_samples = 3;
    uint32_t max_pending = 1000;  // headings waiting for IMU coverage (~12 s at 80 Hz)
    double bias_time_constant_s = 30.0;  // 0 disables the bias estimate
    double max_bias_dps = 2.0;
    double bias_innovation_dps = 0.5;
    double bias_max_rotation_deg = 10.0;  // only windows this still teach the bias
    // An up direction from set_up() (the heading stage's attitude) is carried
    // forward by the gyro and used instead of the own gravity estimate for at
    // most this long after it was given.
    double external_up_max_age_s = 0.5;
  };

  explicit YawConsistency(Options o);

  // accel m/s², gyro rad/s, strictly increasing t (the caller checks).
  void add_imu(const Eigen::Vector3d& accel_mps2, const Eigen::Vector3d& gyro_radps, int64_t t_ns);
  // heading_deg in [0, 360); magnitude_ut < 0 when unknown. Strictly increasing t.
  void add_heading(int64_t t_ns, double heading_deg, double magnitude_ut = -1.0);
  // The heading stage's up direction (unit, body frame) at t_ns (topic
  // orientation): the orientation filter's tilt is better than the own
  // 0.5 s gravity estimate while the head accelerates.
  void set_up(int64_t t_ns, const Eigen::Vector3d& up_unit);
  // Forgets the heading series (not the gyro): the next windows start afresh.
  void reset_series();

  // Windows completed since the last call, in end-time order (long and short interleaved).
  std::vector<YawWindow> take_windows();

  // Number of series restarts caused by gaps (for diagnostics and tests).
  uint64_t gap_restarts() const { return gap_restarts_; }
  // IMU points kept for headings still to come (bounded whatever the headings do).
  size_t track_size() const { return track_.size(); }
  bool gravity_initialized() const { return gravity_.initialized(); }
  // The up direction yaw is measured about: the external one while fresh.
  Eigen::Vector3d up() const { return external_up_valid_ ? external_up_ : gravity_.up(); }
  int64_t last_imu_ns() const { return last_imu_ns_; }
  // Cumulative gyro yaw at the newest IMU sample, degrees.
  double yaw_deg() const { return yaw_deg_; }
  // Estimated yaw-rate bias of the gyro about up, as a heading rate in °/s.
  double bias_dps() const { return bias_dps_; }

 private:
  // How far behind the newest IMU sample the track reaches at most.
  int64_t track_keep_ns() const;
  struct TrackPoint {
    int64_t t;
    double yaw;  // deg
    double rot;  // deg
  };
  struct SeriesPoint {
    int64_t t;
    double mag;   // unwrapped heading, deg
    double yaw;   // interpolated gyro yaw, deg
    double rot;   // interpolated total rotation, deg
    double magnitude;  // µT, < 0 unknown
    Eigen::Vector3d up;  // body-frame up when processed (the IMU leads by at most a packet)
  };
  struct Pending {
    int64_t t;
    double heading;
    double magnitude;
  };

  void flush_pending();
  void process(const Pending& p);
  void restart_series();
  void evaluate();
  bool window(int64_t end, double length_s, bool is_short, YawWindow* out) const;
  void learn_bias(const YawWindow& w);
  int block_count(double length_s, bool is_short) const;

  Options o_;
  domain::GravityEstimator gravity_;
  Eigen::Vector3d external_up_ = Eigen::Vector3d::UnitZ();
  int64_t external_up_ns_ = INT64_MIN;
  bool external_up_valid_ = false;
  int64_t last_imu_ns_ = INT64_MIN;
  double yaw_deg_ = 0;
  double rot_deg_ = 0;
  std::deque<TrackPoint> track_;
  std::deque<Pending> pending_;
  std::deque<SeriesPoint> series_;
  int64_t next_long_end_ = 0;
  int64_t next_short_end_ = 0;
  std::vector<YawWindow> out_;
  uint64_t gap_restarts_ = 0;
  double bias_dps_ = 0;
};

}  // namespace earmag::domain
