#include "broad/trial_csv.h"

#include "util/regular_file.h"

#include <charconv>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string_view>

namespace earmag::broad {

const char* const kTrialColumns[15] = {"t_s",   "acc_x", "acc_y", "acc_z", "gyr_x",
                                       "gyr_y", "gyr_z", "mag_x", "mag_y", "mag_z",
                                       "gt_qw", "gt_qx", "gt_qy", "gt_qz", "moving"};

namespace {

constexpr size_t kColumns = 15;
constexpr size_t kTimeCol = 0, kAccCol = 1, kGyrCol = 4, kMagCol = 7, kTruthCol = 10, kMovingCol = 14;

std::string header_text() {
  std::string h;
  for (size_t i = 0; i < kColumns; ++i) h += (i ? "," : "") + std::string(kTrialColumns[i]);
  return h;
}

// Splits on ',' without unquoting: BROAD files have no quoted fields, and a
// quote is then simply "not a number".
std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> f;
  size_t start = 0;
  for (;;) {
    const size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      f.push_back(line.substr(start));
      return f;
    }
    f.push_back(line.substr(start, comma - start));
    start = comma + 1;
  }
}

class LineError {
 public:
  LineError(const std::string& name, size_t line) : prefix_(name + ":" + std::to_string(line) + ": ") {}
  Error operator()(const std::string& what) const { return make_error(prefix_ + what); }

 private:
  std::string prefix_;
};

// A finite number filling the whole field. std::from_chars: no locale, no
// leading blanks or '+' accepted, and the whole field must be consumed.
Result<double> number(std::string_view field, size_t column, const LineError& err) {
  const std::string shown = "'" + std::string(field) + "'";
  double v = 0.0;
  const char* end = field.data() + field.size();
  const auto r = std::from_chars(field.data(), end, v);
  if (field.empty()) return err(std::string(kTrialColumns[column]) + " is empty");
  if (r.ec == std::errc::result_out_of_range)
    return err(std::string(kTrialColumns[column]) + " is " + shown + ", out of the range of a double");
  if (r.ec != std::errc() || r.ptr != end)
    return err(std::string(kTrialColumns[column]) + " is " + shown + ", not a number");
  if (!std::isfinite(v)) return err(std::string(kTrialColumns[column]) + " is " + shown + ", not a finite number");
  return v;
}

Result<Eigen::Vector3d> vector3(const std::vector<std::string_view>& f, size_t col, const LineError& err) {
  Eigen::Vector3d v;
  for (size_t k = 0; k < 3; ++k) {
    auto x = number(f[col + k], col + k, err);
    if (!x) return x.error();
    v[static_cast<Eigen::Index>(k)] = *x;
  }
  return v;
}

Status check_header(std::string_view line, const LineError& err) {
  const auto f = split(line);
  if (f.size() != kColumns)
    return err("header has " + std::to_string(f.size()) + " columns, expected " + std::to_string(kColumns) + ": " +
               header_text());
  for (size_t i = 0; i < kColumns; ++i)
    if (f[i] != kTrialColumns[i])
      return err("header column " + std::to_string(i + 1) + " is '" + std::string(f[i]) + "', expected '" +
                 kTrialColumns[i] + "' (the header must be exactly " + header_text() + ")");
  return Status::Ok();
}

// One data row, checked on its own (the time order is checked by the caller).
Result<TrialRow> parse_row(std::string_view line, const LineError& err) {
  const auto f = split(line);
  if (f.size() != kColumns)
    return err(std::to_string(f.size()) + " fields, expected " + std::to_string(kColumns) + " (" + header_text() +
               ")");
  TrialRow r;
  auto t = number(f[kTimeCol], kTimeCol, err);
  if (!t) return t.error();
  if (*t < 0.0) return err("t_s " + std::string(f[kTimeCol]) + " is negative (time since the trial's start)");
  r.t_s = *t;
  auto acc = vector3(f, kAccCol, err);
  if (!acc) return acc.error();
  auto gyr = vector3(f, kGyrCol, err);
  if (!gyr) return gyr.error();
  auto mag = vector3(f, kMagCol, err);
  if (!mag) return mag.error();
  r.acc_mps2 = *acc;
  r.gyr_radps = *gyr;
  r.mag_ut = *mag;

  size_t empty = 0;
  for (size_t k = 0; k < 4; ++k) empty += f[kTruthCol + k].empty() ? 1 : 0;
  if (empty != 0 && empty != 4) {
    std::string which;
    for (size_t k = 0; k < 4; ++k)
      if (f[kTruthCol + k].empty()) which += (which.empty() ? "" : ", ") + std::string(kTrialColumns[kTruthCol + k]);
    return err("ground truth partly empty (" + which +
               "): a row has all four gt_q cells (tracked) or none (tracking dropout)");
  }
  if (empty == 0) {
    double q[4];
    for (size_t k = 0; k < 4; ++k) {
      auto x = number(f[kTruthCol + k], kTruthCol + k, err);
      if (!x) return x.error();
      q[k] = *x;
    }
    const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (!(std::abs(norm - 1.0) <= kUnitQuaternionTolerance)) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "ground-truth quaternion has norm %.6f, not a unit quaternion (tolerance %g)",
                    norm, kUnitQuaternionTolerance);
      return err(buf);
    }
    r.has_truth = true;
    r.q_truth = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized();
  }
  auto moving = number(f[kMovingCol], kMovingCol, err);
  if (!moving) return moving.error();
  if (*moving != 0.0 && *moving != 1.0)
    return err("moving is '" + std::string(f[kMovingCol]) + "', expected 0 or 1");
  r.moving = *moving == 1.0;
  return r;
}

}  // namespace

Result<Trial> parse_trial_csv(std::istream& in, const std::string& name) {
  Trial trial;
  trial.name = name;
  std::string line;
  size_t line_no = 0;
  std::string previous_t;
  bool header = true;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::string_view view(line);
    const LineError err(name, line_no);
    if (header) {
      if (view.substr(0, 3) == "\xEF\xBB\xBF") view.remove_prefix(3);
      if (Status s = check_header(view, err); !s) return s.error();
      header = false;
      continue;
    }
    if (view.empty()) return err("empty line (every line after the header is one sample)");
    auto row = parse_row(view, err);
    if (!row) return row.error();
    if (!trial.rows.empty()) {
      const double prev = trial.rows.back().t_s;
      if (row->t_s == prev)
        return err("t_s " + std::string(view.substr(0, view.find(','))) + " repeats the previous row's time");
      if (row->t_s < prev)
        return err("t_s " + std::string(view.substr(0, view.find(','))) + " goes backwards (previous row: " +
                   previous_t + ")");
    }
    previous_t = std::string(view.substr(0, view.find(',')));
    trial.truth_rows += row->has_truth ? 1 : 0;
    trial.rows.push_back(std::move(*row));
  }
  if (in.bad()) return make_error(name + ": read failed");
  if (header) return make_error(name + ":1: empty file, expected the header " + header_text());
  if (trial.rows.empty()) return make_error(name + ": no samples after the header");
  if (trial.truth_rows == 0)
    return make_error(name + ": no ground truth in any of its " + std::to_string(trial.rows.size()) +
                      " rows (optical tracking never valid): nothing to score against");
  return trial;
}

Result<Trial> read_trial_csv(const std::string& path) {
  // A BROAD trial is tens of MB; a FIFO or a device is refused at once, not waited on.
  constexpr size_t kMaxTrialBytes = size_t{1} << 30;
  std::string text;
  if (const std::string why = util::read_regular_file(path, kMaxTrialBytes, &text); !why.empty())
    return make_error(path + ": " + why);
  std::istringstream in(std::move(text));
  return parse_trial_csv(in, path);
}

}  // namespace earmag::broad
