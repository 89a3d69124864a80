// fit_bench: what one calibration costs, per fitter, in microseconds.
//
// Why: the paper (§V-C) argues its calibration is cheap enough to run at
// every phone interaction on a constrained device; a gateway runs it for
// every earbud it serves. These benchmarks measure the same work the
// plugins do for one reference (or one batch of samples) on the synthetic
// data of the tests, so a regression in the solver's cost shows here.
//   fit_bench --benchmark_filter=OffsetFit
#include "fixed_heading_stage.h"
#include "linear_heading_fit.h"
#include "offset_fit_stage.h"
#include "offset_solver.h"
#include "sphere_solver.h"
#include "synthetic_references.h"

#include <benchmark/benchmark.h>

namespace earmag {
namespace {

using fit::synthetic::Bud;
using fit::synthetic::EarthField;
using fit::synthetic::Generator;
using fit::synthetic::Noise;

std::vector<fit::Reference> references(int n) {
  Noise noise;
  noise.phone_heading_deg = 1.0;
  Generator g(Bud{}, EarthField{}, noise, 1);
  return g.references(n, 0, 330, 8);
}

// offset_fit's solver on n references: z and the facing offset free (R too
// in the second variant), the field magnitude as a residual with WMM's
// vertical sign — the plugin's usual model.
void BM_OffsetFitSolve(benchmark::State& state) {
  const auto refs = references(static_cast<int>(state.range(0)));
  offset_fit::SolveOptions o;
  o.estimate_z = true;
  o.estimate_facing_offset = true;
  o.estimate_scale_ratio = state.range(1) != 0;
  o.expected_field_ut = EarthField{}.total();
  o.expected_vertical_ut = -EarthField{}.down_ut;  // WMM's sign: one z root to try
  for (auto _ : state) {
    offset_fit::SolveResult r = offset_fit::solve(refs, o);
    benchmark::DoNotOptimize(r.calibration.offset_ut);
  }
  state.SetLabel(o.estimate_scale_ratio ? "xy,z,phi,R + magnitude" : "xy,z,phi + magnitude");
}
BENCHMARK(BM_OffsetFitSolve)->Args({10, 0})->Args({10, 1})->Args({30, 1})->Unit(benchmark::kMicrosecond);

// The whole stage for the 10th reference: checks, eviction, parameter
// choice, every solve of the σ loop, the decision and the message.
void BM_OffsetFitStageReference(benchmark::State& state) {
  const auto refs = references(10);
  for (auto _ : state) {
    state.PauseTiming();
    offset_fit::OffsetFitStage stage({}, [](const char*) {}, [](const std::string&) {});
    for (size_t k = 0; k + 1 < refs.size(); ++k)
      stage.on_reference(fit::synthetic::to_message(refs[k]), refs[k].sample_time_ns);
    const auto last = fit::synthetic::to_message(refs.back());
    state.ResumeTiming();
    auto out = stage.on_reference(last, refs.back().sample_time_ns);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_OffsetFitStageReference)->Unit(benchmark::kMicrosecond);

void BM_PaperLinearFit(benchmark::State& state) {
  const auto refs = references(static_cast<int>(state.range(0)));
  std::vector<Eigen::Vector2d> xy;
  std::vector<double> h;
  for (const auto& r : refs) {
    xy.emplace_back(r.field_ut.x(), r.field_ut.y());
    h.push_back(r.phone_heading_deg);
  }
  for (auto _ : state) {
    fit::LinearFit f = fit::paper_linear_fit(xy, h);
    benchmark::DoNotOptimize(f.offset_ut);
  }
}
BENCHMARK(BM_PaperLinearFit)->Arg(10)->Unit(benchmark::kMicrosecond);

void BM_SphereFit(benchmark::State& state) {
  Generator g(Bud{}, EarthField{}, Noise{}, 2);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < state.range(0); ++i)
    pts.push_back(g.raw_field({g.uniform(0, 360), g.uniform(-89, 89), g.uniform(-180, 180)}) +
                  Eigen::Vector3d(g.normal(0.3), g.normal(0.3), g.normal(0.3)));
  for (auto _ : state) {
    sphere_fit::SphereFit f = sphere_fit::fit_sphere(pts, sphere_fit::SphereOptions{});
    benchmark::DoNotOptimize(f.center_ut);
  }
}
BENCHMARK(BM_SphereFit)->Arg(100)->Arg(300)->Unit(benchmark::kMicrosecond);

void BM_FixedHeadingOffset(benchmark::State& state) {
  const auto refs = references(1);
  const auto field = domain::wmm_field(domain::FieldSource{}, refs[0].sample_time_ns);
  for (auto _ : state) {
    auto o = fit::fixed_heading_offset(refs[0], refs[0].phone_heading_deg, *field);
    benchmark::DoNotOptimize(o);
  }
}
BENCHMARK(BM_FixedHeadingOffset)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace earmag

BENCHMARK_MAIN();
