// What one earbud's heading costs per sample: earmag's orientation filter
// (earmag/domain/orientation_filter.h) beside the per-sample compass of the
// heading stage (filter and compass), on the same synthetic head motion (100 Hz IMU in
// batches of 4, 80 Hz magnetometer in batches of 4: the simulator's rates).
//
//   build/bin/heading_bench
// Items are samples: "per IMU + mag" counts one IMU plus one magnetometer sample.
#include "earmag/domain/orientation_filter.h"
#include "heading_stage.h"

#include <benchmark/benchmark.h>

#include <Eigen/Geometry>

#include <cmath>
#include <vector>

namespace {

constexpr int64_t kT0 = 1'767'225'600'000'000'000LL;
constexpr double kPi = 3.14159265358979323846;

// A head turning and nodding: body -> world (north, west, up) at time t.
Eigen::Quaterniond pose(double t) {
  const double yaw = 0.8 * std::sin(0.5 * t) + 0.3 * t, pitch = 0.2 * std::sin(1.3 * t);
  return Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()));
}

struct Samples {
  std::vector<int64_t> imu_t, mag_t;
  std::vector<Eigen::Vector3d> gyro, accel, mag;
};

// 60 s of samples; the gyro is the body rate by finite difference of the pose.
const Samples& samples() {
  static const Samples s = [] {
    Samples out;
    const Eigen::Vector3d field(19.0, 0.0, -44.0);  // µT, a mid-latitude Earth field
    for (int i = 0; i < 6000; ++i) {
      const double t = i * 0.01;
      const Eigen::Quaterniond q = pose(t), q2 = pose(t + 1e-4);
      const Eigen::AngleAxisd d(q.conjugate() * q2);
      out.imu_t.push_back(kT0 + static_cast<int64_t>(t * 1e9));
      out.gyro.push_back(d.axis() * d.angle() / 1e-4);
      out.accel.push_back(q.conjugate() * Eigen::Vector3d(0, 0, 9.81));
    }
    for (int i = 0; i < 4800; ++i) {
      const double t = i * 0.0125;
      out.mag_t.push_back(kT0 + static_cast<int64_t>(t * 1e9));
      out.mag.push_back(pose(t).conjugate() * field);
    }
    return out;
  }();
  return s;
}

void BM_OrientationFilterImuSample(benchmark::State& state) {
  const Samples& s = samples();
  earmag::domain::OrientationFilter f;
  size_t i = 0;
  int64_t shift = 0;  // replays the minute again later, so time keeps increasing
  for (auto _ : state) {
    f.update_imu(s.imu_t[i] + shift, s.gyro[i], s.accel[i]);
    if (++i == s.imu_t.size()) i = 0, shift += 60'000'000'000LL;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_OrientationFilterImuSample);

// One IMU sample and one magnetometer sample per iteration.
void BM_OrientationFilterImuPlusMag(benchmark::State& state) {
  const Samples& s = samples();
  earmag::domain::OrientationFilter f;
  size_t i = 0;
  int64_t shift = 0;
  for (auto _ : state) {
    const size_t m = i * 4 / 5;  // the magnetometer sample of the same moment (80 vs 100 Hz)
    f.update_imu(s.imu_t[i] + shift, s.gyro[i], s.accel[i]);
    f.update_mag(s.mag_t[m] + shift, s.mag[m]);
    benchmark::DoNotOptimize(f.heading_deg());
    if (++i == s.imu_t.size()) i = 0, shift += 60'000'000'000LL;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_OrientationFilterImuPlusMag);

// The heading stage with either attitude (the `heading` plugin's filter, the
// `compass_heading` plugin's compass): one IMU batch and one magnetometer
// batch of 4 samples per iteration, through its message API (headings and
// orientations built); items are IMU + mag sample pairs, as above.
// streaming: an identified interference model, and audio on in every batch
// (the level and the compensation run per sample): its cost beside none.
void stage_imu_plus_mag(benchmark::State& state, earmag::heading::StageOptions::Estimator estimator,
                        bool streaming = false) {
  const Samples& s = samples();
  earmag::heading::StageOptions options;
  options.estimator = estimator;
  earmag::heading::HeadingStage stage(options, [](const char*) {});
  earmag::msg::Calibration cal;
  cal.device_id("u0/left");
  cal.version(1);
  cal.state(earmag::msg::CALIBRATION_COMMITTED);
  cal.scale_ratio(1);
  stage.on_calibration(cal, kT0);
  if (streaming) {
    earmag::msg::InterferenceModel model;
    model.device_id("u0/left");
    model.version(1);
    model.state(earmag::msg::INTERFERENCE_IDENTIFIED);
    model.radio_offset_x_ut(6.0f);
    model.radio_offset_y_ut(-7.0f);
    model.radio_offset_z_ut(3.0f);
    model.audio_offset_y_ut(2.0f);
    model.build_tau_s(1.5f);
    model.recover_tau_s(2.0f);
    model.residual_ut(0.5f);
    stage.on_interference(model, kT0);
  }
  earmag::msg::ImuBatch imu;
  earmag::msg::MagBatch mag;
  imu.device_id("u0/left");
  imu.user_id("u0");
  mag.device_id("u0/left");
  mag.user_id("u0");
  mag.audio_active(streaming);
  mag.radio_active(streaming);
  mag.audio_volume(0.6f);
  size_t i = 0;
  int64_t shift = 0;
  for (auto _ : state) {
    imu.samples().clear();
    mag.samples().clear();
    for (int k = 0; k < 4; ++k, ++i) {
      if (i == s.mag_t.size()) i = 0, shift += 60'000'000'000LL;
      const size_t j = i * 5 / 4;
      earmag::msg::ImuSample a;
      a.sample_time_ns(s.imu_t[j] + shift);
      a.accel_x_mps2(static_cast<float>(s.accel[j].x()));
      a.accel_y_mps2(static_cast<float>(s.accel[j].y()));
      a.accel_z_mps2(static_cast<float>(s.accel[j].z()));
      a.gyro_x_radps(static_cast<float>(s.gyro[j].x()));
      a.gyro_y_radps(static_cast<float>(s.gyro[j].y()));
      a.gyro_z_radps(static_cast<float>(s.gyro[j].z()));
      imu.samples().push_back(a);
      earmag::msg::MagSample b;
      b.sample_time_ns(s.mag_t[i] + shift);
      b.x_ut(static_cast<float>(s.mag[i].x()));
      b.y_ut(static_cast<float>(s.mag[i].y()));
      b.z_ut(static_cast<float>(s.mag[i].z()));
      mag.samples().push_back(b);
    }
    const int64_t now = mag.samples().back().sample_time_ns();
    benchmark::DoNotOptimize(stage.on_imu(imu, now));
    benchmark::DoNotOptimize(stage.on_mag(mag, now));
  }
  state.SetItemsProcessed(state.iterations() * 4);
}
void BM_FilterStageImuPlusMag(benchmark::State& state) {
  stage_imu_plus_mag(state, earmag::heading::StageOptions::Estimator::kFilter);
}
void BM_CompassStageImuPlusMag(benchmark::State& state) {
  stage_imu_plus_mag(state, earmag::heading::StageOptions::Estimator::kCompass);
}
void BM_FilterStageImuPlusMagStreaming(benchmark::State& state) {
  stage_imu_plus_mag(state, earmag::heading::StageOptions::Estimator::kFilter, true);
}
BENCHMARK(BM_FilterStageImuPlusMag);
BENCHMARK(BM_FilterStageImuPlusMagStreaming);
BENCHMARK(BM_CompassStageImuPlusMag);

}  // namespace

BENCHMARK_MAIN();
