# Benchmarks across stages (Google Benchmark).
if(EARMAG_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  # The fitters side by side on the same references.
  add_executable(fit_bench fit_bench.cpp)
  target_link_libraries(fit_bench PRIVATE benchmark::benchmark earmag_offset_fit_core
    earmag_sphere_fit_core earmag_fixed_heading_fit_core earmag_warnings)
endif()
