// SPDX-License-Identifier: MIT
// One SAC update (critic step, Polyak update, actor step) at the point-robot and cheetah sizes of
// the reference (docs/algorithm.md §1.12), on a fixed random batch, as the PyTorch peer in bench/compare/ does.
#include <simbelief/nn/mlp.hpp>
#include <simbelief/rl/sac.hpp>
#include <simbelief/rl/tanh_gaussian_policy.hpp>
#include <simbelief/rl/twin_critic.hpp>

#include "peak.hpp"

namespace sb = simbelief;
using Agent = sb::SAC<sb::TanhGaussianPolicy<sb::MLP>, sb::TwinCritic<sb::MLP>>;

namespace {
// FLOPs our update performs (dense layers only), counted as the code runs them. Critic step: pi(x')
// and both target Qs forward; both Qs forward, weight gradients, input gradients from layer 2 on.
// Actor step: pi forward; both Qs forward and input gradients (critics frozen) down to layer 2 plus
// only the action rows of layer 1; pi weight gradients and input gradients from layer 2 on.
double sac_update_flops(sb::Index obs, sb::Index act, const std::vector<sb::Index>& hidden, sb::Index rows) {
  auto layers = [&](sb::Index in, sb::Index out) {
    std::vector<std::pair<double, double>> l;
    sb::Index prev = in;
    for (sb::Index h : hidden) { l.emplace_back(double(prev), double(h)); prev = h; }
    l.emplace_back(double(prev), double(out));
    return l;
  };
  const auto pi = layers(obs, 2 * act), q = layers(obs + act, 1);
  auto fwd = [&](const auto& net) { double f = 0; for (auto [i, o] : net) f += 2 * i * o; return f * double(rows); };
  auto first = [&](const auto& net) { return 2 * net.front().first * net.front().second * double(rows); };
  const double critic_step = fwd(pi) + 2 * fwd(q) + 2 * (fwd(q) + fwd(q) + (fwd(q) - first(q)));
  const double action_rows_of_first = 2 * double(act) * q.front().second * double(rows);
  const double actor_step =
      fwd(pi) + 2 * (fwd(q) + (fwd(q) - first(q) + action_rows_of_first)) + (fwd(pi) + (fwd(pi) - first(pi)));
  return critic_step + actor_step;
}

Agent::Config reference_config(std::vector<sb::Index> hidden) {
  Agent::Config c;
  c.policy.net = {.hidden = hidden, .init = sb::InitScheme::rlkit, .last_layer_init = 1e-3};
  c.critic.net = {.hidden = hidden, .init = sb::InitScheme::rlkit, .last_layer_init = 3e-3};
  c.policy_optimizer.lr = 3e-4;
  c.critic_optimizer.lr = 3e-4;
  c.alpha = 0.2;
  c.grad_clip_value = 18;
  return c;
}

void run_sac(benchmark::State& state, sb::Index obs, sb::Index act, std::vector<sb::Index> hidden) {
  const sb::Index rows = state.range(0);
  sb::Rng rng(7);
  Agent agent({.obs = obs, .act = act}, reference_config(hidden), rng);
  sb::Batch<float> batch;
  batch.resize(obs, act, rows);
  sb::fill_standard_normal(batch.obs, rng);
  sb::fill_standard_normal(batch.next_obs, rng);
  sb::fill_uniform(batch.action, rng, -1, 1);
  sb::fill_standard_normal(batch.reward, rng);
  batch.terminal.setZero();
  for (int i = 0; i < 20; ++i) agent.update(batch, rng);  // warm-up: buffers sized, caches hot
  for (auto _ : state) {
    sb::SACStats s = agent.update(batch, rng);
    benchmark::DoNotOptimize(s);
  }
  state.counters["updates_per_s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  sb::bench::set_flop_counters(state, sac_update_flops(obs, act, hidden, rows));
}
}  // namespace

static void BM_SACUpdatePoint(benchmark::State& state) { run_sac(state, 23, 2, {128, 128}); }
static void BM_SACUpdateCheetah(benchmark::State& state) { run_sac(state, 41, 6, {128, 128, 128}); }
BENCHMARK(BM_SACUpdatePoint)->Arg(256)->Arg(4096)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SACUpdateCheetah)->Arg(256)->Arg(4096)->Unit(benchmark::kMillisecond)->UseRealTime();

BENCHMARK_MAIN();
