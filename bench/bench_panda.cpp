// SPDX-License-Identifier: MIT
// The Panda layer: env steps/s of KinematicPandaReach (scripted and random actions), and FK, Jacobian
// and IK evaluations/s (docs/environments.md §3: ~3 us per env step for IK on the Bullet prototype).
#include <simbelief/env/bamdp_wrapper.hpp>
#include <simbelief/env/panda/kinematic_reach.hpp>

#include <benchmark/benchmark.h>
#include <vector>

namespace sb = simbelief;
namespace pa = simbelief::panda;

// One env step of KinematicPandaReach with the scripted policy (resets every 50 steps, not timed apart).
static void BM_PandaReachKinematicStepScripted(benchmark::State& state) {
  sb::Rng rng(1);
  const sb::KinematicPandaReachTasks tasks({}, rng);
  sb::KinematicPandaReach env = tasks.make_environment();
  Eigen::VectorXd a(3);
  sb::Index task = 0;
  env.set_task(tasks.task(task));
  env.reset(rng);
  for (auto _ : state) {
    a = pa::scripted_reach_action(env.ee_position(), env.goal());
    if (env.step(a).done) {
      task = (task + 1) % tasks.num_tasks();
      env.set_task(tasks.task(task));
      env.reset(rng);
    }
  }
  state.counters["env_steps_per_s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PandaReachKinematicStepScripted)->UseRealTime();

// One step of BamdpWrapper<KinematicPandaReach> with uniform random policy-space actions (what the
// trainer's warm-up does).
static void BM_PandaReachKinematicStepRandomWrapped(benchmark::State& state) {
  sb::Rng rng(2);
  const sb::KinematicPandaReachTasks tasks({}, rng);
  sb::BamdpWrapper<sb::KinematicPandaReach> env(tasks.make_environment());
  Eigen::VectorXd a(3);
  env.set_task(tasks.task(0));
  env.reset(rng);
  for (auto _ : state) {
    for (int d = 0; d < 3; ++d) a(d) = sb::uniform(rng, -1.0, 1.0);
    if (env.step(a).done) env.reset(rng);
  }
  state.counters["env_steps_per_s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PandaReachKinematicStepRandomWrapped)->UseRealTime();

static pa::ArmVector perturbed_neutral(sb::Rng& rng) {
  pa::ArmVector q = pa::neutral_arm();
  for (int i = 0; i < pa::arm_dof; ++i) q(i) += sb::uniform(rng, -0.3, 0.3);
  return q;
}

static void BM_PandaForwardKinematics(benchmark::State& state) {
  sb::Rng rng(3);
  pa::ArmVector q = perturbed_neutral(rng);
  for (auto _ : state) {
    q(0) += 1e-9;  // a new input each time
    const pa::ArmFrames f = pa::forward_kinematics(q);
    benchmark::DoNotOptimize(f.grasp_point.data());
  }
  state.counters["evals_per_s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PandaForwardKinematics)->UseRealTime();

// FK plus the geometric Jacobian (what one IK iteration needs besides the 6x6 solve).
static void BM_PandaJacobian(benchmark::State& state) {
  sb::Rng rng(4);
  pa::ArmVector q = perturbed_neutral(rng);
  for (auto _ : state) {
    q(0) += 1e-9;
    const pa::ArmJacobian j = pa::jacobian(q);
    benchmark::DoNotOptimize(j.data());
  }
  state.counters["evals_per_s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PandaJacobian)->UseRealTime();

// DLS IK for a panda-gym step: a 5 cm target displacement from neutral, gripper down (default config).
static void BM_PandaIkStep(benchmark::State& state) {
  sb::Rng rng(5);
  const pa::ArmVector q0 = pa::neutral_arm();
  const Eigen::Vector3d ee = pa::grasp_point(q0);
  std::vector<Eigen::Vector3d> targets;
  for (int i = 0; i < 64; ++i) {
    const Eigen::Vector3d d(sb::uniform(rng, -1, 1), sb::uniform(rng, -1, 1), sb::uniform(rng, -1, 1));
    targets.push_back(ee + 0.05 * d.normalized());
  }
  std::size_t i = 0;
  double iterations = 0;
  for (auto _ : state) {
    const pa::IkResult r = pa::solve_ik(targets[i++ % targets.size()], pa::gripper_down(), q0);
    iterations += double(r.iterations);
    benchmark::DoNotOptimize(r.q.data());
  }
  state.counters["solves_per_s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["mean_iterations"] = iterations / double(state.iterations());
}
BENCHMARK(BM_PandaIkStep)->UseRealTime();

BENCHMARK_MAIN();
