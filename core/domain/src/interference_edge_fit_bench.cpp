// What one audio edge's fit costs (interference_edge_fit.h): the 12 s window
// interference_fit gives it (2 s before, 10 s after, 80 Hz magnetometer,
// 100 Hz gyro) with the head turning, full search and the early check's
// single time constant. interference_fit runs one full fit per edge per bud
// and one early check per audio start.
//
//   build/bin/interference_edge_fit_bench
#include "earmag/domain/interference_edge_fit.h"

#include <benchmark/benchmark.h>

#include <Eigen/Geometry>

#include <cmath>
#include <random>

namespace {

earmag::domain::EdgeWindow window() {
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 0.5);
  earmag::domain::EdgeWindow w;
  w.edge_s = 2.0;
  const Eigen::Vector3d h(25.0, -40.0, 12.0), e0(18.0, 3.0, -45.0), o(6.0, -7.0, 3.0);
  const Eigen::Vector3d axis = Eigen::Vector3d(0.2, 0.3, 1.0).normalized();
  for (int i = 0; i <= 1200; ++i) w.add_gyro(i * 0.01, axis * 0.3);
  for (int i = 0; i < 960; ++i) {
    const double t = i / 80.0;
    const double x = t < w.edge_s ? 0.0 : 1.0 - std::exp(-(t - w.edge_s) / 1.5);
    w.add_mag(t, h + Eigen::AngleAxisd(-0.3 * t, axis) * e0 + x * o + Eigen::Vector3d(n(rng), n(rng), n(rng)));
  }
  return w;
}

void BM_EdgeFitFullSearch(benchmark::State& state) {
  const earmag::domain::EdgeWindow w = window();
  for (auto _ : state) benchmark::DoNotOptimize(earmag::domain::fit_edge(w));
}
void BM_EdgeFitGivenTimeConstant(benchmark::State& state) {
  const earmag::domain::EdgeWindow w = window();
  earmag::domain::EdgeFitOptions o;
  o.min_tau_s = o.max_tau_s = 1.5;
  o.tau_steps = 1;
  for (auto _ : state) benchmark::DoNotOptimize(earmag::domain::fit_edge(w, o));
}
BENCHMARK(BM_EdgeFitFullSearch)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EdgeFitGivenTimeConstant)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
