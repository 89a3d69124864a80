// raw/mag and raw/imu of the single BROAD sensor, playing one earbud
// (protocol items 1 and 2).
//
// Magnetometer: raw = diag(scale) · mag + offset, µT, sensor (= bud body)
// frame, computed in double and rounded once to the message's float. The
// dataset's field is already calibrated (residual offset < 0.5 µT), so the
// injected offset and scale are the bud's true sensor model, and truth says so.
//
// IMU: the trial's accelerometer (m/s², specific force) and gyroscope (rad/s)
// unchanged; with --gt-tilt the accelerometer is the ground-truth "up" in the
// sensor frame x 9.81 m/s² (what a perfect accelerometer at rest reads) on
// every row with ground truth, and the measured one where tracking dropped
// out (counted).
//
// Packets: consecutive rows, ~50 ms of them (the row rate's whole number,
// at most 32, the IDL bound; 14 rows at BROAD's 285.7 Hz), one MagBatch and
// one ImuBatch per packet with the same sample times: start + t_s.
// receive_time = last sample + 10 ms; packet_sequence 0, 1, ... per topic;
// radio/audio flags false (nothing streams in the lab). Log time = the
// packet's last sample time.
#pragma once

#include "broad/import_options.h"
#include "broad/out_message.h"
#include "broad/trial_csv.h"

#include <cstddef>
#include <vector>

namespace earmag::broad {

struct EarbudStats {
  size_t samples_per_packet = 0;
  size_t packets = 0;           // per topic (raw/mag and raw/imu have as many)
  size_t gt_tilt_replaced = 0;  // --gt-tilt: rows whose accelerometer is the truth's
  size_t gt_tilt_kept = 0;      // --gt-tilt: rows without truth, measured accelerometer kept
};

// Rows per packet for a row period: floor(50 ms / period), within 1..32.
size_t samples_per_packet(double period_s);

// The earbud's raw field for a dataset field, µT (before float rounding).
Eigen::Vector3d injected_field(const Eigen::Vector3d& mag_ut, const ImportOptions& o);

// Appends both streams' packets (not sorted across topics).
EarbudStats append_earbud_streams(const Trial& trial, const ImportOptions& o, double period_s,
                                  std::vector<OutMessage>* out);

}  // namespace earmag::broad
