// SPDX-License-Identifier: MIT
// Single-core FP32 FMA peak of this CPU, measured with a register-resident loop, and the
// fraction_of_peak counter every FLOP-counted benchmark reports against it.
#pragma once
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdint>
#if defined(__AVX512F__) || defined(__AVX2__)
#include <immintrin.h>
#endif

namespace simbelief::bench {

/// Runs `iterations` rounds of 16 independent FMA chains; returns the FLOPs executed. The chains are
/// independent so both FMA pipes stay busy despite the 4-cycle latency.
inline double fma_kernel(std::int64_t iterations, float* sink) {
#if defined(__AVX512F__)
  constexpr int lanes = 16;
  __m512 acc[16];
  for (int i = 0; i < 16; ++i) acc[i] = _mm512_set1_ps(float(i) * 1e-3f);
  const __m512 mul = _mm512_set1_ps(0.999999f), add = _mm512_set1_ps(1e-7f);
  for (std::int64_t k = 0; k < iterations; ++k)
    for (int i = 0; i < 16; ++i) acc[i] = _mm512_fmadd_ps(acc[i], mul, add);
  __m512 total = acc[0];
  for (int i = 1; i < 16; ++i) total = _mm512_add_ps(total, acc[i]);
  *sink = _mm512_reduce_add_ps(total);
#elif defined(__AVX2__) && defined(__FMA__)
  constexpr int lanes = 8;
  __m256 acc[16];
  for (int i = 0; i < 16; ++i) acc[i] = _mm256_set1_ps(float(i) * 1e-3f);
  const __m256 mul = _mm256_set1_ps(0.999999f), add = _mm256_set1_ps(1e-7f);
  for (std::int64_t k = 0; k < iterations; ++k)
    for (int i = 0; i < 16; ++i) acc[i] = _mm256_fmadd_ps(acc[i], mul, add);
  float out[8];
  __m256 total = acc[0];
  for (int i = 1; i < 16; ++i) total = _mm256_add_ps(total, acc[i]);
  _mm256_storeu_ps(out, total);
  *sink = out[0] + out[1] + out[2] + out[3] + out[4] + out[5] + out[6] + out[7];
#else
  constexpr int lanes = 1;
  float acc[16];
  for (int i = 0; i < 16; ++i) acc[i] = float(i) * 1e-3f;
  for (std::int64_t k = 0; k < iterations; ++k)
    for (int i = 0; i < 16; ++i) acc[i] = acc[i] * 0.999999f + 1e-7f;
  float total = 0;
  for (int i = 0; i < 16; ++i) total += acc[i];
  *sink = total;
#endif
  return 2.0 * lanes * 16.0 * double(iterations);
}

/// FLOP/s of fma_kernel on this core: the best of five ~40 ms runs, measured once per process.
inline double measured_peak_flops() {
  static const double peak = [] {
    float sink = 0;
    double best = 0;
    fma_kernel(1 << 20, &sink);  // warm up the clock
    for (int rep = 0; rep < 5; ++rep) {
      const auto t0 = std::chrono::steady_clock::now();
      const double flops = fma_kernel(std::int64_t(1) << 22, &sink);
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (flops / s > best) best = flops / s;
    }
    benchmark::DoNotOptimize(sink);
    return best;
  }();
  return peak;
}

/// Sets `fraction_of_peak` (achieved FLOP/s over measured_peak_flops) and `GFLOPS` from the FLOPs
/// one iteration performs.
inline void set_flop_counters(benchmark::State& state, double flops_per_iteration) {
  const double total = flops_per_iteration * double(state.iterations());
  state.counters["GFLOPS"] = benchmark::Counter(total * 1e-9, benchmark::Counter::kIsRate);
  state.counters["fraction_of_peak"] =
      benchmark::Counter(total / measured_peak_flops(), benchmark::Counter::kIsRate);
}

}  // namespace simbelief::bench
