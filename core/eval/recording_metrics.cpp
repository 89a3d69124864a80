#include "eval/recording_metrics.h"

#include "earmag/messages.hpp"
#include "earmag/domain/heading_math.h"
#include "earmag/domain/ids.h"
#include "msgs/message_json.h"

#include <algorithm>
#include <cmath>
#include <set>

namespace earmag::eval {
namespace {

TruthSeries series_of(const std::vector<TruthSample>* samples, int64_t max_gap_ns) {
  TruthSeries s(max_gap_ns);
  if (samples == nullptr) return s;
  s.reserve(samples->size());
  for (const TruthSample& t : *samples) s.add(t.t_ns, t.heading_deg, t.scored);
  return s;
}

template <typename Map>
const typename Map::mapped_type* find_or_null(const Map& m, const std::string& key) {
  const auto it = m.find(key);
  return it == m.end() ? nullptr : &it->second;
}

std::optional<int64_t> first_commit(const DeviceData& d) {
  std::optional<int64_t> first;
  for (const CalibrationEvent& c : d.calibrations)
    if (c.state == msg::CALIBRATION_COMMITTED && (!first || c.t_ns < *first)) first = c.t_ns;
  return first;
}

std::optional<int64_t> first_valid(const std::vector<EstimateSample>& estimates) {
  std::optional<int64_t> first;
  for (const EstimateSample& e : estimates)
    if (e.valid && std::isfinite(e.heading_deg) && (!first || e.t_ns < *first)) first = e.t_ns;
  return first;
}

std::optional<int64_t> earliest(std::optional<int64_t> a, std::optional<int64_t> b) {
  if (!a) return b;
  if (!b) return a;
  return std::min(*a, *b);
}

uint64_t count_at_or_before(const std::vector<int64_t>& sorted, int64_t t) {
  return static_cast<uint64_t>(std::upper_bound(sorted.begin(), sorted.end(), t) - sorted.begin());
}

// The accumulators of one entity: the pipeline over counted samples, and over
// samples after each k-th reference.
struct Scorer {
  std::optional<int64_t> start;
  ErrorAccumulator main, streaming, quiet;
  std::map<int, ErrorAccumulator> after;

  Scorer(std::optional<int64_t> start_ns, const std::vector<int>& ks, const std::vector<int64_t>& accepted)
      : start(start_ns) {
    if (start) {
      main.set_start(*start);
      streaming.set_start(*start);
      quiet.set_start(*start);
    }
    for (int k : ks) {
      ErrorAccumulator& a = after[k];
      // After the k-th reference: strictly later sample times.
      if (k >= 1 && accepted.size() >= static_cast<size_t>(k)) a.set_start(accepted[static_cast<size_t>(k - 1)] + 1);
    }
  }
  bool counts(int64_t t_ns) const { return start && t_ns >= *start; }
};

// Whether a bud streamed at a time: the radio/audio flags of the raw/mag
// batch its newest sample at or before that time came in (for a user, any of its buds).
class StreamingState {
 public:
  void add(const std::vector<MagSample>& mag) { buds_.push_back(&mag); }
  bool at(int64_t t_ns) const {
    for (const auto* mag : buds_) {
      auto it = std::upper_bound(mag->begin(), mag->end(), t_ns,
                                 [](int64_t t, const MagSample& s) { return t < s.t_ns; });
      if (it != mag->begin() && (it - 1)->streaming) return true;
    }
    return false;
  }

 private:
  std::vector<const std::vector<MagSample>*> buds_;
};

void score_estimates(const std::vector<EstimateSample>& estimates, const TruthSeries& truth,
                     const StreamingState& streaming, Scorer& scorer, bool keep_trace, EntityMetrics& m) {
  if (keep_trace) m.trace.estimates.reserve(estimates.size());
  for (const EstimateSample& e : estimates) {
    const auto t = truth.match(e.t_ns);
    const bool after_start = scorer.counts(e.t_ns);
    if (!t) {
      if (after_start) ++m.unmatched;
      continue;
    }
    // An invalid heading enters only the counts, so its value (maybe none) does not matter.
    const double err = std::isfinite(e.heading_deg) ? domain::angle_diff_deg(e.heading_deg, t->heading_deg) : 0.0;
    const bool counted = after_start && t->scored;
    if (keep_trace)
      m.trace.estimates.push_back({e.t_ns, static_cast<float>(e.heading_deg), static_cast<float>(t->heading_deg),
                                   e.valid, counted});
    if (!t->scored) {
      if (after_start) ++m.unscored;
      continue;
    }
    scorer.main.add(e.t_ns, err, e.valid);
    (streaming.at(e.t_ns) ? scorer.streaming : scorer.quiet).add(e.t_ns, err, e.valid);
    for (auto& [k, a] : scorer.after) a.add(e.t_ns, err, e.valid);
    // A fused heading carries no reason; its valid_fraction says it all.
    if (counted && !e.valid && !m.fused)
      ++m.invalid_reasons[msgs::name_of(static_cast<msg::HeadingInvalidReason>(e.invalid_reason))];
  }
}

// after_start: the after-k accumulators' starts (by k), for the oracle on the same samples.
void score_baselines(const std::vector<BaselineSample>& baselines, const TruthSeries& truth,
                     std::optional<int64_t> start, const std::map<int, std::optional<int64_t>>& after_start,
                     bool keep_trace, EntityMetrics& m) {
  ErrorAccumulator uncal, oracle, compass;
  std::map<int, ErrorAccumulator> oracle_after;
  for (const auto& [k, s] : after_start)
    if (s) oracle_after[k].set_start(*s);
  if (start) {
    uncal.set_start(*start);
    oracle.set_start(*start);
    compass.set_start(*start);
  }
  for (const BaselineSample& b : baselines) {
    if (!start || b.t_ns < *start) continue;
    const auto t = truth.match(b.t_ns);
    if (!t || !t->scored) continue;
    if (std::isfinite(b.uncalibrated_deg)) {
      const double e = domain::angle_diff_deg(b.uncalibrated_deg, t->heading_deg);
      uncal.add(b.t_ns, e, true);
      if (keep_trace) m.trace.uncalibrated_abs_error.emplace_back(b.t_ns, static_cast<float>(std::abs(e)));
    }
    if (std::isfinite(b.oracle_deg)) {
      const double e = domain::angle_diff_deg(b.oracle_deg, t->heading_deg);
      oracle.add(b.t_ns, e, true);
      for (auto& [k, a] : oracle_after) a.add(b.t_ns, e, true);
      if (keep_trace) m.trace.oracle_abs_error.emplace_back(b.t_ns, static_cast<float>(std::abs(e)));
    }
    if (std::isfinite(b.compass_oracle_deg))
      compass.add(b.t_ns, domain::angle_diff_deg(b.compass_oracle_deg, t->heading_deg), true);
  }
  m.uncalibrated = stats_of(uncal.summary());
  m.oracle = stats_of(oracle.summary());
  m.compass_oracle = stats_of(compass.summary());
  for (const auto& [k, s] : after_start)
    m.after_k_oracle_rmse_deg[k] = s ? stats_of(oracle_after.at(k).summary()).rmse_deg : std::nullopt;
}

// Where each after-k accumulator starts: strictly after the k-th reference.
std::map<int, std::optional<int64_t>> after_starts(const std::vector<int>& ks, const std::vector<int64_t>& accepted) {
  std::map<int, std::optional<int64_t>> s;
  for (int k : ks)
    s[k] = k >= 1 && accepted.size() >= static_cast<size_t>(k) ? std::optional<int64_t>(accepted[static_cast<size_t>(k - 1)] + 1)
                                                               : std::nullopt;
  return s;
}

void finish(const Scorer& s, const std::vector<int>& ks, std::optional<int64_t> commit, std::optional<int64_t> valid,
            const std::vector<int64_t>& accepted, std::optional<int64_t> t0, EntityMetrics& m) {
  m.first_commit_ns = commit;
  if (commit && t0) m.first_commit_s = static_cast<double>(*commit - *t0) * 1e-9;
  m.first_valid_ns = valid;
  if (valid && t0) m.first_valid_s = static_cast<double>(*valid - *t0) * 1e-9;
  if (valid) m.refs_to_first_valid = count_at_or_before(accepted, *valid);
  m.errors = stats_of(s.main.summary());
  m.streaming = stats_of(s.streaming.summary());
  m.quiet = stats_of(s.quiet.summary());
  for (int k : ks) {
    const ErrorAccumulator& a = s.after.at(k);
    m.after_k_rmse_deg[k] = a.started() ? stats_of(a.summary()).rmse_deg : std::nullopt;
  }
}

std::vector<int64_t> accepted_times(const DeviceData& d) {
  std::vector<int64_t> t;
  for (const ReferenceEvent& r : d.references)
    if (r.accepted) t.push_back(r.t_ns);
  return t;  // references are sorted by sample time
}

// What the recording is, before any scoring.
RecordingMetrics recording_facts(const RecordingData& data, const EvalOptions& options) {
  RecordingMetrics r;
  r.recording = data.name;
  r.damage = data.damage;
  r.messages = data.messages;
  r.ignored_messages = data.ignored_messages;
  r.decoded = data.decoded;
  r.undecodable = data.undecodable;
  r.warnings = data.warnings;
  r.rejected_truth = data.rejected_truth;
  r.k = options.k;
  r.t0_ns = data.first_truth_ns;
  r.has_truth = !data.truth.empty();
  return r;
}

// Every device the pipeline said something about, and every bud with truth.
std::set<std::string> devices_to_score(const RecordingData& data) {
  std::set<std::string> ids;
  for (const auto& [id, d] : data.devices)
    if (!d.headings.empty() || !d.calibrations.empty() || !d.references.empty() || d.rejected_headings > 0)
      ids.insert(id);
  for (const auto& [id, t] : data.truth)
    if (domain::is_valid_device_id(id)) ids.insert(id);  // not "<user>/head" or other entities
  return ids;
}

// A user is scored when it has fused headings, or its buds have headings and it has head truth.
bool user_is_scored(const std::string& user, const std::vector<std::string>& bud_ids, const RecordingData& data,
                    const std::map<std::string, EntityMetrics>& devices) {
  if (data.users.count(user) != 0) return true;
  if (data.truth.count(user + "/head") == 0) return false;
  return std::any_of(bud_ids.begin(), bud_ids.end(), [&](const std::string& id) { return devices.at(id).estimates > 0; });
}

// Each bud's series, kept for its user's fused baselines.
struct BudSeries {
  std::map<std::string, std::vector<BaselineSample>> baselines;
  std::map<std::string, TruthSeries> truth;
};

void count_references(const DeviceData& d, EntityMetrics& m) {
  for (const ReferenceEvent& ref : d.references)
    ++m.references[ref.accepted ? std::string("accepted")
                                : std::string(msgs::name_of(static_cast<msg::RejectReason>(ref.reason)))];
}

void score_device(const std::string& id, const RecordingData& data, const EvalOptions& options,
                  std::optional<int64_t> t0, EntityMetrics& m, BudSeries& series) {
  const DeviceData empty_device;
  const DeviceData* found = find_or_null(data.devices, id);
  const DeviceData& d = found != nullptr ? *found : empty_device;
  const auto* truth_samples = find_or_null(data.truth, id);
  const TruthSeries& truth =
      series.truth.emplace(id, series_of(truth_samples, options.max_truth_gap_ns)).first->second;
  m.id = id;
  m.estimates = d.headings.size();
  m.rejected_headings = d.rejected_headings;
  const std::optional<int64_t> commit = first_commit(d);
  const std::optional<int64_t> valid = first_valid(d.headings);
  const std::optional<int64_t> start = earliest(commit, valid);
  const std::vector<int64_t> accepted = accepted_times(d);
  if (commit) m.refs_to_first = count_at_or_before(accepted, *commit);
  count_references(d, m);
  Scorer scorer(start, options.k, accepted);
  StreamingState streaming;
  streaming.add(d.mag);
  score_estimates(d.headings, truth, streaming, scorer, options.keep_traces, m);
  finish(scorer, options.k, commit, valid, accepted, t0, m);
  const std::vector<TruthSample> no_truth;
  auto& b = series.baselines[id] =
      device_baselines(d.mag, d.imu, truth_samples ? *truth_samples : no_truth, options.baselines);
  score_baselines(b, truth, start, after_starts(options.k, accepted), options.keep_traces, m);
}

// What a user's fused heading is scored with, from its buds.
struct UserBuds {
  std::optional<int64_t> commit;            // the earliest of the buds' first commits
  std::optional<uint64_t> refs_to_first;    // the fewest of the buds'
  StreamingState streaming;
  std::vector<int64_t> accepted;            // each accepted candidate at its earliest acceptance, sorted
  std::vector<BudBaseline> buds;
};

UserBuds user_buds(const std::string& user, const RecordingData& data,
                   const std::map<std::string, EntityMetrics>& devices, const BudSeries& series) {
  UserBuds u;
  std::map<uint64_t, int64_t> candidates;  // accepted candidate -> earliest acceptance
  for (const auto& [id, dm] : devices) {
    if (user_of(id) != user) continue;
    u.commit = earliest(u.commit, dm.first_commit_ns);
    if (dm.refs_to_first && (!u.refs_to_first || *dm.refs_to_first < *u.refs_to_first))
      u.refs_to_first = dm.refs_to_first;
    if (const DeviceData* d = find_or_null(data.devices, id)) {
      u.streaming.add(d->mag);
      for (const ReferenceEvent& ref : d->references) {
        if (!ref.accepted) continue;
        auto [it, fresh] = candidates.emplace(ref.candidate_id, ref.t_ns);
        if (!fresh) it->second = std::min(it->second, ref.t_ns);
      }
    }
    u.buds.push_back(BudBaseline{&series.baselines.at(id), &series.truth.at(id)});
  }
  for (const auto& [c, t] : candidates) u.accepted.push_back(t);
  std::sort(u.accepted.begin(), u.accepted.end());
  return u;
}

void score_user(const std::string& user, const RecordingData& data, const EvalOptions& options,
                const RecordingMetrics& r, const BudSeries& series, EntityMetrics& m) {
  m.id = user;
  m.fused = true;
  const UserData* u = find_or_null(data.users, user);
  const std::vector<EstimateSample> none;
  const std::vector<EstimateSample>& fused = u != nullptr ? u->fused : none;
  m.estimates = fused.size();
  m.rejected_headings = u != nullptr ? u->rejected_headings : 0;
  const TruthSeries head = series_of(find_or_null(data.truth, user + "/head"), options.max_truth_gap_ns);

  UserBuds buds = user_buds(user, data, r.devices, series);
  m.refs_to_first = buds.refs_to_first;
  m.references["accepted"] = buds.accepted.size();
  const std::optional<int64_t> valid = first_valid(fused);
  const std::optional<int64_t> start = earliest(buds.commit, valid);
  Scorer scorer(start, options.k, buds.accepted);
  score_estimates(fused, head, buds.streaming, scorer, options.keep_traces, m);
  finish(scorer, options.k, buds.commit, valid, buds.accepted, r.t0_ns, m);
  score_baselines(fused_baselines(buds.buds, head, options.baselines), head, start,
                  after_starts(options.k, buds.accepted), options.keep_traces, m);
}

}  // namespace

Stats stats_of(const ErrorSummary& s) {
  Stats out;
  out.samples = s.samples;
  out.valid = s.valid;
  if (s.samples > 0) {
    out.valid_fraction = static_cast<double>(s.valid) / static_cast<double>(s.samples);
    out.silent_error_fraction = s.silent_error_fraction;
  }
  if (s.valid > 0) {
    out.rmse_deg = s.rmse_deg;
    out.mean_abs_deg = s.mean_abs_deg;
    out.p95_deg = s.p95_deg;
    out.max_deg = s.max_deg;
  }
  return out;
}

std::optional<double> EntityMetrics::oracle_ratio() const {
  if (!errors.rmse_deg || !oracle.rmse_deg || *oracle.rmse_deg < 1e-6) return std::nullopt;
  return *errors.rmse_deg / *oracle.rmse_deg;
}

std::optional<double> EntityMetrics::filter_gain() const {
  if (!compass_oracle.rmse_deg || !oracle.rmse_deg || *oracle.rmse_deg < 1e-6) return std::nullopt;
  return *compass_oracle.rmse_deg / *oracle.rmse_deg;
}

uint64_t RecordingMetrics::counted_samples() const {
  uint64_t n = 0;
  for (const auto& [id, m] : devices) n += m.errors.samples;
  for (const auto& [id, m] : fused) n += m.errors.samples;
  return n;
}

std::string RecordingMetrics::nothing_to_score() const {
  if (counted_samples() > 0) return "";
  if (!has_truth) return "the recording has no ground truth (topic 'truth')";
  uint64_t estimates = 0;
  bool committed = false;
  for (const auto* group : {&devices, &fused})
    for (const auto& [id, m] : *group) {
      estimates += m.estimates;
      committed = committed || m.calibrated();
    }
  if (estimates == 0)
    return "the recording has no headings (topics 'heading', 'heading/fused'): evaluate a recording of a "
           "pipeline's outputs, not only its inputs";
  if (!committed) return "no device committed a calibration or marked a heading valid, so no heading sample counts";
  return "no heading after the first committed calibration or valid heading matched scored ground truth";
}

// User by user: a user's fused scores need only its own buds' series, so only
// one user's are held at a time (an hour of 100 users' baselines would not be).
RecordingMetrics compute_metrics(const RecordingData& data, const EvalOptions& options) {
  RecordingMetrics r = recording_facts(data, options);
  std::map<std::string, std::vector<std::string>> buds_of;  // user -> device ids
  for (const std::string& id : devices_to_score(data)) buds_of[user_of(id)].push_back(id);
  for (const auto& [user, unused] : data.users) buds_of.emplace(user, std::vector<std::string>{});
  for (const auto& [user, ids] : buds_of) {
    BudSeries series;
    for (const std::string& id : ids) score_device(id, data, options, r.t0_ns, r.devices[id], series);
    if (user_is_scored(user, ids, data, r.devices)) score_user(user, data, options, r, series, r.fused[user]);
  }
  return r;
}

Result<RecordingMetrics> evaluate(const mcap::Reader& reader, const EvalOptions& options) {
  Result<RecordingData> data = load_recording(reader);
  if (!data) return data.error();
  return compute_metrics(*data, options);
}

Result<RecordingMetrics> evaluate_file(const std::string& path, const EvalOptions& options) {
  auto reader = mcap::Reader::open(path, options.recover ? mcap::ReadOptions::recovering()
                                                         : mcap::ReadOptions::strict());
  if (!reader) return reader.error();
  return evaluate(*reader, options);
}

}  // namespace earmag::eval
