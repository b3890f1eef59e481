// SPDX-License-Identifier: MIT
// The SimBelief training loop at the reference point-robot sizes: one full RL update at 4096 rows
// (critic step, latent dynamics + bisimulation + KL step, actor step), one collected meta-episode,
// and one full iteration of the `reference` schedule (25 meta-episodes, 1000 RL updates, 25 VAE
// updates; the VAE updates run beside the RL updates with threads = 2).
#include <simbelief/simbelief.hpp>
#include <simbelief/presets/point_robot.hpp>
#include <simbelief/presets/hyperx.hpp>
#include <simbelief/presets/metacure.hpp>
#include <simbelief/presets/pearl.hpp>
#include <simbelief/presets/rl2.hpp>
#include <simbelief/presets/varibad.hpp>
#include <simbelief/training/meta_trainer.hpp>

#include "peak.hpp"

#include <cstdint>
#include <utility>
#include <vector>

namespace sb = simbelief;
using Trainer = sb::MetaTrainer<sb::PointRobotTasks>;

namespace {
// The point-robot reference preset (presets/point_robot.hpp), with one change: `iterations` out of
// reach, so that step() never reports the end of training however many iterations a benchmark runs.
Trainer::Config reference_config() {
  Trainer::Config c = sb::presets::point_robot::reference();
  c.iterations = 1000000;
  return c;
}

// Dense-product FLOPs of one RL update on n rows at the reference point sizes (d_o 3, d_a 2, K 10,
// H 128), by the usual dense-layer count: a layer in -> out costs 2 n in out for its
// forward, the same for its weight gradient and the same for its input gradient, which is skipped
// where nothing needs it (the first layer of psi_l, g, the policy and the critics in the critic
// step). Elementwise work, norms, sampling and Adam are not counted.
using Layers = std::vector<std::pair<double, double>>;  // (in, out) of each dense layer
double forward_flops(const Layers& net, double n) {
  double f = 0;
  for (const auto& [in, out] : net) f += 2 * n * in * out;
  return f;
}
double first_layer_flops(const Layers& net, double n) { return 2 * n * net.front().first * net.front().second; }
double rl_update_flops(double n) {
  const double d_a = 2, K = 10;
  const Layers policy{{23, 128}, {128, 128}, {128, 2 * d_a}}, critic{{25, 128}, {128, 128}, {128, 1}};
  const Layers psi_l{{128, 64}, {64, 64}, {64, 2 * K}}, g{{3, 64}, {64, 64}, {64, 50}};
  const Layers transition{{60, 32}, {32, 64}, {64, 32}, {32, 100}}, reward{{60, 32}, {32, 64}, {64, 32}, {32, 1}};
  const Layers inverse{{120, 64}, {64, 64}, {64, d_a}};
  auto train = [&](const Layers& net, double rows, bool first_input_grad) {  // forward, weight and input gradients
    return 3 * forward_flops(net, rows) - (first_input_grad ? 0 : first_layer_flops(net, rows));
  };
  const double inputs = forward_flops(psi_l, 2 * n);  // psi_l on [h, h']
  const double critic_step = forward_flops(policy, n) + 2 * forward_flops(critic, n) + 2 * train(critic, n, false);
  const double dynamics = train(g, 2 * n, false) + train(transition, n, true) + train(reward, n, true) +
                          train(inverse, n, true);
  const double bisim_targets = 2 * (forward_flops(transition, n) + forward_flops(reward, n) + forward_flops(inverse, n));
  const double psi_l_backward = 2 * forward_flops(psi_l, 2 * n) - first_layer_flops(psi_l, 2 * n);
  const double rebuild = forward_flops(psi_l, n);
  // Actor: critics frozen (input gradients only; the first layer only for the action rows).
  const double frozen_critic = forward_flops(critic, n) - first_layer_flops(critic, n) + 2 * n * 128 * d_a;
  const double actor_step = train(policy, n, false) + 2 * forward_flops(critic, n) + 2 * frozen_critic;
  return inputs + critic_step + dynamics + bisim_targets + psi_l_backward + rebuild + actor_step;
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
  c.products = state.range(2) == 1 ? sb::ProductPrecision::bfloat16 : sb::ProductPrecision::float32;
  c.initial_rollouts = 2;
  Trainer trainer = make_trainer(c, rng);
  for (sb::Index t = 0; t < 80; ++t) trainer.collect_meta_episode(t, true, rng);
  // As inside step(): each update also draws the next one's batch beside its actor step.
  for (int i = 0; i < 3; ++i) trainer.rl_update_once(rng, true);
  for (auto _ : state) benchmark::DoNotOptimize(trainer.rl_update_once(rng, true));
  state.counters["updates_per_s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  const double flops = rl_update_flops(double(state.range(0)));
  sb::bench::set_flop_counters(state, flops);  // peak: one core
  state.counters["gflop_per_update"] = flops * 1e-9;
}
// Args: rows, threads, products (0 float32, 1 bfloat16: only where the build has AVX512-BF16).
static void rl_update_args(benchmark::internal::Benchmark* b) {
  for (const int rows : {4096, 1024})
    for (const int threads : {1, 2})
      for (int products = 0; products < (sb::detail::bf16_products_available ? 2 : 1); ++products)
        b->Args({rows, threads, products});
}
BENCHMARK(BM_RLUpdate)->Apply(rl_update_args)->Unit(benchmark::kMillisecond)->UseRealTime();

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
  c.products = state.range(1) == 1 ? sb::ProductPrecision::bfloat16 : sb::ProductPrecision::float32;
  const auto timed_iteration = sb::Index(state.range(2));
  Trainer trainer = make_trainer(c, rng);
  trainer.step(rng);  // the first iteration also fills the initial pool
  // Later iterations sample their batches from larger buffers (648,000 env steps at iteration 200):
  // fill them as the collections of iterations 2 .. timed_iteration - 1 would (step()'s loop: random
  // train tasks, rollouts_per_task each), without their updates, which change the cost of none of
  // the timed work.
  const auto train_count = std::uint64_t(trainer.tasks().train_tasks().size());
  for (sb::Index i = 2; i < timed_iteration; ++i)
    for (sb::Index k = 0; k < c.tasks_per_iteration; ++k) {
      const auto t = sb::Index(sb::uniform_index(rng, train_count));
      for (sb::Index r = 0; r < c.rollouts_per_task; ++r) trainer.collect_meta_episode(t, false, rng);
    }
  for (auto _ : state) trainer.step(rng);
  const auto& s = trainer.last_stats();
  state.counters["env_steps"] = double(s.env_steps);
  state.counters["collection_s"] = s.collection_seconds;
  state.counters["rl_updates_s"] = s.rl_seconds;
  state.counters["vae_updates_s"] = s.vae_seconds;
  // The RL updates' dense products against the 1-core peak (0.5 would be both cores at peak).
  state.counters["rl_fraction_of_peak"] = rl_update_flops(4096) * 1000 / s.rl_seconds / sb::bench::measured_peak_flops();
}
// Args: threads, products (0 float32, 1 bfloat16 where the build has AVX512-BF16), the iteration
// timed (2: just after the initial pool; 200: the buffers of a 200-iteration run, 2 threads only).
static void iteration_args(benchmark::internal::Benchmark* b) {
  for (const int timed_iteration : {2, 200})
    for (const int threads : {1, 2})
      for (int products = 0; products < (sb::detail::bf16_products_available ? 2 : 1); ++products)
        if (threads == 2 || timed_iteration == 2) b->Args({threads, products, timed_iteration});
}
BENCHMARK(BM_ReferenceIteration)->Apply(iteration_args)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

// One iteration of the point robot's `fast` preset for SimBelief (algorithm 0) and for the baselines
// on the same preset (the matched forms): VariBAD (1, presets/varibad.hpp), HyperX (2,
// presets/hyperx.hpp), PEARL (3, presets/pearl.hpp), RL² (4, presets/rl2.hpp) and MetaCURE (5,
// presets/metacure.hpp; 6 with the SNAIL encoder), side by side in one run: seconds per
// iteration of each at equal sizes, schedule and env steps. Timed just after the initial pool, 2
// threads.
template <class T>
void time_iterations(benchmark::State& state, T& trainer, sb::Rng& rng, const char* label) {
  trainer.step(rng);  // the first iteration also fills the initial pool
  for (auto _ : state) trainer.step(rng);
  const auto& s = trainer.last_stats();
  state.SetLabel(label);
  state.counters["collection_s"] = s.collection_seconds;
  state.counters["rl_updates_s"] = s.rl_seconds;
  state.counters["vae_updates_s"] = s.vae_seconds;
}
static void BM_FastIteration(benchmark::State& state) {
  sb::Rng rng(4);
  Trainer::Config c = sb::presets::point_robot::fast();
  c.iterations = 1000000;
  c.threads = 2;
  if (state.range(0) == 5) {
    sb::PointRobotTasks tasks({.num_tasks = 100, .num_train = 80, .num_eval = 20}, rng);
    sb::MetacureTrainer<sb::PointRobotTasks> trainer(tasks, sb::presets::metacure<sb::PointRobotTasks>(c), rng);
    time_iterations(state, trainer, rng, "metacure (matched, GRU encoder)");
    return;
  }
  if (state.range(0) == 6) {
    using Snail = sb::MetacureTrainer<sb::PointRobotTasks, sb::SAC<sb::TanhGaussianPolicy<sb::MLP>, sb::TwinCritic<sb::MLP>>,
                                      sb::SnailBeliefEncoder<float>>;
    sb::PointRobotTasks tasks({.num_tasks = 100, .num_train = 80, .num_eval = 20}, rng);
    Snail trainer(tasks, sb::presets::metacure<sb::PointRobotTasks, Snail>(c), rng);
    time_iterations(state, trainer, rng, "metacure (matched, SNAIL encoder)");
    return;
  }
  if (state.range(0) == 4) {
    sb::PointRobotTasks tasks({.num_tasks = 100, .num_train = 80, .num_eval = 20}, rng);
    sb::Rl2Trainer<sb::PointRobotTasks> trainer(tasks, sb::presets::rl2<sb::PointRobotTasks>(c), rng);
    time_iterations(state, trainer, rng, "rl2 (matched)");
    return;
  }
  if (state.range(0) == 3) {
    sb::PointRobotTasks tasks({.num_tasks = 100, .num_train = 80, .num_eval = 20}, rng);
    sb::PearlTrainer<sb::PointRobotTasks> trainer(tasks, sb::presets::pearl<sb::PointRobotTasks>(c), rng);
    time_iterations(state, trainer, rng, "pearl (matched)");
    return;
  }
  if (state.range(0) == 2) {
    sb::PointRobotTasks tasks({.num_tasks = 100, .num_train = 80, .num_eval = 20}, rng);
    sb::HyperXTrainer<sb::PointRobotTasks> trainer(
        tasks, sb::presets::hyperx<sb::PointRobotTasks>(c, sb::presets::point_robot::hyperx_bonus()), rng);
    time_iterations(state, trainer, rng, "hyperx (matched)");
    return;
  }
  if (state.range(0) == 1) c = sb::presets::varibad(c);
  Trainer trainer = make_trainer(c, rng);
  time_iterations(state, trainer, rng, state.range(0) == 1 ? "varibad (matched)" : "simbelief");
}
BENCHMARK(BM_FastIteration)->DenseRange(0, 6)->Iterations(3)->Unit(benchmark::kSecond)->UseRealTime();

BENCHMARK_MAIN();
