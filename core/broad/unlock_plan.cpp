#include "broad/unlock_plan.h"

#include "broad/frames.h"
#include "broad/protocol.h"
#include "sim/rng.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <utility>

namespace earmag::broad {
namespace {

constexpr int64_t kHalfWindowNs = static_cast<int64_t>(protocol::kWindowS * 0.5e9);

int64_t to_ns(double s) { return std::llround(s * 1e9); }

const int64_t kMaxRowGapNs = to_ns(protocol::kMaxRowGapS);

// Running counts over rows, so "does any row in [a, b] fail" is O(1).
class Prefix {
 public:
  template <class Bad>
  Prefix(size_t n, Bad bad) : sum_(n + 1, 0) {
    for (size_t i = 0; i < n; ++i) sum_[i + 1] = sum_[i] + (bad(i) ? 1 : 0);
  }
  bool none(size_t a, size_t b) const { return sum_[b + 1] == sum_[a]; }  // rows a..b inclusive

 private:
  std::vector<uint32_t> sum_;
};

double circular_mean_deg(const std::vector<TrialRow>& rows, size_t a, size_t b) {
  double s = 0, c = 0;
  for (size_t i = a; i <= b; ++i) {
    const double h = heading_deg(rows[i].q_truth) / kDegPerRad;
    s += std::sin(h);
    c += std::cos(h);
  }
  return wrap360(std::atan2(s, c) * kDegPerRad);
}

// Which slots are bad and of which kind: exact counts, seeded order.
std::vector<UnlockKind> plan_kinds(size_t n, double share, uint64_t seed) {
  sim::Rng rng(seed, "broad/unlock-kinds");
  std::vector<size_t> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = i;
  for (size_t i = n; i > 1; --i) std::swap(order[i - 1], order[rng.index(i)]);
  std::array<UnlockKind, 3> bad = {UnlockKind::kLandscape, UnlockKind::kAnomaly, UnlockKind::kHeadTurn};
  for (size_t i = bad.size(); i > 1; --i) std::swap(bad[i - 1], bad[rng.index(i)]);
  const size_t n_bad = std::min(n, static_cast<size_t>(std::llround(share * static_cast<double>(n))));
  std::vector<UnlockKind> kinds(n, UnlockKind::kGood);
  size_t k = 0;
  for (size_t j = 0; j < bad.size(); ++j) {
    const size_t count = n_bad / 3 + (j < n_bad % 3 ? 1 : 0);
    for (size_t c = 0; c < count; ++c) kinds[order[k++]] = bad[j];
  }
  return kinds;
}

// The row facts the search asks about any window, each an O(1) question.
struct RowChecks {
  std::vector<int64_t> t;  // row times, ns
  Prefix not_still, no_truth, gap;

  RowChecks(const std::vector<TrialRow>& rows, std::vector<int64_t> times)
      : t(std::move(times)),
        not_still(rows.size(),
                  [&](size_t i) {
                    return !rows[i].has_truth || !(rows[i].gyr_radps.norm() < protocol::kStillGyroRadps);
                  }),
        no_truth(rows.size(), [&](size_t i) { return !rows[i].has_truth; }),
        gap(rows.size(), [&](size_t i) { return i > 0 && t[i] - t[i - 1] > kMaxRowGapNs; }) {}
};

// Slots whose interval [slot, slot + every) overlaps the data and leaves
// room for a window before the data end.
std::vector<Slot> plan_slots(const std::vector<TrialRow>& rows, const ImportOptions& o) {
  std::vector<Slot> slots;
  const double first_t = rows.front().t_s, last_t = rows.back().t_s;
  for (int64_t k = 0;; ++k) {
    const double s = o.first_s + static_cast<double>(k) * o.every_s;
    if (s + protocol::kWindowS * 0.5 > last_t) break;
    if (s + o.every_s > first_t) slots.push_back({s, UnlockKind::kGood, -1});
  }
  return slots;
}

// One slot's phone draws. One statement per draw, the same four for every
// slot: the order of the draws is part of the output.
struct PhoneDraws {
  double heading_noise, field_noise, tilt, side;
};

PhoneDraws draw_phone(sim::Rng& phone, const ImportOptions& o) {
  PhoneDraws d{};
  d.heading_noise = phone.normal(o.phone_noise_deg);
  d.field_noise = phone.normal(protocol::kFieldNoiseUt);
  d.tilt = phone.uniform(protocol::kPhoneTiltMinDeg, protocol::kPhoneTiltMaxDeg);
  d.side = phone.sign();
  return d;
}

// An unlock instant's window: rows first..last inclusive.
struct Window {
  size_t row, first, last;
  int64_t t_ns, start_ns, end_ns;
};

// The first row instant in [slot, slot + every) whose window qualifies for
// the kind (the header's rules), or none.
std::optional<Window> find_window(const std::vector<TrialRow>& rows, const RowChecks& rc, double slot_t_s,
                                  double every_s, bool turn, int64_t previous_end) {
  const std::vector<int64_t>& t = rc.t;
  const size_t n = t.size();
  const int64_t slot_ns = to_ns(slot_t_s);
  const int64_t next_ns = to_ns(slot_t_s + every_s);
  size_t c = static_cast<size_t>(std::lower_bound(t.begin(), t.end(), slot_ns) - t.begin());
  for (; c < n && t[c] < next_ns; ++c) {
    const int64_t start = t[c] - kHalfWindowNs, end = t[c] + kHalfWindowNs;
    if (start <= previous_end || start < t.front() || end > t.back()) continue;
    const size_t a = static_cast<size_t>(std::lower_bound(t.begin(), t.end(), start) - t.begin());
    const size_t b = static_cast<size_t>(std::upper_bound(t.begin(), t.end(), end) - t.begin()) - 1;
    // A hole at either edge or inside: rows a..b+1 spaced within the limit.
    if (!rc.gap.none(a, std::min(b + 1, n - 1))) continue;
    const bool ok = turn ? rows[c].gyr_radps.norm() >= protocol::kTurnGyroRadps && rc.no_truth.none(a, b)
                         : rc.not_still.none(a, b);
    if (ok) return Window{c, a, b, t[c], start, end};
  }
  return std::nullopt;
}

// What the phone reports at an unlock in window w of slot k.
Unlock make_unlock(const std::vector<TrialRow>& rows, size_t k, UnlockKind kind, const Window& w,
                   const PhoneDraws& d, double median_field_ut) {
  const bool turn = kind == UnlockKind::kHeadTurn;
  Unlock u;
  u.slot = k;
  u.kind = kind;
  u.row = w.row;
  u.first_row = w.first;
  u.last_row = w.last;
  u.t_ns = w.t_ns;
  u.window_start_ns = w.start_ns;
  u.window_end_ns = w.end_ns;
  u.truth_heading_deg = turn ? heading_deg(rows[w.first].q_truth) : circular_mean_deg(rows, w.first, w.last);
  u.facing_deg = wrap360(u.truth_heading_deg + d.heading_noise);
  u.landscape_sign = d.side;
  u.phone_heading_deg = kind == UnlockKind::kLandscape ? wrap360(u.facing_deg + 90.0 * d.side) : u.facing_deg;
  u.phone_field_ut = median_field_ut + d.field_noise;
  if (kind == UnlockKind::kAnomaly) u.phone_field_ut *= protocol::kAnomalyFieldFactor;
  u.tilt_deg = d.tilt;
  for (size_t i = w.first; i <= w.last; ++i)
    u.max_gyro_radps = std::max(u.max_gyro_radps, rows[i].gyr_radps.norm());
  return u;
}

}  // namespace

const char* kind_name(UnlockKind k) {
  switch (k) {
    case UnlockKind::kGood: return "good";
    case UnlockKind::kLandscape: return "landscape";
    case UnlockKind::kAnomaly: return "anomaly";
    case UnlockKind::kHeadTurn: return "head-turn";
  }
  return "?";
}

int64_t row_ns(const TrialRow& r) { return to_ns(r.t_s); }

UnlockPlan plan_unlocks(const Trial& trial, const ImportOptions& o, double median_field_ut) {
  UnlockPlan plan;
  const auto& rows = trial.rows;
  if (rows.empty()) return plan;
  std::vector<int64_t> t(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) t[i] = row_ns(rows[i]);
  const RowChecks checks(rows, std::move(t));
  plan.slots = plan_slots(rows, o);
  const std::vector<UnlockKind> kinds = plan_kinds(plan.slots.size(), o.bad_phone, o.seed);

  sim::Rng phone(o.seed, "broad/phone");
  int64_t previous_end = INT64_MIN;
  for (size_t k = 0; k < plan.slots.size(); ++k) {
    Slot& slot = plan.slots[k];
    slot.kind = kinds[k];
    const PhoneDraws draws = draw_phone(phone, o);
    const bool turn = slot.kind == UnlockKind::kHeadTurn;
    const auto w = find_window(rows, checks, slot.t_s, o.every_s, turn, previous_end);
    if (!w) continue;
    slot.unlock = static_cast<int>(plan.unlocks.size());
    plan.unlocks.push_back(make_unlock(rows, k, slot.kind, *w, draws, median_field_ut));
    previous_end = w->end_ns;
  }
  return plan;
}

}  // namespace earmag::broad
