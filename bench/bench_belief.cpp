// SPDX-License-Identifier: MIT
// VAE<GRU> ELBO: one full loss_and_gradients + zero_grad (no optimizer step) at the reference's
// point-robot and cheetah sizes (32 sequences = 16 tasks x 2 meta-episodes).
#include <benchmark/benchmark.h>
#include <simbelief/belief/bisimulation.hpp>
#include <simbelief/belief/vae.hpp>

#include <vector>

#include "peak.hpp"

namespace {
using simbelief::Index;

struct Setup {
  Index steps, sequences, obs, act, latent, action_embedding, state_embedding, reward_embedding;
  std::vector<Index> decoder_hidden;
};

// GEMM FLOPs the code performs (elementwise work not counted). Forward cost f of each product;
// a product with parameter and input gradients costs 3f in all, one without the input gradient 2f.
// Encoder: extractors 2f (their input gradient is skipped), GRU 3f, heads 3f. Decoder: extractor 2f,
// the split first layer A = W_z Z and B = W_e E 3f each (O(T) per sequence), layers 2.. 3f per pair
// on S (T+1) T pairs (O(T^2) per sequence; the zero-weight padding of the last chunk not counted).
double flop_model(const Setup& s, const simbelief::VAE<simbelief::GRU>& vae) {
  const double TS = double(s.steps * s.sequences), T1S = double((s.steps + 1) * s.sequences);
  const double H = double(vae.encoder().hidden_dim()), K = double(s.latent), in = double(vae.encoder().input_dim());
  const double extractors = 2.0 * TS * double(s.act * s.action_embedding + s.obs * s.state_embedding +
                                              s.reward_embedding);
  const double gru = 2.0 * 3.0 * H * (in + H) * TS, heads = 2.0 * 2.0 * K * H * T1S;
  const double E = 32.0, h1 = double(s.decoder_hidden.front());
  const double dec_extractor = 2.0 * double(s.obs) * E * TS, first = 2.0 * h1 * (K * T1S + E * TS);
  const double pairs = double(s.sequences) * double(s.steps + 1) * double(s.steps);
  return 2.0 * extractors + 3.0 * gru + 3.0 * heads + 2.0 * dec_extractor + 3.0 * first +
         3.0 * pairs * vae.decoder().pair_forward_flops();
}

void run_elbo(benchmark::State& state, const Setup& s) {
  simbelief::Rng rng(42);
  simbelief::VAE<simbelief::GRU> vae({.obs = s.obs, .act = s.act},
                                     {.encoder = {.latent_dim = s.latent,
                                                  .action_embedding = s.action_embedding,
                                                  .state_embedding = s.state_embedding,
                                                  .reward_embedding = s.reward_embedding},
                                      .decoder = {.state_embedding = 32, .hidden = s.decoder_hidden}},
                                     rng);
  simbelief::SequenceBatch<float> batch;
  batch.resize({.obs = s.obs, .act = s.act}, s.steps, s.sequences);
  simbelief::fill_uniform(batch.actions, rng, -1.0, 1.0);
  simbelief::fill_uniform(batch.next_obs, rng, -1.0, 1.0);
  simbelief::fill_uniform(batch.rewards, rng, 0.0, 1.0);
  vae.loss_and_gradients(batch, rng);  // warm-up: sizes every buffer
  vae.zero_grad();
  for (auto _ : state) {
    const simbelief::ElboStats stats = vae.loss_and_gradients(batch, rng);
    benchmark::DoNotOptimize(stats.total);
    benchmark::DoNotOptimize(vae.gradients(0).data());
    vae.zero_grad();
    benchmark::ClobberMemory();
  }
  simbelief::bench::set_flop_counters(state, flop_model(s, vae));
  const double pairs = double(s.sequences) * double(s.steps + 1) * double(s.steps);
  state.counters["pairs_per_second"] =
      benchmark::Counter(pairs * double(state.iterations()), benchmark::Counter::kIsRate);
}

// Point-Robot-Sparse: T = 120, d_o = 3, d_a = 2, K = 10, embeddings 0/32/8, decoder {64, 32}.
void BM_ELBOPoint(benchmark::State& state) { run_elbo(state, {120, 32, 3, 2, 10, 0, 32, 8, {64, 32}}); }
// Cheetah-Vel-Sparse: T = 400, d_o = 21, d_a = 6, K = 10, embeddings 16/32/16, decoder {64, 64}.
void BM_ELBOCheetah(benchmark::State& state) { run_elbo(state, {400, 32, 21, 6, 10, 16, 32, 16, {64, 64}}); }

BENCHMARK(BM_ELBOPoint)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ELBOCheetah)->Unit(benchmark::kMillisecond)->UseRealTime();

// L_bisim in the reference form at the RL batch size (16 tasks x 256 rows, K = 10, F = 50): the
// dynamics-distance target from given predictions, then the loss and dL/dz (the no-gradient
// network predictions are part of BM_RLUpdate in bench_meta_trainer).
void BM_BisimLoss(benchmark::State& state) {
  const simbelief::Index tasks = 16, per_task = state.range(0) / 16, n = tasks * per_task, k = 10, f = 50, a = 2;
  simbelief::Rng rng(5);
  auto random = [&](simbelief::Index r, simbelief::Index c) {
    simbelief::Matrix<float> m(r, c);
    simbelief::fill_standard_normal(m, rng);
    return m;
  };
  const simbelief::Matrix<float> z = random(k, n), r_i = random(1, n), r_j = random(1, n), mu_i = random(f, n),
                                 mu_j = random(f, n), inv_i = random(a, n), inv_j = random(a, n);
  const simbelief::Matrix<float> sd_i = random(f, n).cwiseAbs(), sd_j = random(f, n).cwiseAbs();
  simbelief::Matrix<float> distance, d_z;
  const auto partner = simbelief::bisim_partners(tasks, per_task, simbelief::BisimPairing::task_reversal, rng);
  for (auto _ : state) {
    simbelief::bisim_target<float>(r_i, r_j, mu_i, sd_i, mu_j, sd_j, inv_i, inv_j, simbelief::BisimW2::per_dimension,
                                   distance);
    benchmark::DoNotOptimize(simbelief::bisim_loss<float>(z, partner, distance, simbelief::BisimLossForm::global_norm, d_z));
  }
  state.counters["rows_per_s"] = benchmark::Counter(double(n) * double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_BisimLoss)->Arg(4096)->Unit(benchmark::kMicrosecond)->UseRealTime();
}  // namespace

BENCHMARK_MAIN();
