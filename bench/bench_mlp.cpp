// SPDX-License-Identifier: MIT
// MLP forward + backward (with parameter gradients) at 4096 rows for the point-robot policy shape
// 23->128->128->2 and the cheetah critic-like shape 41->128->128->128->6.
#include <simbelief/nn/mlp.hpp>

#include "peak.hpp"

namespace sb = simbelief;

static void run_mlp(benchmark::State& state, sb::Index in, std::vector<sb::Index> hidden, sb::Index out) {
  const sb::Index rows = state.range(0);
  sb::Rng rng(1);
  sb::MLP net(in, out, {.hidden = hidden}, rng);
  sb::Matrix<float> x(in, rows), dy(out, rows);
  sb::fill_standard_normal(x, rng);
  sb::fill_standard_normal(dy, rng);
  net.forward(x);
  net.backward(dy);
  for (auto _ : state) {
    benchmark::DoNotOptimize(net.forward(x).data());
    benchmark::DoNotOptimize(net.backward(dy).data());
  }
  state.counters["rows_per_s"] = benchmark::Counter(double(rows * state.iterations()), benchmark::Counter::kIsRate);
  // forward, weight gradients and input gradients each cost 2 * rows * in * out per layer
  sb::bench::set_flop_counters(state, 3.0 * net.forward_flops(rows));
}

static void BM_MLPForwardBackwardPoint(benchmark::State& state) { run_mlp(state, 23, {128, 128}, 2); }
static void BM_MLPForwardBackwardCheetah(benchmark::State& state) { run_mlp(state, 41, {128, 128, 128}, 6); }
BENCHMARK(BM_MLPForwardBackwardPoint)->Arg(4096)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MLPForwardBackwardCheetah)->Arg(4096)->Unit(benchmark::kMillisecond)->UseRealTime();

BENCHMARK_MAIN();
