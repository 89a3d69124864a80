#include "broad/earbud_streams.h"

#include "broad/frames.h"
#include "broad/protocol.h"
#include "broad/unlock_plan.h"

#include <algorithm>
#include <cmath>

namespace earmag::broad {

size_t samples_per_packet(double period_s) {
  if (!(period_s > 0.0)) return 1;
  // The epsilon keeps an exact ratio (e.g. 5 ms rows: 10) from flooring to one less.
  const double n = std::floor(protocol::kPacketS / period_s + 1e-9);
  return static_cast<size_t>(std::clamp(n, 1.0, static_cast<double>(protocol::kMaxPacketSamples)));
}

Eigen::Vector3d injected_field(const Eigen::Vector3d& mag_ut, const ImportOptions& o) {
  return o.scale.cwiseProduct(mag_ut) + o.offset_ut;
}

EarbudStats append_earbud_streams(const Trial& trial, const ImportOptions& o, double period_s,
                                  std::vector<OutMessage>* out) {
  EarbudStats stats;
  stats.samples_per_packet = samples_per_packet(period_s);
  msg::MagBatch mag;
  msg::ImuBatch imu;
  mag.device_id(o.device_id());
  mag.user_id(o.user);
  mag.radio_active(false);
  mag.audio_active(false);
  mag.audio_volume(0.0f);
  imu.device_id(o.device_id());
  imu.user_id(o.user);
  const auto& rows = trial.rows;
  uint32_t sequence = 0;
  for (size_t first = 0; first < rows.size(); first += stats.samples_per_packet) {
    const size_t last = std::min(rows.size(), first + stats.samples_per_packet);
    mag.samples().clear();
    imu.samples().clear();
    int64_t last_ns = 0;
    for (size_t i = first; i < last; ++i) {
      const TrialRow& r = rows[i];
      last_ns = o.start_ns + row_ns(r);
      const Eigen::Vector3d b = injected_field(r.mag_ut, o);
      msg::MagSample ms;
      ms.sample_time_ns(last_ns);
      ms.x_ut(static_cast<float>(b.x()));
      ms.y_ut(static_cast<float>(b.y()));
      ms.z_ut(static_cast<float>(b.z()));
      mag.samples().push_back(ms);

      Eigen::Vector3d acc = r.acc_mps2;
      if (o.gt_tilt) {
        if (r.has_truth) {
          acc = up_in_sensor(r.q_truth) * protocol::kGtTiltGravityMps2;
          ++stats.gt_tilt_replaced;
        } else {
          ++stats.gt_tilt_kept;
        }
      }
      msg::ImuSample is;
      is.sample_time_ns(last_ns);
      is.accel_x_mps2(static_cast<float>(acc.x()));
      is.accel_y_mps2(static_cast<float>(acc.y()));
      is.accel_z_mps2(static_cast<float>(acc.z()));
      is.gyro_x_radps(static_cast<float>(r.gyr_radps.x()));
      is.gyro_y_radps(static_cast<float>(r.gyr_radps.y()));
      is.gyro_z_radps(static_cast<float>(r.gyr_radps.z()));
      imu.samples().push_back(is);
    }
    const int64_t receive_ns = last_ns + protocol::kBudLatencyNs;
    mag.packet_sequence(sequence);
    mag.receive_time_ns(receive_ns);
    imu.packet_sequence(sequence);
    imu.receive_time_ns(receive_ns);
    ++sequence;  // wraps after 2^32 packets, like a bridge's counter
    push_message(out, "raw/mag", last_ns, mag);
    push_message(out, "raw/imu", last_ns, imu);
    ++stats.packets;
  }
  return stats;
}

}  // namespace earmag::broad
