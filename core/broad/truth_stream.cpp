#include "broad/truth_stream.h"

#include "broad/frames.h"
#include "broad/protocol.h"
#include "broad/trial_stats.h"
#include "broad/unlock_plan.h"

#include <algorithm>
#include <cmath>

namespace earmag::broad {

size_t truth_row_step(double period_s) {
  if (!(period_s > 0.0)) return 1;
  return static_cast<size_t>(std::max(1.0, std::round(1.0 / (protocol::kTruthRateHz * period_s))));
}

msg::GroundTruth bud_truth(const TrialRow& row, const ImportOptions& o) {
  msg::GroundTruth m;
  m.entity_id(o.device_id());
  m.sample_time_ns(o.start_ns + row_ns(row));
  m.heading_deg(static_cast<float>(heading_deg(row.q_truth)));
  const Eigen::Quaterniond q = sensor_to_world(row.q_truth);
  m.qw(static_cast<float>(q.w()));
  m.qx(static_cast<float>(q.x()));
  m.qy(static_cast<float>(q.y()));
  m.qz(static_cast<float>(q.z()));
  m.has_calibration(true);
  m.offset_x_ut(static_cast<float>(o.offset_ut.x()));
  m.offset_y_ut(static_cast<float>(o.offset_ut.y()));
  m.offset_z_ut(static_cast<float>(o.offset_ut.z()));
  m.scale_x(static_cast<float>(o.scale.x()));
  m.scale_y(static_cast<float>(o.scale.y()));
  m.scale_z(static_cast<float>(o.scale.z()));
  m.unscored(!scored(row));
  return m;
}

TruthStats append_truth_stream(const Trial& trial, const ImportOptions& o, double period_s,
                               std::vector<OutMessage>* out) {
  TruthStats stats;
  stats.row_step = truth_row_step(period_s);
  const std::string head = o.head_id();
  for (size_t i = 0; i < trial.rows.size(); i += stats.row_step) {
    const TrialRow& r = trial.rows[i];
    if (!r.has_truth) continue;
    msg::GroundTruth m = bud_truth(r, o);
    push_message(out, "truth", m.sample_time_ns(), m);
    m.entity_id(head);
    m.has_calibration(false);
    m.offset_x_ut(0.0f);
    m.offset_y_ut(0.0f);
    m.offset_z_ut(0.0f);
    m.scale_x(1.0f);
    m.scale_y(1.0f);
    m.scale_z(1.0f);
    push_message(out, "truth", m.sample_time_ns(), m);
    ++stats.instants;
    stats.unscored += m.unscored() ? 1 : 0;
  }
  return stats;
}

}  // namespace earmag::broad
