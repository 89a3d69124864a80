#include "eval/eval_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <set>
#include <sstream>

namespace earmag::eval {
namespace {

using nlohmann::json;

template <typename T>
json opt(const std::optional<T>& v) {
  if (!v) return nullptr;
  if constexpr (std::is_floating_point_v<T>) {
    if (!std::isfinite(*v)) return nullptr;
  }
  return *v;
}

std::optional<double> percent(const std::optional<double>& fraction) {
  if (!fraction) return std::nullopt;
  return 100.0 * *fraction;
}

std::optional<double> as_double(const std::optional<uint64_t>& v) {
  if (!v) return std::nullopt;
  return static_cast<double>(*v);
}

// One metric of an entity, for the comparison: label, value, decimals.
struct Row {
  std::string label;
  std::function<std::optional<double>(const EntityMetrics&)> value;
  int decimals;
};

std::vector<Row> rows(const std::vector<int>& ks) {
  std::vector<Row> r = {
      {"samples", [](const EntityMetrics& m) { return std::optional<double>(static_cast<double>(m.errors.samples)); }, 0},
      {"valid %", [](const EntityMetrics& m) { return percent(m.errors.valid_fraction); }, 1},
      {"rmse (deg)", [](const EntityMetrics& m) { return m.errors.rmse_deg; }, 2},
      {"mean |e| (deg)", [](const EntityMetrics& m) { return m.errors.mean_abs_deg; }, 2},
      {"p95 (deg)", [](const EntityMetrics& m) { return m.errors.p95_deg; }, 2},
      {"max (deg)", [](const EntityMetrics& m) { return m.errors.max_deg; }, 2},
      {"silent %", [](const EntityMetrics& m) { return percent(m.errors.silent_error_fraction); }, 2},
      {"refs to first", [](const EntityMetrics& m) { return as_double(m.refs_to_first); }, 0},
      {"first commit (s)", [](const EntityMetrics& m) { return m.first_commit_s; }, 1},
      {"refs to first valid", [](const EntityMetrics& m) { return as_double(m.refs_to_first_valid); }, 0},
      {"first valid (s)", [](const EntityMetrics& m) { return m.first_valid_s; }, 1},
  };
  for (int k : ks)
    r.push_back({"after " + std::to_string(k) + " (deg)",
                 [k](const EntityMetrics& m) {
                   const auto it = m.after_k_rmse_deg.find(k);
                   return it == m.after_k_rmse_deg.end() ? std::nullopt : it->second;
                 },
                 2});
  r.push_back({"uncalibrated rmse", [](const EntityMetrics& m) { return m.uncalibrated.rmse_deg; }, 2});
  r.push_back({"oracle rmse", [](const EntityMetrics& m) { return m.oracle.rmse_deg; }, 2});
  r.push_back({"oracle ratio", [](const EntityMetrics& m) { return m.oracle_ratio(); }, 2});
  r.push_back({"compass oracle rmse", [](const EntityMetrics& m) { return m.compass_oracle.rmse_deg; }, 2});
  r.push_back({"filter gain", [](const EntityMetrics& m) { return m.filter_gain(); }, 2});
  return r;
}

std::string fmt(const std::optional<double>& v, int decimals, bool sign = false) {
  if (!v || !std::isfinite(*v)) return "-";
  char b[48];
  std::snprintf(b, sizeof b, sign ? "%+.*f" : "%.*f", decimals, *v);
  return b;
}

std::string cell(const std::string& s, int width) {
  if (static_cast<int>(s.size()) >= width) return " " + s;
  return std::string(static_cast<size_t>(width - static_cast<int>(s.size())), ' ') + s;
}

std::string counts(const std::map<std::string, uint64_t>& m) {
  std::string s;
  for (const auto& [k, n] : m) s += (s.empty() ? "" : ", ") + k + " " + std::to_string(n);
  return s.empty() ? "none" : s;
}

void entity_row(std::ostringstream& o, const std::string& label, const EntityMetrics& m, const std::vector<int>& ks) {
  char name[64];
  std::snprintf(name, sizeof name, "%-14s", label.c_str());
  o << name;
  if (!m.calibrated()) {
    o << cell(std::to_string(m.estimates), 9) << "  never calibrated (" << m.estimates << " headings)\n";
    return;
  }
  o << cell(std::to_string(m.errors.samples), 9) << cell(fmt(percent(m.errors.valid_fraction), 1), 7)
    << cell(fmt(m.errors.rmse_deg, 2), 7) << cell(fmt(m.errors.mean_abs_deg, 2), 8)
    << cell(fmt(m.errors.p95_deg, 2), 7) << cell(fmt(percent(m.errors.silent_error_fraction), 2), 8)
    << cell(fmt(as_double(m.refs_to_first), 0), 9) << cell(fmt(as_double(m.refs_to_first_valid), 0), 9);
  for (int k : ks) o << cell(fmt(m.after_k_rmse_deg.at(k), 2), 8);
  o << "  |" << cell(fmt(m.uncalibrated.rmse_deg, 2), 7) << cell(fmt(m.oracle.rmse_deg, 2), 8)
    << cell(fmt(m.oracle_ratio(), 2), 7) << cell(fmt(m.compass_oracle.rmse_deg, 2), 8)
    << cell(fmt(m.filter_gain(), 2), 6) << "\n";
}

json stats_json(const Stats& s) {
  return {{"samples", s.samples},
          {"valid_fraction", opt(s.valid_fraction)},
          {"rmse_deg", opt(s.rmse_deg)},
          {"mean_abs_deg", opt(s.mean_abs_deg)},
          {"p95_deg", opt(s.p95_deg)},
          {"max_deg", opt(s.max_deg)},
          {"silent_error_fraction", opt(s.silent_error_fraction)}};
}

std::string split_line(const char* label, const Stats& s) {
  return std::string(label) + " " + std::to_string(s.samples) + " samples, valid " + fmt(percent(s.valid_fraction), 1) +
         " %, mean |e| " + fmt(s.mean_abs_deg, 2) + ", p95 " + fmt(s.p95_deg, 2) + ", silent " +
         fmt(percent(s.silent_error_fraction), 2) + " %";
}

}  // namespace

json to_json(const EntityMetrics& m, const std::vector<int>& ks) {
  json after = json::object(), after_oracle = json::object();
  for (int k : ks) {
    const auto it = m.after_k_rmse_deg.find(k);
    after[std::to_string(k)] = it == m.after_k_rmse_deg.end() ? json(nullptr) : opt(it->second);
    const auto o = m.after_k_oracle_rmse_deg.find(k);
    after_oracle[std::to_string(k)] = o == m.after_k_oracle_rmse_deg.end() ? json(nullptr) : opt(o->second);
  }
  return {{"calibrated", m.calibrated()},
          {"estimates", m.estimates},
          {"samples", m.errors.samples},
          {"valid_fraction", opt(m.errors.valid_fraction)},
          {"rmse_deg", opt(m.errors.rmse_deg)},
          {"mean_abs_deg", opt(m.errors.mean_abs_deg)},
          {"p95_deg", opt(m.errors.p95_deg)},
          {"max_deg", opt(m.errors.max_deg)},
          {"silent_error_fraction", opt(m.errors.silent_error_fraction)},
          {"streaming", stats_json(m.streaming)},
          {"quiet", stats_json(m.quiet)},
          {"refs_to_first", opt(m.refs_to_first)},
          {"first_commit_s", opt(m.first_commit_s)},
          {"refs_to_first_valid", opt(m.refs_to_first_valid)},
          {"first_valid_s", opt(m.first_valid_s)},
          {"after_k", after},
          {"after_k_oracle", after_oracle},
          {"uncalibrated_rmse_deg", opt(m.uncalibrated.rmse_deg)},
          {"uncalibrated_mean_abs_deg", opt(m.uncalibrated.mean_abs_deg)},
          {"uncalibrated_p95_deg", opt(m.uncalibrated.p95_deg)},
          {"oracle_rmse_deg", opt(m.oracle.rmse_deg)},
          {"oracle_mean_abs_deg", opt(m.oracle.mean_abs_deg)},
          {"oracle_p95_deg", opt(m.oracle.p95_deg)},
          {"oracle_ratio", opt(m.oracle_ratio())},
          {"compass_oracle_rmse_deg", opt(m.compass_oracle.rmse_deg)},
          {"compass_oracle_mean_abs_deg", opt(m.compass_oracle.mean_abs_deg)},
          {"filter_gain", opt(m.filter_gain())},
          {"references", m.references},
          {"rejected_headings", m.rejected_headings},
          {"unmatched", m.unmatched},
          {"unscored", m.unscored},
          {"invalid_reasons", m.invalid_reasons}};
}

json to_json(const RecordingMetrics& m) {
  json devices = json::object(), fused = json::object();
  for (const auto& [id, e] : m.devices) devices[id] = to_json(e, m.k);
  for (const auto& [id, e] : m.fused) fused[id] = to_json(e, m.k);
  const std::string why = m.nothing_to_score();
  return {{"recording", m.recording},
          {"complete", !m.damage.has_value()},
          {"damage", opt(m.damage)},
          {"messages", m.messages},
          {"ignored_messages", m.ignored_messages},
          {"undecodable", m.undecodable},
          {"rejected_truth", m.rejected_truth},
          {"warnings", m.warnings},
          {"k", m.k},
          {"nothing_to_score", why.empty() ? json(nullptr) : json(why)},
          {"devices", devices},
          {"fused", fused}};
}

json compare_json(const RecordingMetrics& a, const RecordingMetrics& b) {
  return {{"a", to_json(a)}, {"b", to_json(b)}};
}

std::string format_table(const RecordingMetrics& m) {
  std::ostringstream o;
  o << "earmag eval: " << m.recording << " (" << m.messages << " messages)\n";
  if (m.damage) o << "  DAMAGED: " << *m.damage << "\n  evaluated the complete prefix only\n";
  o << "  heading error vs ground truth, degrees, over the samples after each device's first committed\n"
       "  calibration with scored truth; baselines on the same samples\n\n";
  o << "              " << cell("samples", 9) << cell("valid%", 7) << cell("rmse", 7) << cell("mean|e|", 8)
    << cell("p95", 7) << cell("silent%", 8) << cell("refs>1st", 9) << cell("refs>val", 9);
  for (int k : m.k) o << cell("after" + std::to_string(k), 8);
  o << "  |" << cell("uncal", 7) << cell("oracle", 8) << cell("ratio", 7) << cell("compass", 8) << cell("gain", 6)
    << "\n";
  for (const auto& [id, e] : m.devices) entity_row(o, id, e, m.k);
  for (const auto& [id, e] : m.fused) entity_row(o, id + " fused", e, m.k);

  o << "\n";
  for (const auto* group : {&m.devices, &m.fused})
    for (const auto& [id, e] : *group) {
      o << "  " << id << (e.fused ? " fused" : "") << ": ";
      if (e.first_valid_s) o << "first valid at " << fmt(e.first_valid_s, 1) << " s; ";
      if (e.first_commit_s) o << "first commit at " << fmt(e.first_commit_s, 1) << " s; ";
      o << (e.fused ? "distinct accepted references " + std::to_string(e.references.count("accepted") ? e.references.at("accepted") : 0)
                    : "references " + counts(e.references));
      if (!e.invalid_reasons.empty()) o << "; invalid " << counts(e.invalid_reasons);
      if (e.calibrated()) o << "\n      " << split_line("streaming:", e.streaming) << "; " << split_line("quiet:", e.quiet);
      if (e.rejected_headings) o << "; " << e.rejected_headings << " NaN headings rejected";
      if (e.unmatched) o << "; " << e.unmatched << " without truth";
      if (e.unscored) o << "; " << e.unscored << " unscored";
      o << "\n";
    }
  if (!m.undecodable.empty()) o << "  undecodable messages (skipped): " << counts(m.undecodable) << "\n";
  if (m.rejected_truth) o << "  truth samples with a NaN heading (skipped): " << m.rejected_truth << "\n";
  for (const auto& w : m.warnings) o << "  warning: " << w << "\n";
  return o.str();
}

std::string format_comparison(const RecordingMetrics& a, const RecordingMetrics& b) {
  std::ostringstream o;
  o << "earmag eval --compare\n  A: " << a.recording << (a.damage ? " (damaged, prefix only)" : "") << "\n  B: "
    << b.recording << (b.damage ? " (damaged, prefix only)" : "") << "\n";
  std::vector<int> ks = a.k;
  for (int k : b.k)
    if (std::find(ks.begin(), ks.end(), k) == ks.end()) ks.push_back(k);
  const std::vector<Row> rs = rows(ks);
  auto section = [&](const std::map<std::string, EntityMetrics>& ma,
                     const std::map<std::string, EntityMetrics>& mb, const char* suffix) {
    std::set<std::string> ids;
    for (const auto& [id, e] : ma) ids.insert(id);
    for (const auto& [id, e] : mb) ids.insert(id);
    for (const std::string& id : ids) {
      const auto ia = ma.find(id), ib = mb.find(id);
      o << "\n" << id << suffix << "\n";
      char head[160];
      std::snprintf(head, sizeof head, "  %-20s %10s %10s %10s\n", "", "A", "B", "B-A");
      o << head;
      for (const Row& r : rs) {
        const std::optional<double> va = ia != ma.end() ? r.value(ia->second) : std::nullopt;
        const std::optional<double> vb = ib != mb.end() ? r.value(ib->second) : std::nullopt;
        const std::optional<double> d = va && vb ? std::optional<double>(*vb - *va) : std::nullopt;
        char line[200];
        std::snprintf(line, sizeof line, "  %-20s %10s %10s %10s\n", r.label.c_str(), fmt(va, r.decimals).c_str(),
                      fmt(vb, r.decimals).c_str(), fmt(d, r.decimals, true).c_str());
        o << line;
      }
    }
  };
  section(a.devices, b.devices, "");
  section(a.fused, b.fused, " fused");
  return o.str();
}

}  // namespace earmag::eval
