#include "heading_smoother.h"

#include "earmag/domain/ids.h"
#include "earmag/domain/units.h"

#include <cmath>

namespace smoother {
namespace {

using earmag::domain::kDegToRad;
using earmag::domain::wrap_360;

}  // namespace

std::optional<earmag::msg::Heading> HeadingSmoother::update(const earmag::msg::Heading& h,
                                                            const char** reject) {
  *reject = nullptr;
  const std::string device = h.device_id().to_string();
  if (!earmag::domain::is_valid_device_id(device)) {  // "<user>/<left|right>", as every stage checks it
    *reject = "bad_device_id";
    return std::nullopt;
  }
  if (!std::isfinite(h.heading_deg()) || !std::isfinite(h.uncertainty_deg())) {
    *reject = "non_finite_heading";
    return std::nullopt;
  }
  auto it = state_.find(device);
  if (it == state_.end()) {
    if (static_cast<int>(state_.size()) >= opt_.max_devices) {
      *reject = "too_many_devices";
      return std::nullopt;
    }
    it = state_.emplace(device, State{}).first;
  }
  State& st = it->second;
  if (st.running && h.sample_time_ns() < st.t_ns) {
    *reject = "time_backwards";
    return std::nullopt;
  }
  earmag::msg::Heading out = h;
  if (!h.valid()) {  // nothing to smooth: say so downstream, start afresh next time
    st.running = false;
    return out;
  }
  const double a = h.heading_deg() * kDegToRad;
  const double dt_s = (h.sample_time_ns() - st.t_ns) * 1e-9;
  const bool restart = !st.running || dt_s > opt_.max_gap_s ||
                       h.calibration_version() != st.calibration_version;
  if (restart) {
    st.c = std::cos(a);
    st.s = std::sin(a);
  } else {
    const double k = 1.0 - std::exp(-dt_s / opt_.time_constant_s);
    st.c += k * (std::cos(a) - st.c);
    st.s += k * (std::sin(a) - st.s);
  }
  st.t_ns = h.sample_time_ns();
  st.calibration_version = h.calibration_version();
  st.running = true;
  const double smoothed = wrap_360(std::atan2(st.s, st.c) / kDegToRad);
  out.heading_deg(static_cast<float>(smoothed));
  out.facing_heading_deg(static_cast<float>(wrap_360(smoothed + h.facing_heading_deg() - h.heading_deg())));
  return out;
}

}  // namespace smoother
