// How one bud's hard-iron offset changes during a run: calibration drift.
//
// Why: a calibration that was right stops being right (paper §IV-C: "a
// number of factors can invalidate the calibration"); the drift monitor must
// notice. Three shapes cover what happens to earbuds: a jump that stays (the
// buds go into the charging case, whose magnets re-magnetise them, and come
// back: optionally with no packets while in the case), a creep (a slow ramp
// that stays) and a magnet near the head (a step that goes away again: one
// bud in an anomaly). Each change is a vector in the bud frame, given or of
// a given size in a random direction. offset_ut(t) is the sum of all
// changes at t; the ground truth reports it inside the bud's offset.
#pragma once

#include "sim/rng.h"
#include "sim/scenario.h"

#include <Eigen/Core>

#include <vector>

namespace earmag::sim {

class DriftTimeline {
 public:
  struct Change {
    DriftKind kind;
    double start_s;
    double duration_s;
    Eigen::Vector3d offset_ut;
    double gap_s;
  };

  DriftTimeline() = default;
  // The events of `events` that apply to `side` (kLeft or kRight), with
  // time_fraction resolved against duration_s and random directions drawn
  // from rng (one draw per event, applying or not, so sides are independent).
  DriftTimeline(const std::vector<DriftEvent>& events, DriftDevice side, double duration_s, Rng rng);

  Eigen::Vector3d offset_ut(double t_s) const;
  // True while the bud is in its case (the gap before a jump): no packets.
  bool in_case(double t_s) const;
  const std::vector<Change>& changes() const { return changes_; }

 private:
  std::vector<Change> changes_;
};

// A uniformly distributed unit vector.
Eigen::Vector3d random_unit_vector(Rng& rng);

}  // namespace earmag::sim
