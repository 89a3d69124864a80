#include "earmag/domain/interference_message.h"

#include <cmath>

namespace earmag::domain {

InterferenceModel interference_model_of(const msg::InterferenceModel& m, double max_offset_ut) {
  InterferenceModel d;
  d.radio_offset_ut = {m.radio_offset_x_ut(), m.radio_offset_y_ut(), m.radio_offset_z_ut()};
  d.audio_offset_per_volume_ut = {m.audio_offset_x_ut(), m.audio_offset_y_ut(), m.audio_offset_z_ut()};
  d.build_tau_s = m.build_tau_s();
  d.recover_tau_s = m.recover_tau_s();
  d.residual_ut = m.residual_ut();
  const bool sane = d.radio_offset_ut.allFinite() && d.audio_offset_per_volume_ut.allFinite() &&
                    d.radio_offset_ut.norm() <= max_offset_ut && d.audio_offset_per_volume_ut.norm() <= max_offset_ut &&
                    std::isfinite(d.build_tau_s) && d.build_tau_s > 0 && d.build_tau_s < 3600 &&
                    std::isfinite(d.recover_tau_s) && d.recover_tau_s > 0 && d.recover_tau_s < 3600 &&
                    std::isfinite(d.residual_ut) && d.residual_ut >= 0;
  d.identified = m.state() == msg::INTERFERENCE_IDENTIFIED && sane;
  if (!sane) d = InterferenceModel{};
  return d;
}

const char* read_interference_model(const msg::InterferenceModel& m, InterferenceModel* out) {
  if (static_cast<uint32_t>(m.state()) > msg::INTERFERENCE_IDENTIFIED) return "interference_invalid_state";
  *out = interference_model_of(m);
  if (m.state() == msg::INTERFERENCE_IDENTIFIED && !out->identified) return "interference_invalid_values";
  return nullptr;
}

}  // namespace earmag::domain
