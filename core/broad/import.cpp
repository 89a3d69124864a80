#include "broad/import.h"

#include "broad/phone_streams.h"
#include "recording/recording_writer.h"

#include <algorithm>
#include <cstdarg>
#include <cstdio>

namespace earmag::broad {
namespace {

__attribute__((format(printf, 2, 3))) void add(std::string* out, const char* fmt, ...) {
  char buf[512];
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, args);
  va_end(args);
  *out += buf;
}

double percent(double share) { return 100.0 * share; }

}  // namespace

std::vector<OutMessage> build_recording(const Trial& trial, const ImportOptions& o, ImportSummary* summary) {
  ImportSummary& s = *summary;
  s.trial = trial.name;
  s.options = o;
  s.stats = trial_stats(trial);
  s.plan = plan_unlocks(trial, o, s.stats.median_field_ut);
  std::vector<OutMessage> out;
  s.earbud = append_earbud_streams(trial, o, s.stats.period_s, &out);
  s.truth = append_truth_stream(trial, o, s.stats.period_s, &out);
  append_phone_streams(s.plan, o, s.stats.inclination_deg, &out);
  // Stable: at equal log times the order above (bud, truth, phone) is kept,
  // so the recording does not depend on the sort's implementation.
  std::stable_sort(out.begin(), out.end(),
                   [](const OutMessage& a, const OutMessage& b) { return a.log_time_ns < b.log_time_ns; });
  s.messages = out.size();
  s.per_topic.clear();
  for (const OutMessage& m : out) ++s.per_topic[m.topic];
  return out;
}

Result<ImportSummary> import_trial(const Trial& trial, const ImportOptions& o, const std::string& out_path) {
  ImportSummary summary;
  const std::vector<OutMessage> messages = build_recording(trial, o, &summary);
  auto w = recording::RecordingWriter::open(out_path, "earmag import broad");
  if (!w) return w.error();
  for (const OutMessage& m : messages) {
    const auto t = static_cast<uint64_t>(m.log_time_ns);
    if (Status st = w->write(m.topic, m.type_name, t, t, m.cdr); !st) return st.error();
  }
  if (Status st = w->close(); !st) return st.error();
  summary.out_path = out_path;
  return summary;
}

std::string format_summary(const ImportSummary& s) {
  const ImportOptions& o = s.options;
  const TrialStats& t = s.stats;
  std::string out;
  add(&out, "earmag import broad: %s -> %s\n", s.trial.c_str(), s.out_path.empty() ? "(not written)" : s.out_path.c_str());
  add(&out, "  trial     %zu samples, %.2f s at %.2f Hz; ground truth on %.1f %% of rows (%zu dropouts)\n", t.rows,
      t.duration_s, t.period_s > 0 ? 1.0 / t.period_s : 0.0,
      percent(static_cast<double>(t.truth_rows) / static_cast<double>(std::max<size_t>(t.rows, 1))), t.dropouts);
  add(&out, "  motion    moving %.1f %% of rows; scored (moving, x within 45 deg of horizontal) %.1f %%\n",
      percent(t.moving_share), percent(t.scored_share));
  add(&out, "  earbud    %s: raw = diag(%.4f, %.4f, %.4f) mag + (%.2f, %.2f, %.2f) uT; %zu samples per packet, %zu packets\n",
      o.device_id().c_str(), o.scale.x(), o.scale.y(), o.scale.z(), o.offset_ut.x(), o.offset_ut.y(), o.offset_ut.z(),
      s.earbud.samples_per_packet, s.earbud.packets);
  if (o.gt_tilt)
    add(&out, "  gt-tilt   accelerometer = truth up x 9.81 on %zu rows; measured kept on %zu rows without truth\n",
        s.earbud.gt_tilt_replaced, s.earbud.gt_tilt_kept);
  add(&out, "  phone     |B| = median |mag| %.2f uT + N(0, 1); inclination %.1f deg; heading noise %.2f deg; seed %llu\n",
      t.median_field_ut, t.inclination_deg, o.phone_noise_deg, static_cast<unsigned long long>(o.seed));

  size_t by_kind[4] = {0, 0, 0, 0};
  for (const Unlock& u : s.plan.unlocks) ++by_kind[static_cast<int>(u.kind)];
  add(&out, "  unlocks   %zu of %zu slots (every %.2f s from %.2f s): %zu good, %zu landscape, %zu anomaly, %zu head-turn"
            " (--bad-phone %.2f)\n",
      s.plan.unlocks.size(), s.plan.slots.size(), o.every_s, o.first_s, by_kind[0], by_kind[1], by_kind[2], by_kind[3],
      o.bad_phone);
  if (!s.plan.slots.empty())
    add(&out, "    %8s %9s  %-9s %9s %9s %8s %9s\n", "slot_s", "unlock_s", "kind", "phone_deg", "truth_deg", "|B|_uT",
        "max_gyro");
  for (const Slot& sl : s.plan.slots) {
    if (sl.unlock < 0) {
      add(&out, "    %8.2f %9s  %-9s (no %s instant in [%.2f, %.2f) s: no unlock)\n", sl.t_s, "-", kind_name(sl.kind),
          sl.kind == UnlockKind::kHeadTurn ? "turning" : "still", sl.t_s, sl.t_s + o.every_s);
      continue;
    }
    const Unlock& u = s.plan.unlocks[static_cast<size_t>(sl.unlock)];
    add(&out, "    %8.2f %9.3f  %-9s %9.2f %9.2f %8.2f %9.2f\n", sl.t_s, static_cast<double>(u.t_ns) * 1e-9,
        kind_name(u.kind), u.phone_heading_deg, u.truth_heading_deg, u.phone_field_ut, u.max_gyro_radps);
  }
  add(&out, "  truth     %zu instants x 2 entities (%s, %s), every %zu rows (%.1f Hz); %.1f %% unscored\n",
      s.truth.instants, o.device_id().c_str(), o.head_id().c_str(), s.truth.row_step,
      t.period_s > 0 ? 1.0 / (t.period_s * static_cast<double>(s.truth.row_step)) : 0.0,
      percent(static_cast<double>(s.truth.unscored) / static_cast<double>(std::max<size_t>(s.truth.instants, 1))));
  add(&out, "  times     start %s + t_s\n", format_utc(o.start_ns).c_str());
  add(&out, "  messages  %llu:", static_cast<unsigned long long>(s.messages));
  for (const auto& [topic, n] : s.per_topic) add(&out, " %s %llu", topic.c_str(), static_cast<unsigned long long>(n));
  out += "\n";
  return out;
}

}  // namespace earmag::broad
