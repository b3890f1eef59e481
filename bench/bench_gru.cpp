// SPDX-License-Identifier: MIT
// BasicGRU forward_sequence + backward_sequence (BPTT) at the reference's context-encoder sizes.
#include <benchmark/benchmark.h>
#include <simbelief/core/random.hpp>
#include <simbelief/nn/gru.hpp>

namespace {
using simbelief::Index;

// Args: {sequences B, steps T, input dim, hidden H}. GEMM FLOPs: forward 2*3H*(in + H)*T*B (input and
// recurrent products), backward twice that (weight gradients, and dL/dx and dL/dh).
void BM_GRUForwardBackward(benchmark::State& state) {
  const Index B = state.range(0), T = state.range(1), in = state.range(2), H = state.range(3);
  simbelief::Rng rng(42);
  simbelief::GRU gru(in, H, {}, rng);
  Eigen::MatrixXf x(in, T * B), d_states(H, (T + 1) * B);
  simbelief::fill_uniform(x, rng, -1.0, 1.0);
  simbelief::fill_uniform(d_states, rng, -1.0, 1.0);
  gru.forward_sequence(x, B);  // warm-up: sizes the caches (tens of MB, first-touch page faults)
  gru.backward_sequence(d_states);
  for (auto _ : state) {
    gru.zero_grad();
    const Eigen::MatrixXf& states = gru.forward_sequence(x, B);
    benchmark::DoNotOptimize(states.data());
    const Eigen::MatrixXf& dx = gru.backward_sequence(d_states);
    benchmark::DoNotOptimize(dx.data());
    benchmark::DoNotOptimize(gru.gradients().data());
    benchmark::ClobberMemory();
  }
  const double forward_flops = 2.0 * 3.0 * double(H) * double(in + H) * double(T * B);
  const double iterations = double(state.iterations());
  state.counters["sequences_per_second"] = benchmark::Counter(double(B) * iterations, benchmark::Counter::kIsRate);
  state.counters["GFLOPS"] = benchmark::Counter(3.0 * forward_flops * iterations * 1e-9, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_GRUForwardBackward)->Args({32, 120, 40, 128})->Args({32, 400, 64, 128})->Unit(benchmark::kMillisecond);
}  // namespace

BENCHMARK_MAIN();
