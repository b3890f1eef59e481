// SPDX-License-Identifier: MIT
// The seeded learning smoke test of every method on Point-Robot-Sparse: a short training, then the
// trained and the random policy on the same evaluation tasks.
#pragma once
#include <simbelief/env/point_robot.hpp>
#include <simbelief/training/meta_trainer.hpp>

#include <chrono>

namespace learning_test {
struct LearningResult {
  double trained_success, random_success, trained_return, random_return, seconds;
};
// A small seeded training on Point-Robot-Sparse (40 iterations, about 20 s on 2 cores), then the
// deterministic policy and the random policy (uniform actions in [-1, 1]^2) on the same eval tasks
// and start-state stream. `method` turns the default composition's config into the method under
// test's, the Config of MethodTrainer.
template <class MethodTrainer = simbelief::MetaTrainer<simbelief::PointRobotTasks>, class Method>
LearningResult point_robot_learning(Method&& method) {
  namespace sb = simbelief;
  using Trainer = sb::MetaTrainer<sb::PointRobotTasks>;
  const auto start = std::chrono::steady_clock::now();
  sb::Rng task_rng(3);
  sb::PointRobotTasks tasks({.num_tasks = 40, .num_train = 30, .num_eval = 10}, task_rng);
  Trainer::Config c;
  c.learner.vae.encoder.action_embedding = 0;
  c.learner.vae.encoder.reward_embedding = 8;
  c.learner.vae.encoder.hidden_dim = 64;
  c.learner.vae.decoder.hidden = {32, 32};
  c.learner.dynamics.reward = {.hidden = {32, 32}};
  c.learner.dynamics.transition = {.hidden = {32}, .output_activation = sb::Activation::relu};
  c.learner.dynamics.inverse = {.hidden = {32, 32}};
  c.learner.dynamics.action_embedding = 0;
  c.agent.policy.net = {.hidden = {64, 64}};
  c.agent.critic.net = {.hidden = {64, 64}};
  c.agent.policy_optimizer.lr = c.agent.critic_optimizer.lr = 3e-4;
  c.agent.gamma = 0.9;
  c.agent.alpha = 0.01;
  c.agent.grad_clip_value = 18;
  c.iterations = 40;
  c.initial_rollouts = 2;
  c.rl_updates_per_iteration = 100;
  c.vae_updates_per_iteration = 10;
  c.meta_batch = 8;
  c.batch_per_task = 64;
  c.threads = 2;
  c.fix_warmup_actions = true;
  sb::Rng rng(11);
  MethodTrainer trainer(tasks, method(c), rng);
  while (!trainer.step(rng)) {
  }
  const auto eval_tasks = trainer.task_list(tasks, tasks.eval_tasks());
  sb::Rng eval_rng(21);
  const auto trained = trainer.evaluate(eval_tasks, eval_rng);
  sb::Rng random_rng(21), action_rng(5);
  double random_success = 0, random_return = 0;
  for (const auto& goal : eval_tasks) {
    sb::BamdpWrapper<sb::PointRobot> env(tasks.make_environment(), {.episodes_per_task = 2});
    env.set_task(goal);
    env.reset(random_rng);
    bool success = false, done = false;
    while (!done) {
      Eigen::VectorXd a(2);
      a << sb::uniform(action_rng, -1, 1), sb::uniform(action_rng, -1, 1);
      const sb::StepResult r = env.step(a);
      success = success || r.success;
      random_return += r.reward;
      done = r.done;
    }
    random_success += success ? 1.0 : 0.0;
  }
  random_return /= double(eval_tasks.size());
  random_success /= double(eval_tasks.size());
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return {trained.success, random_success, trained.return_mean, random_return, seconds};
}
}  // namespace learning_test
