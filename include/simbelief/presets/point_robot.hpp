// SPDX-License-Identifier: MIT
/// @file
/// @brief The Point-Robot-Sparse presets (docs/algorithm.md §6.2, §7): MetaTrainer configs to start from.
///
/// - `reference()`: the released code's values (online_config/args_point_robot_sparse.py,
///   docs/algorithm.md §7 column 1); fields it does not set keep the library defaults.
/// - `fast()`: `reference()` tuned for 2 cores and a 20-minute budget; every difference is listed
///   in docs/results.md ("The `fast` preset and how it differs from `reference`") with its reason.
///
/// Both are for the default composition, MetaTrainer<PointRobotTasks> (BisimBeliefLearner + SAC).
/// Start from one and change fields:
/// @code
/// auto config = simbelief::presets::point_robot::fast();
/// config.iterations = 100;
/// config.agent.gamma = 0.95;
/// @endcode
#pragma once
#include <simbelief/env/point_robot.hpp>
#include <simbelief/nn/activation.hpp>
#include <simbelief/nn/init.hpp>
#include <simbelief/training/meta_trainer.hpp>

namespace simbelief::presets::point_robot {

/// The trainer whose Config the presets fill.
using Trainer = MetaTrainer<PointRobotTasks>;

/// The reference code's values (online_config/args_point_robot_sparse.py, docs/algorithm.md §7 column 1).
inline Trainer::Config reference() {
  Trainer::Config c;
  auto& vae = c.learner.vae;
  vae.encoder.hidden_dim = 128;
  vae.encoder.latent_dim = 10;
  vae.encoder.action_embedding = 0;  // the point robot does not encode actions
  vae.encoder.state_embedding = 32;
  vae.encoder.reward_embedding = 8;
  vae.decoder.state_embedding = 32;
  vae.decoder.hidden = {64, 32};
  vae.kl_weight = 0.1;
  auto& dyn = c.learner.dynamics;
  dyn.reward = {.hidden = {64, 32}};
  dyn.transition = {.hidden = {64}, .output_activation = Activation::relu};  // trunk [64, 32]
  dyn.inverse = {.hidden = {64, 64}};
  dyn.action_embedding = 0;
  dyn.transition_width = 32;
  c.learner.vae_optimizer.lr = 1e-3;
  c.learner.decoder_optimizer.lr = 1e-3;
  c.agent.policy.net = {.hidden = {128, 128}, .init = InitScheme::rlkit, .last_layer_init = 1e-3};
  c.agent.critic.net = {.hidden = {128, 128}, .init = InitScheme::rlkit, .last_layer_init = 3e-3};
  c.agent.policy_optimizer.lr = 7e-5;
  c.agent.critic_optimizer.lr = 7e-5;
  c.agent.gamma = 0.9;
  c.agent.alpha = 0.01;
  c.agent.tau = 0.005;
  c.agent.grad_clip_value = 18;
  c.wrapper.episodes_per_task = 2;
  c.iterations = 4000;
  c.rl_updates_per_iteration = 1000;
  c.vae_updates_per_iteration = 25;
  c.vae_buffer_capacity = 50000;
  c.policy_buffer_capacity = 1000000;
  return c;
}

/// Tuned for 2 cores and a 20-minute budget; every difference from `reference` is listed in
/// docs/results.md with its reason.
inline Trainer::Config fast() {
  Trainer::Config c = reference();
  c.iterations = 300;
  c.rl_updates_per_iteration = 150;
  c.batch_per_task = 64;
  c.vae_updates_per_iteration = 10;
  c.agent.policy_optimizer.lr = 3e-4;
  c.agent.critic_optimizer.lr = 3e-4;
  c.fix_warmup_actions = true;  // B5: the reference's warm-up moves only +-0.01 per step
  // Actor and critic rates fall linearly from iteration 150 to 0.1x at 300 (not in the reference):
  // the last six evaluations then average 0.90 against 0.85 at a constant rate (docs/results.md).
  c.sac_lr_decay_start = 0.5;
  c.sac_lr_final_scale = 0.1;
  return c;
}

}  // namespace simbelief::presets::point_robot
