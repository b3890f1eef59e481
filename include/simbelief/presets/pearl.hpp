// SPDX-License-Identifier: MIT
/// @file
/// @brief The PEARL baseline (docs/baselines.md, "PEARL"): the trainer type and the presets that give
/// it SimBelief's budget (matched) or PEARL's own values (native).
///
/// - `matched`: `pearl<Tasks>(simbelief_config)`: SimBelief's SAC (sizes, rates, gamma, alpha,
///   clipping) with reward_scale = 1 / alpha, N, iterations, RL updates per iteration, meta-batch and
///   rows per task; its encoder
///   as wide as SimBelief's GRU (two layers) with SimBelief's K; its collection in episodes equal to
///   SimBelief's env steps (the initial pool, and per iteration the same tasks x episodes, the first
///   N of each task's episodes on the prior, the rest on the posterior); 128 context transitions.
/// - `native`: `point_robot::pearl_native()`, oyster's sparse point-robot values on our task set.
/// @code
/// auto config = simbelief::presets::pearl<simbelief::PointRobotTasks>(simbelief::presets::point_robot::fast());
/// simbelief::PearlTrainer<simbelief::PointRobotTasks> trainer(tasks, config, seed);
/// @endcode
#pragma once
#include <simbelief/presets/point_robot.hpp>
#include <simbelief/training/meta_trainer.hpp>
#include <simbelief/training/pearl_trainer.hpp>

namespace simbelief::presets {

/// A PEARL trainer Config at the budget and sizes of a Config of the default composition.
/// @tparam Tasks the task family of both trainers
template <TaskDistribution Tasks>
typename PearlTrainer<Tasks>::Config pearl(const typename MetaTrainer<Tasks>::Config& simbelief) {
  typename PearlTrainer<Tasks>::Config c;
  const Index N = simbelief.wrapper.episodes_per_task;
  c.agent = simbelief.agent;
  c.wrapper = simbelief.wrapper;
  const Index width = simbelief.learner.vae.encoder.hidden_dim;
  c.encoder.net = {.hidden = {width, width}, .init = InitScheme::rlkit};
  c.encoder.latent_dim = simbelief.learner.vae.encoder.latent_dim;
  c.iterations = simbelief.iterations;
  c.initial_episodes = simbelief.initial_rollouts * N;
  c.tasks_per_iteration = simbelief.tasks_per_iteration;
  const Index episodes = simbelief.rollouts_per_task * N;
  c.prior_episodes = std::min(N, episodes);
  c.posterior_episodes = episodes - c.prior_episodes;
  c.rl_updates_per_iteration = simbelief.rl_updates_per_iteration;
  c.meta_batch = simbelief.meta_batch;
  c.batch_per_task = simbelief.batch_per_task;
  c.context_batch = 128;
  c.reward_scale = 1.0 / simbelief.agent.alpha;  // alpha = 1 / c: the critic's scale for the encoder
  c.threads = simbelief.threads;
  c.products = simbelief.products;
  return c;
}

namespace point_robot {
/// oyster's sparse point robot (configs/sparse-point-robot.json over configs/default.py) on our task
/// set (H 60, N 2), in the shared-SAC form: encoder [200, 200, 200] to K = 5, SAC [300, 300, 300] at
/// 3e-4 with alpha = 1 / reward_scale = 0.01, gamma 0.9, no clipping; 2 initial episodes per task,
/// 10 tasks per iteration of 2 prior and 15 posterior episodes (oyster's 100 : 900 steps at H = 60),
/// 1000 updates of 16 tasks x 256 rows with 1024 context transitions, KL weight 1, 500 iterations.
inline PearlTrainer<PointRobotTasks>::Config pearl_native() {
  PearlTrainer<PointRobotTasks>::Config c;  // the trainer's defaults are oyster's
  const Trainer::Config simbelief = reference();
  c.agent = simbelief.agent;  // rlkit init, gamma 0.9, alpha 0.01, tau 0.005: the same as oyster's here
  c.agent.policy.net.hidden = {300, 300, 300};
  c.agent.critic.net.hidden = {300, 300, 300};
  c.agent.policy_optimizer.lr = 3e-4;
  c.agent.critic_optimizer.lr = 3e-4;
  c.agent.grad_clip_value = 0;
  c.wrapper = simbelief.wrapper;
  return c;
}
}  // namespace point_robot

}  // namespace simbelief::presets
