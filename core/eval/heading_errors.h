// Heading error statistics against ground truth, the way the evaluation
// protocol defines them (../shared/design/evaluation-protocol.md).
//
// Truth arrives as a time series per entity (a bud, or "<user>/head");
// estimates are matched to the truth interpolated at their sample time
// (circularly, never across a gap longer than max_gap_ns). A truth sample may
// be marked unscored (GroundTruth.unscored: the protocol does not score that
// moment); match() says whether the truth an estimate is matched to is scored,
// i.e. whether every truth sample it is interpolated from is. Errors are the
// smallest signed angle estimate − truth. Only samples after a start time
// count (e.g. the first committed calibration); every counted sample also
// feeds the silent-error share: error > 10° while the estimate said valid.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace earmag::eval {

struct ErrorSummary {
  uint64_t samples = 0;        // estimates matched to truth after the start
  uint64_t valid = 0;          // of those, marked valid
  double mean_abs_deg = 0;     // over valid samples
  double rmse_deg = 0;
  double p95_deg = 0;           // nearest rank: the ceil(0.95 n)-th smallest |error|
  double max_deg = 0;
  double silent_error_fraction = 0;  // valid and |error| > 10°, over all counted samples
};

// The truth at one instant: interpolated heading (degrees, [0, 360)) and
// whether the protocol scores it.
struct TruthMatch {
  double heading_deg = 0;
  bool scored = true;
};

class TruthSeries {
 public:
  explicit TruthSeries(int64_t max_gap_ns = 200'000'000) : max_gap_ns_(max_gap_ns) {}
  // Samples must come in increasing time per entity; others are ignored.
  void add(int64_t t_ns, double heading_deg, bool scored = true);
  void reserve(size_t n) { points_.reserve(n); }
  size_t size() const { return points_.size(); }
  std::optional<double> at(int64_t t_ns) const;  // interpolated heading, degrees
  // The truth at t_ns; scored only if both bracketing samples (or the sample
  // at exactly t_ns) are scored. nullopt outside the series or across a gap.
  std::optional<TruthMatch> match(int64_t t_ns) const;
  void forget_before(int64_t t_ns);

 private:
  struct Point {
    int64_t t_ns;
    double heading_deg;
    bool scored;
  };
  int64_t max_gap_ns_;
  std::vector<Point> points_;
};

class ErrorAccumulator {
 public:
  // Samples before start_ns are not counted (start when the first calibration commits).
  void set_start(int64_t start_ns) { start_ns_ = start_ns; }
  bool started() const { return start_ns_.has_value(); }
  void add(int64_t t_ns, double error_deg, bool valid);
  ErrorSummary summary() const;

 private:
  std::optional<int64_t> start_ns_;
  std::vector<double> abs_valid_;
  uint64_t samples_ = 0;
  uint64_t silent_ = 0;
};

}  // namespace earmag::eval
