// SPDX-License-Identifier: MIT
// The SimBelief training loop at the reference point-robot sizes: one full RL update at 4096 rows
// (critic step, latent dynamics + bisimulation + KL step, actor step), one collected meta-episode,
// and one full iteration of the `reference` schedule (25 meta-episodes, 1000 RL updates, 25 VAE
// updates; the VAE updates run beside the RL updates with threads = 2).
#include <simbelief/simbelief.hpp>
#include <simbelief/training/meta_trainer.hpp>

#include "peak.hpp"

namespace sb = simbelief;
using Trainer = sb::MetaTrainer<sb::PointRobotTasks>;

namespace {
Trainer::Config reference_config() {
  Trainer::Config c;
  auto& e = c.learner.vae.encoder;
  e.action_embedding = 0;
  e.reward_embedding = 8;
  c.learner.vae.decoder.hidden = {64, 32};
  c.learner.vae.kl_weight = 0.1;
  c.learner.dynamics.reward = {.hidden = {64, 32}};
  c.learner.dynamics.transition = {.hidden = {64}, .output_activation = sb::Activation::relu};
  c.learner.dynamics.inverse = {.hidden = {64, 64}};
  c.learner.dynamics.action_embedding = 0;
  c.agent.policy.net = {.hidden = {128, 128}, .init = sb::InitScheme::rlkit, .last_layer_init = 1e-3};
  c.agent.critic.net = {.hidden = {128, 128}, .init = sb::InitScheme::rlkit, .last_layer_init = 3e-3};
  c.agent.policy_optimizer.lr = c.agent.critic_optimizer.lr = 7e-5;
  c.agent.gamma = 0.9;
  c.agent.alpha = 0.01;
  c.agent.grad_clip_value = 18;
  c.iterations = 1000000;
  return c;
}

Trainer make_trainer(Trainer::Config c, sb::Rng& rng) {
  sb::PointRobotTasks tasks({.num_tasks = 100, .num_train = 80, .num_eval = 20}, rng);
  return Trainer(tasks, std::move(c), rng);
}
}  // namespace

static void BM_RLUpdate(benchmark::State& state) {
  sb::Rng rng(1);
  Trainer::Config c = reference_config();
  c.batch_per_task = state.range(0) / 16;
  c.threads = state.range(1);
  c.initial_rollouts = 2;
  Trainer trainer = make_trainer(c, rng);
  for (sb::Index t = 0; t < 80; ++t) trainer.collect_meta_episode(t, true, rng);
  for (int i = 0; i < 3; ++i) trainer.rl_update_once(rng);
  for (auto _ : state) benchmark::DoNotOptimize(trainer.rl_update_once(rng));
  state.counters["updates_per_s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RLUpdate)->Args({4096, 1})->Args({4096, 2})->Args({1024, 1})->Args({1024, 2})->Unit(benchmark::kMillisecond)->UseRealTime();

static void BM_CollectMetaEpisode(benchmark::State& state) {
  sb::Rng rng(2);
  Trainer trainer = make_trainer(reference_config(), rng);
  for (auto _ : state) trainer.collect_meta_episode(0, false, rng);
  state.counters["env_steps_per_s"] = benchmark::Counter(120.0 * double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_CollectMetaEpisode)->Unit(benchmark::kMillisecond)->UseRealTime();

static void BM_ReferenceIteration(benchmark::State& state) {
  sb::Rng rng(3);
  Trainer::Config c = reference_config();
  c.threads = state.range(0);
  Trainer trainer = make_trainer(c, rng);
  trainer.step(rng);  // the first iteration also fills the initial pool
  for (auto _ : state) trainer.step(rng);
  const auto& s = trainer.last_stats();
  state.counters["collection_s"] = s.collection_seconds;
  state.counters["rl_updates_s"] = s.rl_seconds;
  state.counters["vae_updates_s"] = s.vae_seconds;
}
BENCHMARK(BM_ReferenceIteration)->Arg(1)->Arg(2)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

BENCHMARK_MAIN();
