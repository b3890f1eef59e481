// SPDX-License-Identifier: MIT
// Env steps per second of the MuJoCo task suites through the adapter (CheetahVelSparse,
// WalkerRandParams) beside a raw mj_step loop on the same compiled model in the same run.
//
// Both loops do the same physics work per env step: write 6 controls, frame_skip mj_step calls, read
// x for the velocity, and an env-style reset (mj_resetData, noise, mj_forward) every H = 200 steps.
// The adapter adds argument checks, clipping, the reward and the observation. Actions are drawn before
// the timed loop. BM_*_Interleaved alternates 1000-step blocks of both loops and times each block with
// the thread's CPU clock, so other processes on a shared machine hit neither; its counter `overhead` =
// adapter CPU time / raw CPU time - 1 (target <= 0.10). (The plain benchmarks' items_per_second are
// also per CPU second, Google Benchmark's default.)
//
// BM_Mujoco{Reach,Push,PickAndPlace}_{Scripted,Random}: env steps per CPU second of the Panda tasks on
// the MuJoCo backends (docs/environments.md §4: ~2,100-2,400 env steps/s measured by the prototype). An env
// step is the task layer's action law (IK) plus 20 MuJoCo substeps of 1/500 s with gravity
// compensation; every 50 steps the episode ends and the next task of the seed-1 task set is reset
// (BM_MujocoPandaReset times a reset and the first step alone). Scripted: the policies of
// env/panda/scripted_policies.hpp (contacts with the cube happen); random: uniform actions.
#include <benchmark/benchmark.h>
#include <simbelief/adapters/mujoco/mujoco.hpp>

#include <ctime>
#include <vector>

namespace sb = simbelief;

namespace {
constexpr int kHorizon = 200;

// CPU seconds of the calling thread (unaffected by other processes).
double thread_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

std::vector<Eigen::VectorXd> make_actions(int n) {
  sb::Rng rng(7);
  std::vector<Eigen::VectorXd> actions(std::size_t(n), Eigen::VectorXd(6));
  for (auto& a : actions)
    for (int i = 0; i < 6; ++i) a[i] = sb::uniform(rng, -1.0, 1.0);
  return actions;
}

// The raw loop's reset: the same work as the adapters' (noise per the env's own rule).
template <class Env>
void raw_reset(sb::MujocoSim& sim, sb::Rng& rng);
template <>
void raw_reset<sb::CheetahVelSparse>(sb::MujocoSim& sim, sb::Rng& rng) {
  mjModel* m = sim.model();
  mjData* d = sim.data();
  mj_resetData(m, d);
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = m->qpos0[i] + sb::uniform(rng, -0.1, 0.1);
  for (int i = 0; i < m->nv; ++i) d->qvel[i] = 0.1 * sb::standard_normal(rng);
  mj_forward(m, d);
}
template <>
void raw_reset<sb::WalkerRandParams>(sb::MujocoSim& sim, sb::Rng& rng) {
  mjModel* m = sim.model();
  mjData* d = sim.data();
  mj_resetData(m, d);
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = m->qpos0[i] + sb::uniform(rng, -0.005, 0.005);
  for (int i = 0; i < m->nv; ++i) d->qvel[i] = sb::uniform(rng, -0.005, 0.005);
  mj_forward(m, d);
}

// Runs `n` env steps starting at action index `k` through the raw loop.
template <class Env>
double raw_block(sb::MujocoSim& sim, int frame_skip, const std::vector<Eigen::VectorXd>& actions, std::size_t& k,
                 int& t, sb::Rng& rng, int n) {
  const mjModel* m = sim.model();
  mjData* d = sim.data();
  double sink = 0;
  for (int s = 0; s < n; ++s) {
    if (t == kHorizon) {
      raw_reset<Env>(sim, rng);
      t = 0;
    }
    const Eigen::VectorXd& a = actions[k++ % actions.size()];
    for (int i = 0; i < 6; ++i) d->ctrl[i] = a[i];
    const double x0 = d->qpos[0];
    for (int f = 0; f < frame_skip; ++f) mj_step(m, d);
    sink += d->qpos[0] - x0;
    ++t;
  }
  return sink;
}

template <class Env>
double adapter_block(Env& env, const std::vector<Eigen::VectorXd>& actions, std::size_t& k, int& t, sb::Rng& rng,
                     int n) {
  double sink = 0;
  for (int s = 0; s < n; ++s) {
    if (t == kHorizon) {
      env.reset(rng);
      t = 0;
    }
    sink += env.step(actions[k++ % actions.size()]).reward;
    ++t;
  }
  return sink + env.observation()[0];
}

template <class Env>
void BM_Adapter(benchmark::State& state) {
  Env env;
  const auto actions = make_actions(4096);
  sb::Rng rng(1);
  env.reset(rng);
  std::size_t k = 0;
  int t = 0;
  for (auto _ : state) benchmark::DoNotOptimize(adapter_block(env, actions, k, t, rng, 1000));
  state.SetItemsProcessed(state.iterations() * 1000);
}

template <class Env>
void BM_Raw(benchmark::State& state) {
  Env env;  // only for its compiled model: the raw loop never calls the adapter
  sb::MujocoSim sim = env.sim();
  const int frame_skip = env.config().frame_skip;
  const auto actions = make_actions(4096);
  sb::Rng rng(1);
  raw_reset<Env>(sim, rng);
  std::size_t k = 0;
  int t = 0;
  for (auto _ : state) benchmark::DoNotOptimize(raw_block<Env>(sim, frame_skip, actions, k, t, rng, 1000));
  state.SetItemsProcessed(state.iterations() * 1000);
}

template <class Env>
void BM_Interleaved(benchmark::State& state) {
  Env env;
  sb::MujocoSim sim = env.sim();
  const int frame_skip = env.config().frame_skip;
  const auto actions = make_actions(4096);
  sb::Rng rng_a(1), rng_r(1);
  env.reset(rng_a);
  raw_reset<Env>(sim, rng_r);
  std::size_t ka = 0, kr = 0;
  int ta = 0, tr = 0;
  double adapter_s = 0, raw_s = 0;
  for (auto _ : state) {
    const double t0 = thread_seconds();
    benchmark::DoNotOptimize(raw_block<Env>(sim, frame_skip, actions, kr, tr, rng_r, 1000));
    const double t1 = thread_seconds();
    benchmark::DoNotOptimize(adapter_block(env, actions, ka, ta, rng_a, 1000));
    const double t2 = thread_seconds();
    raw_s += t1 - t0;
    adapter_s += t2 - t1;
  }
  const double steps = double(state.iterations()) * 1000;
  state.counters["raw_steps_per_s"] = steps / raw_s;
  state.counters["adapter_steps_per_s"] = steps / adapter_s;
  state.counters["overhead"] = adapter_s / raw_s - 1.0;
}
// ---- the Panda tasks on the MuJoCo backends ----
Eigen::VectorXd panda_scripted(const sb::MujocoPandaReach& e) {
  return sb::panda::scripted_reach_action(e.ee_position(), e.goal());
}
Eigen::VectorXd panda_scripted(const sb::MujocoPandaPush& e) {
  return sb::panda::scripted_push_action(e.ee_position(), e.backend().object_state().position, e.goal());
}
Eigen::VectorXd panda_scripted(const sb::MujocoPandaPickAndPlace& e) {
  return sb::panda::scripted_pick_and_place_action(e.ee_position(), e.finger_width(), e.backend().object_state().position,
                                                   e.goal());
}

// Env steps with the scripted (or random) policy, cycling through the task set. Push runs with the
// plain z action (the scripted pusher's setting) unless ZRemap (the reference's default).
template <class Tasks, bool Random, bool ZRemap = false>
void BM_PandaSteps(benchmark::State& state) {
  sb::Rng rng(1);
  typename Tasks::Config config{};
  if constexpr (requires { config.env.z_remap; }) config.env.z_remap = ZRemap;
  const Tasks tasks(config, rng);
  auto env = tasks.make_environment();
  sb::Index task = 0;
  env.set_task(tasks.task(task));
  env.reset(rng);
  Eigen::VectorXd a(env.action_dim());
  for (auto _ : state) {
    if constexpr (Random) {
      for (sb::Index d = 0; d < a.size(); ++d) a(d) = sb::uniform(rng, -1.0, 1.0);
    } else {
      a = panda_scripted(env);
    }
    if (env.step(a).done) {
      task = (task + 1) % tasks.num_tasks();
      env.set_task(tasks.task(task));
      env.reset(rng);
    }
  }
  state.counters["env_steps_per_s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}

// A reset and the first step: the per-episode overhead (mj_resetData, two mj_forward).
void BM_MujocoPandaReset(benchmark::State& state) {
  sb::Rng rng(2);
  const sb::MujocoPandaPickAndPlaceTasks tasks({}, rng);
  auto env = tasks.make_environment();
  env.set_task(tasks.task(0));
  const Eigen::VectorXd a = Eigen::VectorXd::Zero(4);
  for (auto _ : state) {
    env.reset(rng);
    env.step(a);
  }
  state.counters["resets_per_s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}
}  // namespace

BENCHMARK(BM_PandaSteps<sb::MujocoPandaReachTasks, false>)->Name("BM_MujocoReach_Scripted");
BENCHMARK(BM_PandaSteps<sb::MujocoPandaPushTasks, false>)->Name("BM_MujocoPush_Scripted");
BENCHMARK(BM_PandaSteps<sb::MujocoPandaPushTasks, false, true>)->Name("BM_MujocoPush_ScriptedZRemap");
BENCHMARK(BM_PandaSteps<sb::MujocoPandaPickAndPlaceTasks, false>)->Name("BM_MujocoPickAndPlace_Scripted");
BENCHMARK(BM_PandaSteps<sb::MujocoPandaReachTasks, true>)->Name("BM_MujocoReach_Random");
BENCHMARK(BM_PandaSteps<sb::MujocoPandaPushTasks, true>)->Name("BM_MujocoPush_Random");
BENCHMARK(BM_PandaSteps<sb::MujocoPandaPickAndPlaceTasks, true>)->Name("BM_MujocoPickAndPlace_Random");
BENCHMARK(BM_MujocoPandaReset);

BENCHMARK(BM_Raw<sb::CheetahVelSparse>)->Name("BM_CheetahVelSparse_Raw")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Adapter<sb::CheetahVelSparse>)->Name("BM_CheetahVelSparse_Adapter")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Interleaved<sb::CheetahVelSparse>)->Name("BM_CheetahVelSparse_Interleaved")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_Raw<sb::WalkerRandParams>)->Name("BM_WalkerRandParams_Raw")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Adapter<sb::WalkerRandParams>)->Name("BM_WalkerRandParams_Adapter")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Interleaved<sb::WalkerRandParams>)->Name("BM_WalkerRandParams_Interleaved")->Unit(benchmark::kMillisecond)->MinTime(1.0);

BENCHMARK_MAIN();
