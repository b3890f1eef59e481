// SPDX-License-Identifier: MIT
// The small trainer config and task set of the trainer tests (every test TU that builds a MetaTrainer
// or a baseline from it): tiny networks and a two-iteration schedule, on 10 point-robot tasks.
#pragma once
#include <simbelief/env/point_robot.hpp>
#include <simbelief/training/meta_trainer.hpp>

namespace trainer_test {
namespace sb = simbelief;
using Trainer = sb::MetaTrainer<sb::PointRobotTasks>;
inline Trainer::Config tiny_config() {
  Trainer::Config c;
  c.learner.vae.encoder = {.hidden_dim = 32, .latent_dim = 4, .action_embedding = 0, .state_embedding = 8, .reward_embedding = 4};
  c.learner.vae.decoder = {.state_embedding = 8, .hidden = {16}};
  c.learner.dynamics.reward = {.hidden = {16}};
  c.learner.dynamics.transition = {.hidden = {16}, .output_activation = sb::Activation::relu};
  c.learner.dynamics.inverse = {.hidden = {16}};
  c.learner.dynamics.action_embedding = 0;
  c.learner.dynamics.latent_state_dim = 8;
  c.learner.dynamics.transition_width = 16;
  c.learner.latent_belief_hidden = {16};
  c.learner.belief.offset_hidden = {16};
  c.agent.policy.net = {.hidden = {32, 32}};
  c.agent.critic.net = {.hidden = {32, 32}};
  c.iterations = 2;
  c.initial_rollouts = 1;
  c.tasks_per_iteration = 2;
  c.rollouts_per_task = 1;
  c.rl_updates_per_iteration = 3;
  c.vae_updates_per_iteration = 2;
  c.meta_batch = 4;
  c.batch_per_task = 8;
  return c;
}
inline sb::PointRobotTasks small_tasks(sb::Rng& rng) { return sb::PointRobotTasks({.num_tasks = 10, .num_train = 8, .num_eval = 2}, rng); }
}  // namespace trainer_test
