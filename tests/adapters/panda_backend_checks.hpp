// SPDX-License-Identifier: MIT
// Checks shared by the Panda backends' test files (Bullet: tests/adapters/bullet/, MuJoCo:
// tests/adapters/mujoco/): random and scripted episodes, the scripted-policy success counts the issue
// asks of every backend (Reach 50/50, Push >= 14/20, Pick-And-Place >= 18/20), and the determinism
// checks. Templated on the backend's task types, so each backend runs the same checks.
#pragma once
#include <doctest/doctest.h>
#include <simbelief/env/bamdp_wrapper.hpp>
#include <simbelief/env/panda/panda_env.hpp>
#include <simbelief/env/panda/scripted_policies.hpp>

#include <cstdint>
#include <cstdio>
#include <vector>

namespace simbelief::test::panda_checks {
namespace pa = simbelief::panda;

inline Eigen::VectorXd random_action(Rng& rng, Index n) {
  Eigen::VectorXd a(n);
  for (Index i = 0; i < n; ++i) a(i) = uniform(rng, -1.0, 1.0);
  return a;
}

inline pa::ArmVector random_arm(Rng& rng, double margin = 0.2) {
  pa::ArmVector q;
  for (int i = 0; i < pa::arm_dof; ++i)
    q(i) = uniform(rng, pa::joints[std::size_t(i)].lower + margin, pa::joints[std::size_t(i)].upper - margin);
  return q;
}

// Observations and rewards of one episode of random actions (rng drives the actions).
template <class Env>
std::vector<double> random_episode(Env& env, Rng& rng) {
  std::vector<double> trace;
  env.reset(rng);
  for (Index t = 0; t < env.episode_length(); ++t) {
    const StepResult r = env.step(random_action(rng, env.action_dim()));
    trace.insert(trace.end(), env.observation().begin(), env.observation().end());
    trace.push_back(r.reward);
  }
  return trace;
}

// Success at any step of one episode (as MetaTrainer::evaluate counts it) and at the last step.
struct Outcome {
  bool any = false;
  bool last = false;
};
template <class Env, class Policy>
Outcome scripted_episode(Env& env, const typename Env::Task& task, Rng& rng, Policy&& policy) {
  env.set_task(task);
  env.reset(rng);
  Outcome out;
  StepResult r;
  for (Index t = 0; t < env.episode_length(); ++t) {
    r = env.step(policy(env));
    out.any = out.any || r.success;
  }
  out.last = r.success;
  return out;
}

// The scripted policies of env/panda/scripted_policies.hpp, for any backend's task environment.
struct ReachPolicy {
  template <class Env>
  Eigen::VectorXd operator()(const Env& e) const { return pa::scripted_reach_action(e.ee_position(), e.goal()); }
};
struct PushPolicy {
  template <class Env>
  Eigen::VectorXd operator()(const Env& e) const {
    return pa::scripted_push_action(e.ee_position(), e.backend().object_state().position, e.goal());
  }
};
struct PickAndPlacePolicy {
  template <class Env>
  Eigen::VectorXd operator()(const Env& e) const {
    return pa::scripted_pick_and_place_action(e.ee_position(), e.finger_width(), e.backend().object_state().position,
                                              e.goal());
  }
};

// Scripted successes on the first `count` tasks of a seed-73 task set (printed as "<label>: a/n ...").
struct Successes {
  int any = 0, last = 0;
};
template <class Tasks, class Policy>
Successes scripted_successes(const typename Tasks::Config& config, Index count, Policy policy, const char* label) {
  Rng rng{73};
  const Tasks tasks(config, rng);
  auto env = tasks.make_environment();
  Successes s;
  for (Index i = 0; i < count; ++i) {
    const Outcome o = scripted_episode(env, tasks.task(i), rng, policy);
    s.any += o.any ? 1 : 0;
    s.last += o.last ? 1 : 0;
  }
  std::printf("%s: %d/%ld (any step), %d/%ld (last step)\n", label, s.any, long(count), s.last, long(count));
  return s;
}

// Equal seeds give identical Pick-And-Place meta-episodes (random actions, 2 episodes), different
// seeds different ones; and a Push episode after another one equals it on a fresh env.
template <class PickAndPlaceTasks, class PushEnv>
void check_determinism() {
  auto run = [](std::uint64_t seed) {
    Rng rng{seed};
    const PickAndPlaceTasks tasks({.num_tasks = 4, .num_train = 2, .num_eval = 2}, rng);
    BamdpWrapper<typename PickAndPlaceTasks::Environment> env(tasks.make_environment(), {.episodes_per_task = 2});
    std::vector<double> trace;
    env.set_task(tasks.task(tasks.train_tasks()[0]));
    env.reset(rng);
    while (!env.done()) {
      const StepResult r = env.step(random_action(rng, 4));
      trace.insert(trace.end(), env.observation().begin(), env.observation().end());
      trace.push_back(r.reward);
    }
    return trace;
  };
  const std::vector<double> a = run(21), b = run(21), c = run(22);
  CHECK(a.size() == 2 * 50 * 24);
  CHECK(a == b);
  CHECK(a != c);

  const pa::ObjectTask task{.goal = {0.05, -0.06, 0.08}, .object_start = {-0.03, 0.04, 0.02}};
  PushEnv used, fresh;
  used.set_task(task);
  fresh.set_task(task);
  Rng r1{5}, r2{5}, other{6};
  random_episode(used, other);
  CHECK(random_episode(used, r1) == random_episode(fresh, r2));
}

}  // namespace simbelief::test::panda_checks
