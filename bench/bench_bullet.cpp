// SPDX-License-Identifier: MIT
// Env steps per second of the three Panda tasks on the Bullet backends, beside KinematicPandaReach in the
// same run (docs/environments.md §3: the Bullet prototype's ~1,000 env steps/s at 50 solver iterations,
// ~1,650 at 20, ~2,000 at 10).
//
// An env step is the task layer's action law (IK) plus 20 Bullet substeps of 1/500 s; every 50 steps
// the episode ends and the next task is reset (a reset rebuilds the Bullet world; BM_BulletReset times
// that alone). Scripted: the policies of env/panda/scripted_policies.hpp (contacts with the cube
// happen, as in training later on); random: uniform actions (the trainer's warm-up). The argument is
// the number of solver iterations. Rates are per CPU second (Google Benchmark's default), so other
// processes on a shared machine do not lower them.
#include <benchmark/benchmark.h>
#include <simbelief/adapters/bullet/bullet.hpp>
#include <simbelief/env/panda/kinematic_reach.hpp>

namespace sb = simbelief;
namespace pa = simbelief::panda;

namespace {
Eigen::VectorXd scripted(const sb::KinematicPandaReach& e) { return pa::scripted_reach_action(e.ee_position(), e.goal()); }
Eigen::VectorXd scripted(const sb::BulletPandaReach& e) { return pa::scripted_reach_action(e.ee_position(), e.goal()); }
Eigen::VectorXd scripted(const sb::BulletPandaPush& e) {
  return pa::scripted_push_action(e.ee_position(), e.backend().object_state().position, e.goal());
}
Eigen::VectorXd scripted(const sb::BulletPandaPickAndPlace& e) {
  return pa::scripted_pick_and_place_action(e.ee_position(), e.finger_width(), e.backend().object_state().position, e.goal());
}

template <class Tasks>
typename Tasks::Config tasks_config(const benchmark::State& state, bool z_remap) {
  typename Tasks::Config c{};
  if constexpr (requires { c.backend.solver_iterations; }) c.backend.solver_iterations = state.range(0);
  if constexpr (requires { c.env.z_remap; }) c.env.z_remap = z_remap;
  return c;
}

// Env steps with the scripted (or random) policy, cycling through the task set. Push runs with the
// plain z action (the scripted pusher's setting) unless ZRemap (the reference's default).
template <class Tasks, bool Random, bool ZRemap = false>
void env_steps(benchmark::State& state) {
  sb::Rng rng(1);
  const Tasks tasks(tasks_config<Tasks>(state, ZRemap), rng);
  auto env = tasks.make_environment();
  sb::Index task = 0;
  env.set_task(tasks.task(task));
  env.reset(rng);
  Eigen::VectorXd a(env.action_dim());
  for (auto _ : state) {
    if constexpr (Random) {
      for (sb::Index d = 0; d < a.size(); ++d) a(d) = sb::uniform(rng, -1.0, 1.0);
    } else {
      a = scripted(env);
    }
    if (env.step(a).done) {
      task = (task + 1) % tasks.num_tasks();
      env.set_task(tasks.task(task));
      env.reset(rng);
    }
  }
  state.counters["env_steps_per_s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}

// A reset and the first step (which builds the Bullet world), minus nothing: the per-episode overhead.
void BM_BulletReset(benchmark::State& state) {
  sb::Rng rng(2);
  const sb::BulletPandaPickAndPlaceTasks tasks({}, rng);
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

BENCHMARK(env_steps<sb::KinematicPandaReachTasks, false>)->Name("BM_KinematicReach_Scripted")->Arg(0);
BENCHMARK(env_steps<sb::BulletPandaReachTasks, false>)->Name("BM_BulletReach_Scripted")->Arg(50)->Arg(20)->Arg(10);
BENCHMARK(env_steps<sb::BulletPandaPushTasks, false>)->Name("BM_BulletPush_Scripted")->Arg(50)->Arg(20)->Arg(10);
BENCHMARK(env_steps<sb::BulletPandaPushTasks, false, true>)->Name("BM_BulletPush_ScriptedZRemap")->Arg(50);
BENCHMARK(env_steps<sb::BulletPandaPickAndPlaceTasks, false>)->Name("BM_BulletPickAndPlace_Scripted")->Arg(50)->Arg(20)->Arg(10);
BENCHMARK(env_steps<sb::BulletPandaReachTasks, true>)->Name("BM_BulletReach_Random")->Arg(50);
BENCHMARK(env_steps<sb::BulletPandaPushTasks, true>)->Name("BM_BulletPush_Random")->Arg(50);
BENCHMARK(env_steps<sb::BulletPandaPickAndPlaceTasks, true>)->Name("BM_BulletPickAndPlace_Random")->Arg(50);
BENCHMARK(BM_BulletReset);

BENCHMARK_MAIN();
