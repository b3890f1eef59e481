// SPDX-License-Identifier: MIT
// Peak single-core FP32 FMA throughput of this CPU (the denominator of every fraction_of_peak).
#include "peak.hpp"

static void BM_PeakFMA(benchmark::State& state) {
  float sink = 0;
  double flops = 0;
  for (auto _ : state) flops += simbelief::bench::fma_kernel(1 << 16, &sink);
  benchmark::DoNotOptimize(sink);
  state.counters["GFLOPS"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PeakFMA);

// A dependent chain of 1-cycle integer adds: one add per cycle gives the core clock under load.
static void BM_ClockGHz(benchmark::State& state) {
  std::uint64_t x = 1;
  constexpr std::int64_t n = 1 << 20;
  for (auto _ : state) {
    for (std::int64_t i = 0; i < n; ++i) {
      x += std::uint64_t(i);
      asm volatile("" : "+r"(x));
    }
  }
  benchmark::DoNotOptimize(x);
  state.counters["GHz"] = benchmark::Counter(double(n) * double(state.iterations()) * 1e-9, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ClockGHz);

BENCHMARK_MAIN();
