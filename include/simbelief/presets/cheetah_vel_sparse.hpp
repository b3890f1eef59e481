// SPDX-License-Identifier: MIT
/// @file
/// @brief The Cheetah-Vel-Sparse presets (docs/algorithm.md §6.3, §7; docs/environments.md §6):
/// MetaTrainer configs to start from.
///
/// - `reference<Config>()`: the released code's values (online_config/args_cheetah_vel_sparse.py,
///   docs/algorithm.md §7 column 2); fields it does not set keep the library defaults.
/// - `fast<Config>()`: `reference` tuned for 2 cores and a 30-minute budget; every difference is
///   listed in docs/results.md ("The `fast` presets" of the MuJoCo task suites) with its reason.
///   Its task-set part, `fast_tasks(tasks)`, is separate: the trainer Config does not hold the tasks.
///
/// The task types live in the MuJoCo adapter (adapters/mujoco/cheetah_vel_sparse.hpp,
/// -DSIMBELIEF_WITH_MUJOCO=ON); the presets are templates on the trainer's Config type, so this
/// header needs no MuJoCo:
/// @code
/// using Trainer = simbelief::MetaTrainer<simbelief::CheetahVelSparseTasks>;
/// auto config = simbelief::presets::cheetah_vel_sparse::fast<Trainer::Config>();
/// simbelief::CheetahVelSparseTasksConfig tasks{};
/// simbelief::presets::cheetah_vel_sparse::fast_tasks(tasks);
/// @endcode
/// @tparam Config MetaTrainer<Tasks>::Config of the default composition (BisimBeliefLearner + SAC)
#pragma once
#include <simbelief/belief/bisimulation.hpp>
#include <simbelief/nn/activation.hpp>
#include <simbelief/nn/init.hpp>

namespace simbelief::presets::cheetah_vel_sparse {

/// The reference code's values (online_config/args_cheetah_vel_sparse.py, docs/algorithm.md §7 column 2).
template <class Config>
Config reference() {
  Config c;
  auto& vae = c.learner.vae;
  vae.encoder.hidden_dim = 128;
  vae.encoder.latent_dim = 10;
  vae.encoder.action_embedding = 16;
  vae.encoder.state_embedding = 32;
  vae.encoder.reward_embedding = 16;
  vae.decoder.state_embedding = 32;
  vae.decoder.hidden = {64, 64};
  vae.kl_weight = 1.0;
  auto& dyn = c.learner.dynamics;
  dyn.reward = {.hidden = {64, 64}};
  dyn.transition = {.hidden = {64}, .output_activation = Activation::relu};  // trunk [64, 64]
  dyn.inverse = {.hidden = {64, 64}};
  dyn.action_embedding = 16;
  dyn.transition_width = 64;
  c.learner.vae_optimizer.lr = 3e-4;
  c.learner.decoder_optimizer.lr = 3e-4;
  c.agent.policy.net = {.hidden = {128, 128, 128}, .init = InitScheme::rlkit, .last_layer_init = 1e-3};
  c.agent.critic.net = {.hidden = {128, 128, 128}, .init = InitScheme::rlkit, .last_layer_init = 3e-3};
  c.agent.policy_optimizer.lr = 3e-4;
  c.agent.critic_optimizer.lr = 3e-4;
  c.agent.gamma = 0.99;
  c.agent.alpha = 0.2;
  c.agent.tau = 0.005;
  c.agent.grad_clip_value = 18;
  c.wrapper.episodes_per_task = 2;
  c.iterations = 1000;
  c.rl_updates_per_iteration = 2000;
  c.vae_updates_per_iteration = 20;
  c.vae_buffer_capacity = 100000;
  c.policy_buffer_capacity = 1000000;
  return c;
}

/// Tuned for 2 cores and a 30-minute budget; every difference from `reference` is listed in
/// docs/results.md with its reason.
template <class Config>
Config fast() {
  Config c = reference<Config>();
  c.iterations = 120;  // about 19 minutes with one thread on the shared 2 cores (docs/results.md, round 4)
  c.initial_rollouts = 1;
  c.rollouts_per_task = 2;
  c.rl_updates_per_iteration = 200;
  c.meta_batch = 8;
  c.batch_per_task = 128;  // 1,024 rows: pilots at 512 rows saturated the policy within 5-10 iterations
  c.vae_updates_per_iteration = 5;
  c.vae_sequences_per_task = 1;
  c.vae_buffer_capacity = 20000;
  c.policy_buffer_capacity = 100000;
  // The reference's global-norm bisimulation loss spiked to 1e2-1e4 and drove the divergence of
  // the first fast run; the per-pair (DBC) form stays at ~0.5 (docs/results.md).
  c.learner.bisim_form = BisimLossForm::per_pair;
  // alpha 0.2 (the reference's) keeps the policy near maximal entropy against rewards of at most 2
  // per step, and its deterministic mean jumps between regimes; 0.1 learned steadily (round 4).
  c.agent.alpha = 0.1;
  return c;
}

/// The task-set part of `fast` (on a CheetahVelSparseTasksConfig): the torso's absolute x is not
/// observed (it grows with the distance run; the reference observes it).
template <class TasksConfig>
  requires requires(TasksConfig& t) { t.env.observe_x_position = false; }
void fast_tasks(TasksConfig& tasks) {
  tasks.env.observe_x_position = false;
}

}  // namespace simbelief::presets::cheetah_vel_sparse
