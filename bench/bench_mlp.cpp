// SPDX-License-Identifier: MIT
// MLP forward + backward (with parameter gradients) at 4096 rows for the point-robot policy shape
// 23->128->128->2 and the cheetah critic-like shape 41->128->128->128->6; and the three products of
// one dense layer (forward, weight gradient, input gradient) through detail::gemm_accumulate (our
// own AVX-512 kernel where the build has it) beside Eigen's product on the same operands; and the
// MLP pass over 4,096 columns at once against chunks of fewer columns (BM_MLPChunkedPasses).
#include <simbelief/detail/gemm.hpp>
#include <simbelief/nn/mlp.hpp>

#include "peak.hpp"

#include <vector>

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

// The same forward + backward over 4,096 columns, as one pass or as 4,096 / C passes over chunks of
// C columns (arguments: C, input width; hidden [128, 128], output 2), starting from cold caches (a
// 64 MB sweep, untimed, before each repetition, as inside an RL update). A chunk's activations stay
// in L2 from one layer to the next: this measures what column-chunked network passes could gain.
// (The chunked passes here recompute nothing but also keep no activations of earlier chunks, so
// the gain is an upper bound.)
static void BM_MLPChunkedPasses(benchmark::State& state) {
  const sb::Index chunk = state.range(0), in = state.range(1), n = 4096;
  sb::Rng rng(3);
  sb::MLP net(in, 2, {.hidden = {128, 128}}, rng);
  sb::Matrix<float> x(in, n), dy(2, n);
  sb::fill_standard_normal(x, rng);
  sb::fill_standard_normal(dy, rng);
  std::vector<float> sweep(std::size_t(16) << 20, 1.0f);
  for (auto _ : state) {
    state.PauseTiming();
    float sum = 0;
    for (std::size_t i = 0; i < sweep.size(); i += 16) sum += sweep[i];
    benchmark::DoNotOptimize(sum);
    state.ResumeTiming();
    for (sb::Index c = 0; c < n; c += chunk) {
      benchmark::DoNotOptimize(net.forward(x.middleCols(c, chunk)).data());
      benchmark::DoNotOptimize(net.backward(dy.middleCols(c, chunk)).data());
    }
  }
  sb::bench::set_flop_counters(state, 3.0 * net.forward_flops(n));
}
BENCHMARK(BM_MLPChunkedPasses)
    ->ArgsProduct({{4096, 1024, 512, 256}, {25, 128}})
    ->Unit(benchmark::kMillisecond);

// Args: out, in, rows, product (0 forward Y += W X, 1 weight gradient dW += dZ X^T, 2 input gradient
// dX = W^T dZ), peer (0 gemm_accumulate, 1 Eigen's `noalias() +=` product, no blocking, 2 gemm_accumulate
// on bfloat16 operands where the build has AVX512-BF16).
static void BM_LayerProduct(benchmark::State& state) {
  const sb::Index out = state.range(0), in = state.range(1), rows = state.range(2);
  const int product = int(state.range(3));
  const bool eigen = state.range(4) == 1;
  // peer 2: our kernel on bfloat16 operands (ProductPrecision::bfloat16)
  const sb::ProductPrecision precision =
      state.range(4) == 2 ? sb::ProductPrecision::bfloat16 : sb::ProductPrecision::float32;
  sb::Rng rng(2);
  sb::Matrix<float> w(out, in), x(in, rows), dz(out, rows);
  sb::fill_standard_normal(w, rng);
  sb::fill_standard_normal(x, rng);
  sb::fill_standard_normal(dz, rng);
  sb::Matrix<float> y = sb::Matrix<float>::Zero(out, rows), dw = sb::Matrix<float>::Zero(out, in),
                    dx = sb::Matrix<float>::Zero(in, rows);
  for (auto _ : state) {
    if (product == 0) {
      if (eigen) y.noalias() += w * x;
      else sb::detail::gemm_accumulate(y, w, x, precision);
      benchmark::DoNotOptimize(y.data());
    } else if (product == 1) {
      if (eigen) dw.noalias() += dz * x.transpose();
      else sb::detail::gemm_accumulate(dw, dz, x.transpose(), precision);
      benchmark::DoNotOptimize(dw.data());
    } else {
      if (eigen) dx.noalias() = w.transpose() * dz;
      else sb::detail::gemm_assign(dx, w.transpose(), dz, precision);
      benchmark::DoNotOptimize(dx.data());
    }
    benchmark::ClobberMemory();
  }
  state.SetLabel(eigen ? "eigen" : state.range(4) == 2 ? "gemm_accumulate bfloat16" : "gemm_accumulate");
  sb::bench::set_flop_counters(state, 2.0 * double(out) * double(in) * double(rows));
}
static void layer_shapes(benchmark::internal::Benchmark* b) {
  // The 128-wide critic/policy layers, a first layer, the 64/50-wide latent-model layers, a narrow head.
  for (const auto& [out, in] : std::vector<std::pair<int, int>>{{128, 128}, {128, 25}, {64, 50}, {20, 64}, {4, 128}})
    for (int product = 0; product < 3; ++product)
      for (int peer = 0; peer < (sb::detail::bf16_products_available ? 3 : 2); ++peer)
        b->Args({out, in, 4096, product, peer});
}
BENCHMARK(BM_LayerProduct)->Apply(layer_shapes)->Unit(benchmark::kMicrosecond)->UseRealTime();

BENCHMARK_MAIN();
