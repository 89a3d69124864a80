// The interference_fit stage: learns each earbud's radio/audio interference
// (paper §III-B; the model is core/domain's interference.h) from the edges
// where its audio starts or stops, and publishes it on
// calibration/interference for the heading stage and the checks to apply.
//
// Per device, from raw/mag (the field and the radio/audio flags), raw/imu
// (the gyro) and orientation (the heading stage's gyro bias):
//   1. An edge is a batch whose audio_active differs from the previous one's.
//      Its window is pre_s before it and post_s after it; an edge closer
//      than pre_s + min_post_s to the previous one, or whose window the next
//      edge cuts below min_post_s, is skipped (edge_too_close/_too_short).
//   2. The window is fitted (interference_edge_fit.h): the offset at full
//      level and the time constant, the head's rotation removed with the
//      gyro. An edge is evidence when its fit passes named checks (below).
//   3. A profile is the evidence of one interference source combined (a
//      music player's protocol, a call's): the offsets' mean (or, with
//      volumes spread by min_volume_spread, a line in the volume), the median
//      time constant per edge kind. Edges no profile explains are kept; when
//      min_edges of them agree within max(agree_ut, agree_fraction ·
//      |offset|) plus twice their sigma they become a new profile (at most
//      max_profiles; the least recently used goes).
//   4. Which profile is in force: an edge that starts audio withdraws the model at once
//      (UNKNOWN: the drift monitor holds the bud as without a model) until
//      early_check_s later the window so far, fitted with the profiles' time
//      constant, says which one plays; then it is published IDENTIFIED.
//      An edge that no profile explains withdraws the model too, early or at
//      the full window. Why not guess: the wrong player's offset is up to
//      2 x 10 uT of error (40 deg of heading), and a few seconds invalid at
//      a change of song cost little.
//   5. Fits are budgeted (an edge's fit, about 1 ms, and its early check,
//      0.4 ms): the budget grows by fits_per_device_s per second of every
//      device's samples, up to fit_burst. A fit that falls due within the
//      budget runs at once (what a lone user always sees); one beyond it
//      waits, in order, until the budget allows, its samples kept meanwhile.
//      Why: when many buds' edges fall due together (every user's music
//      starting at one moment), fitting them all at once stalls the strand
//      that drains the inputs until its queue overflows (inputs lost); spread
//      out, the burst costs a few seconds' delay of the models instead. The
//      budget is counted in sample time, so a lockstep replay makes the
//      same choices.
//      A fit that has waited longer than max_fit_wait_s is dropped
//      (edge_fit_backlog), and a device keeps at most that much more than its
//      windows need. A waiting fit's result that would put a profile in force
//      while a newer audio session plays only updates the profiles: that
//      session's own early check (it waits behind) says which one plays.
// Bad input (NaN, out of range, time going backwards, a volume outside 0..1,
// unknown device ids) is rejected and counted.
#pragma once

#include "earmag/domain/interference.h"
#include "earmag/domain/interference_edge_fit.h"
#include "earmag/messages.hpp"

#include <Eigen/Core>

#include <deque>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace earmag::interference {

struct StageOptions {
  double pre_s = 2.0;          // s of field before an edge
  double post_s = 10.0;        // s of transient after it
  double min_post_s = 6.0;     // an edge cut shorter than this by the next one is skipped
  double early_check_s = 3.0;  // an IDENTIFIED model is checked this long after an edge
  // Checks an edge's fit passes to be evidence:
  double max_edge_rms_ut = 2.5;     // what the model leaves per axis (noise, tone, a passing magnet)
  double max_edge_systematic_ut = 0.3;  // ... after a 1 s running mean: a transient of another shape
  double max_edge_sigma_ut = 1.5;   // the offset's own 1-sigma
  double max_offset_ut = 60.0;      // an offset beyond this is not the bud's radio
  double min_offset_ut = 0.5;       // nor one below the noise: no interference to model
  double max_rotation_deg = 180.0;  // the gyro's scale error grows with the turn
  // Agreement:
  uint32_t min_edges = 1;
  uint32_t max_edges = 8;           // evidence kept per profile, and unexplained edges (the newest)
  uint32_t max_profiles = 4;        // models kept per device (players, calls), the least recently used goes
  double agree_ut = 2.0;
  double agree_fraction = 0.2;
  double min_volume_spread = 0.3;   // volumes this far apart give the audio part its own slope
  domain::EdgeFitOptions fit;
  // Fit budget (5. above).
  double fits_per_device_s = 0.5;  // fits earned per second of a device's samples
  double fit_burst = 8.0;          // fits the budget holds at most
  double max_fit_wait_s = 30.0;    // a fit waiting longer (sample time) is dropped
  // Input limits.
  double max_field_ut = 1000.0;
  double max_gyro_radps = 35.0;
  double max_clock_skew_s = 600.0;
  uint32_t max_devices = 1024;
  double device_idle_timeout_s = 600.0;
  std::string fitter = "interference_fit";
};

class InterferenceFitStage {
 public:
  using Reject = std::function<void(const char* reason)>;
  InterferenceFitStage(StageOptions options, Reject reject) : o_(std::move(options)), reject_(std::move(reject)) {}

  // now_ns is the host clock; sample times are checked against it.
  void on_mag(const msg::MagBatch& batch, int64_t now_ns);
  void on_imu(const msg::ImuBatch& batch, int64_t now_ns);
  void on_orientation(const msg::Orientation& o, int64_t now_ns);
  // A model from before a restart (persisted): the device starts with it.
  void restore(const msg::InterferenceModel& m, int64_t now_ns);

  // Models published since the last call.
  std::vector<msg::InterferenceModel> take();
  // The newest publication of every device (what a restarted or re-activated stage republishes).
  std::vector<msg::InterferenceModel> in_force() const;

  const domain::InterferenceModel* model(const std::string& device_id) const;
  // Raw samples kept for a device's edge windows (magnetometer + gyro); for tests of the bound.
  size_t buffered(const std::string& device_id) const;
  size_t device_count() const { return devices_.size(); }
  // Fits waiting for the budget (5. above).
  size_t waiting_fits() const { return fits_.size(); }
  // Edge fits and early checks run so far.
  size_t fits_run() const { return fits_run_; }

 private:
  struct MagRecord {
    int64_t t;
    Eigen::Vector3d raw;
  };
  struct GyroRecord {
    int64_t t;
    Eigen::Vector3d w;
  };
  struct Edge {
    int64_t t;
    bool audio_on;
    double level_before;
    double volume;
    bool skip = false;
    bool early_checked = false;
  };
  struct Evidence {
    int64_t t;
    bool audio_on;
    double volume;
    Eigen::Vector3d offset_ut;
    double sigma_ut;
    double tau_s;
  };
  struct Profile {
    std::vector<Evidence> evidence;  // the newest max_edges; empty for a restored model
    domain::InterferenceModel model;
    int64_t last_used_ns = 0;
  };
  // A fit that fell due: the edge's window ends at end_ns; early: the check
  // early_check_s in, else the edge's full fit.
  struct FitJob {
    std::string device;
    uint64_t generation;  // of the device's entry: one evicted and admitted again is another
    Edge edge;
    int64_t end_ns;
    bool early;
    Eigen::Vector3d gyro_bias;  // as known when it fell due
  };
  struct Device {
    std::deque<MagRecord> mag;
    std::deque<GyroRecord> gyro;
    Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero();
    double volume = 0.0;
    domain::InterferenceLevel level;
    domain::InterferenceModel model;
    uint32_t version = 0;
    std::optional<msg::InterferenceModel> last;  // the newest publication
    std::optional<Edge> pending;
    int64_t last_edge_ns = INT64_MIN;
    // Identified models, one per music player, call profile... (the newest
    // max_profiles), and the one in force (-1: none).
    std::vector<Profile> profiles;
    int active = -1;
    std::vector<Evidence> unmatched;  // edges no profile explains yet (the newest max_edges)
    int64_t last_mag_ns = INT64_MIN;
    int64_t last_imu_ns = INT64_MIN;
    int64_t last_seen_ns = 0;
    std::deque<int64_t> waiting_from;  // window starts of this device's waiting fits, oldest first
    uint64_t generation = 0;
  };

  Device* device(const std::string& id, int64_t now_ns);
  bool plausible(int64_t sample_ns, int64_t now_ns) const;
  void start_edge(const std::string& id, Device& d, int64_t t, bool audio_on);
  void advance_edge(const std::string& id, Device& d, int64_t newest_ns, bool cut);
  domain::EdgeWindow window(const Device& d, const Edge& e, int64_t end_ns, const Eigen::Vector3d& gyro_bias) const;
  // Why a fit is not evidence (nullptr when it is).
  const char* check_fit(const domain::EdgeFit& f) const;
  // A fit that fell due: run now if the budget allows and none waits, else wait.
  void submit(const std::string& id, Device& d, const Edge& e, int64_t end_ns, bool early);
  // Waiting fits, oldest first, while the budget allows.
  void run_waiting();
  void run(Device& d, const FitJob& job);
  void full_fit(Device& d, const FitJob& job);
  void early_check(Device& d, const FitJob& job);
  void add_evidence(const std::string& id, Device& d, const Edge& e, const domain::EdgeFit& f);
  // The profile an edge's offset agrees with best (-1: none).
  int matching_profile(const Device& d, const Evidence& e) const;
  // session: the edge that started the session now playing, whose own offset is applied for its rest.
  void activate(const std::string& id, Device& d, int profile, int64_t sample_ns, const std::string& reason,
                const Evidence* session = nullptr);
  // The model the evidence gives, and whether every piece agrees with it.
  bool combine(const std::vector<Evidence>& ev, domain::InterferenceModel* m) const;
  double tolerance_ut(const domain::InterferenceModel& m, const Evidence& e) const;
  void publish(const std::string& id, Device& d, int64_t sample_ns, const std::string& reason);
  // Stops applying the model in force (it stays in the library) and publishes UNKNOWN.
  void withdraw(const std::string& id, Device& d, int64_t sample_ns, const std::string& reason);
  void trim(Device& d, int64_t newest_ns);
  // The oldest sample time a device must keep for its edge windows (the edge
  // followed, waiting fits, the next edge), window_clock_ns the
  // magnetometer's newest, bounded behind newest_ns, the stream's own.
  int64_t keep_from(const Device& d, int64_t window_clock_ns, int64_t newest_ns) const;

  StageOptions o_;
  Reject reject_;
  std::map<std::string, Device> devices_;
  std::vector<msg::InterferenceModel> out_;
  int64_t now_ns_ = 0;
  std::deque<FitJob> fits_;  // waiting for the budget, in the order they fell due
  double fit_tokens_ = o_.fit_burst;
  size_t fits_run_ = 0;
  uint64_t generations_ = 0;
  bool superseded_ = false;  // the fit running is of an edge a newer audio start followed
};

}  // namespace earmag::interference
