#include "cli/sim_plot.h"

#include "earmag/messages.hpp"
#include "earmag/domain/heading_math.h"
#include "plot/svg_plot.h"

#include <Eigen/Geometry>

#include <cmath>
#include <deque>

namespace earmag::cli {
namespace {

// Rolling mean of |error| over the last window_s seconds.
std::vector<std::pair<double, double>> rolling(const std::vector<double>& t,
                                               const std::vector<double>& err, double window_s) {
  std::vector<std::pair<double, double>> out;
  std::deque<std::pair<double, double>> win;
  double sum = 0;
  for (size_t i = 0; i < t.size(); ++i) {
    if (!std::isfinite(err[i])) continue;
    win.emplace_back(t[i], std::abs(err[i]));
    sum += std::abs(err[i]);
    while (!win.empty() && win.front().first < t[i] - window_s) {
      sum -= win.front().second;
      win.pop_front();
    }
    out.emplace_back(t[i], sum / static_cast<double>(win.size()));
  }
  return out;
}

}  // namespace

void SimPlot::observe(const sim::OutMessage& m) {
  if (t0_ < 0) t0_ = m.log_time_ns;
  if (static_cast<double>(m.log_time_ns - t0_) * 1e-9 > window_s_) return;
  if (m.topic == "truth") {
    msg::GroundTruth g;
    if (!sdk::cdr_decode(m.cdr.data(), m.cdr.size(), g) || g.entity_id().to_string() != device_) return;
    truth_ = Truth{g.heading_deg(), g.qw(), g.qx(), g.qy(), g.qz(),
                   {g.offset_x_ut(), g.offset_y_ut(), g.offset_z_ut()},
                   {g.scale_x(), g.scale_y(), g.scale_z()}};
    have_truth_ = true;
    return;
  }
  if (m.topic != "raw/mag") return;
  msg::MagBatch b;
  if (!sdk::cdr_decode(m.cdr.data(), m.cdr.size(), b) || b.device_id().to_string() != device_) return;
  const double tb = static_cast<double>(m.log_time_ns - t0_) * 1e-9;
  if (b.radio_active() && radio_since_ < 0) radio_since_ = tb;
  if (!b.radio_active() && radio_since_ >= 0) {
    radio_.emplace_back(radio_since_, tb);
    radio_since_ = -1;
  }
  if (!have_truth_) return;
  const Eigen::Matrix3d r =
      Eigen::Quaterniond(truth_.qw, truth_.qx, truth_.qy, truth_.qz).normalized().toRotationMatrix();
  const Eigen::Vector3d up = r.transpose() * Eigen::Vector3d::UnitZ();
  for (const auto& s : b.samples()) {
    if (mag_count_++ % 4 != 0) continue;  // 20 Hz is plenty for a picture
    const Eigen::Vector3d raw(s.x_ut(), s.y_ut(), s.z_ut());
    Eigen::Vector3d oracle;
    for (int k = 0; k < 3; ++k) oracle[k] = (raw[k] - truth_.offset[k]) / truth_.scale[k];
    const auto u = domain::tilt_compensated_heading(raw, up, 0.05);
    const auto o = domain::tilt_compensated_heading(oracle, up, 0.05);
    t_.push_back(static_cast<double>(s.sample_time_ns() - t0_) * 1e-9);
    true_.push_back(truth_.heading_deg);
    uncal_.push_back(u ? u->heading_deg : NAN);
    oracle_.push_back(o ? o->heading_deg : NAN);
    raw_y_.push_back(raw.y());
  }
}

Status SimPlot::write(const std::string& path, const std::string& title) const {
  plot::Figure f;
  f.title = title;
  f.x_label = "time (s)";
  plot::Panel headings;
  headings.y_label = "heading (deg)";
  headings.y_min = 0;
  headings.y_max = 360;
  plot::Series truth{"ground truth", "#000000", {}, true};
  plot::Series uncal{"uncalibrated", "#d62728", {}, true};
  plot::Series oracle{"true offsets removed (oracle)", "#1f77b4", {}, true};
  std::vector<double> e_uncal, e_oracle;
  for (size_t i = 0; i < t_.size(); ++i) {
    truth.points.emplace_back(t_[i], true_[i]);
    uncal.points.emplace_back(t_[i], uncal_[i]);
    oracle.points.emplace_back(t_[i], oracle_[i]);
    e_uncal.push_back(domain::angle_diff_deg(uncal_[i], true_[i]));
    e_oracle.push_back(domain::angle_diff_deg(oracle_[i], true_[i]));
  }
  headings.series = {uncal, oracle, truth};
  plot::Panel mag;
  mag.y_label = "raw mag y (uT)";
  plot::Series y{"raw y axis", "#9467bd", {}, false};
  for (size_t i = 0; i < t_.size(); ++i) y.points.emplace_back(t_[i], raw_y_[i]);
  mag.series = {y};
  mag.shaded = radio_;
  if (radio_since_ >= 0 && !t_.empty()) mag.shaded.emplace_back(radio_since_, t_.back());
  mag.shaded_label = "radio active";
  plot::Panel err;
  err.y_label = "rolling mean |error| (deg)";
  err.series = {{"uncalibrated, 5 s window", "#d62728", rolling(t_, e_uncal, 5.0), false},
                {"oracle, 5 s window", "#1f77b4", rolling(t_, e_oracle, 5.0), false}};
  f.panels = {headings, mag, err};
  return plot::write_svg(f, path);
}

}  // namespace earmag::cli
