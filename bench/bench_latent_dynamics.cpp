// SPDX-License-Identifier: MIT
// LatentDynamics::loss_and_gradients (L_dyn, paper eq. 4) + zero_grad at 4096 rows for the point-robot
// shapes: d_o 3, d_a 2, K 10, F 50, action embedding 0, T_l trunk MLP {64} relu output (32 wide,
// LayerNorm), R_l MLP {64, 32}, I_l BatchNormMLP {64, 64}, g {64, 64} ELU.
#include <simbelief/model/latent_dynamics.hpp>

#include <vector>

#include "peak.hpp"

namespace sb = simbelief;

namespace {
struct Dense {
  double rows, in, out;
  bool input_grad;  // whether backward computes dL/dx of this layer
};

// Forward, weight gradient and (where computed) input gradient each cost 2 * rows * in * out.
double dense_flops(const std::vector<Dense>& layers) {
  double f = 0;
  for (const Dense& l : layers) f += 2.0 * l.rows * l.in * l.out * (l.input_grad ? 3.0 : 2.0);
  return f;
}
}  // namespace

static void BM_LatentDynamicsLoss(benchmark::State& state) {
  const sb::Index rows = state.range(0), d_o = 3, d_a = 2, K = 10, F = 50;
  using Dynamics = sb::LatentDynamics<sb::MLP, sb::MLP, sb::BatchNormMLP>;
  Dynamics::Config c;
  c.transition = {.hidden = {64}, .output_activation = sb::Activation::relu};
  c.reward = {.hidden = {64, 32}};
  c.inverse = {.hidden = {64, 64}};
  c.action_embedding = 0;
  sb::Rng rng(1);
  Dynamics dyn({.obs = d_o, .act = d_a}, K, c, rng);
  sb::Matrix<float> o(d_o, rows), a(d_a, rows), r(1, rows), o_next(d_o, rows), z(K, rows), z_next(K, rows);
  sb::fill_uniform(o, rng, -1.0, 1.0);
  sb::fill_uniform(o_next, rng, -1.0, 1.0);
  sb::fill_uniform(a, rng, -1.0, 1.0);
  sb::fill_uniform(r, rng, 0.0, 1.0);
  sb::fill_standard_normal(z, rng);
  sb::fill_standard_normal(z_next, rng);
  dyn.loss_and_gradients(o, a, r, o_next, z, z_next);
  dyn.zero_grad();
  for (auto _ : state) {
    const sb::DynamicsStats stats = dyn.loss_and_gradients(o, a, r, o_next, z, z_next);
    benchmark::DoNotOptimize(stats.total);
    dyn.zero_grad();
  }
  const double n = double(rows), n2 = 2.0 * n, aug = 32, s = double(F + K);
  const std::vector<Dense> layers{
      {n2, d_o, 64, false}, {n2, 64, 64, true}, {n2, 64, double(F), true},  // g on [o, o']
      {n, s, aug, true},    {n, aug, 64, true}, {n, 64, 32, true},           // T_l extractor, trunk
      {n, 32, 2.0 * F, true},                                                // T_l mean/std head
      {n, s, aug, true},    {n, aug, 64, true}, {n, 64, 32, true}, {n, 32, 1, true},  // R_l
      {n, 2 * s, 64, true}, {n, 64, 64, true},  {n, 64, double(d_a), true}};          // I_l
  state.counters["rows_per_s"] = benchmark::Counter(n * double(state.iterations()), benchmark::Counter::kIsRate);
  sb::bench::set_flop_counters(state, dense_flops(layers));
}
BENCHMARK(BM_LatentDynamicsLoss)->Arg(4096)->Unit(benchmark::kMillisecond)->UseRealTime();

BENCHMARK_MAIN();
