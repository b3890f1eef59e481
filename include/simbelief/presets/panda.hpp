// SPDX-License-Identifier: MIT
/// @file
/// @brief The Panda presets, Reach, Push and Pick-And-Place (docs/algorithm.md §6.5, §7 panda columns):
/// MetaTrainer configs to start from, for any backend.
///
/// - `reference<Config>(task)`: the released code's values (online_config/args_panda_*.py,
///   docs/algorithm.md §7 panda columns); fields it does not set keep the library defaults.
/// - `fast<Config>(task)`: `reference` tuned for 2 cores and a 30-minute budget; every difference
///   is listed in docs/results.md ("The `fast` preset (Push, Pick-And-Place)") with its reason.
///
/// The backend (kinematic, Bullet, MuJoCo) picks the task type and so the trainer's Config type;
/// the presets are templates on that type and need no backend, e.g. for the kinematic Reach:
/// @code
/// using Trainer = simbelief::MetaTrainer<simbelief::KinematicPandaReachTasks>;
/// auto config = simbelief::presets::panda::fast<Trainer::Config>(simbelief::presets::panda::Task::reach);
/// config.iterations = 50;
/// @endcode
/// @tparam Config MetaTrainer<Tasks>::Config of the default composition (BisimBeliefLearner + SAC)
#pragma once
#include <simbelief/core/types.hpp>
#include <simbelief/nn/activation.hpp>
#include <simbelief/nn/init.hpp>

#include <vector>

namespace simbelief::presets::panda {

/// The Panda task a preset is for.
enum class Task { reach, push, pick_and_place };

/// The reference code's values (online_config/args_panda_*.py, docs/algorithm.md §7 panda columns).
/// Reach: N = 2 episodes per task, the code's value (the paper's table says 3; docs/algorithm.md §8 B14: follow the
/// code), 2000 iterations (paper 1000), [128, 128] networks. Push: N = 3, 2000 iterations (paper 4000);
/// Pick-And-Place: N = 3, 4000 iterations; both [128, 128, 128] and 3 VAE meta-episodes per task.
template <class Config>
Config reference(Task task) {
  Config c;
  auto& vae = c.learner.vae;
  vae.encoder.hidden_dim = 128;
  vae.encoder.latent_dim = 5;
  vae.encoder.action_embedding = 16;
  vae.encoder.state_embedding = 32;
  vae.encoder.reward_embedding = 16;
  vae.decoder.state_embedding = 32;
  vae.decoder.hidden = {64, 32};
  vae.kl_weight = 0.1;
  auto& dyn = c.learner.dynamics;
  dyn.reward = {.hidden = {64, 32}};
  dyn.transition = {.hidden = {64}, .output_activation = Activation::relu};  // trunk [64, 64]
  dyn.inverse = {.hidden = {64, 64}};
  dyn.action_embedding = 16;
  dyn.transition_width = 64;
  c.learner.vae_optimizer.lr = 1e-3;
  c.learner.decoder_optimizer.lr = 1e-3;
  const std::vector<Index> hidden = task == Task::reach ? std::vector<Index>{128, 128}
                                                        : std::vector<Index>{128, 128, 128};
  c.agent.policy.net = {.hidden = hidden, .init = InitScheme::rlkit, .last_layer_init = 1e-3};
  c.agent.critic.net = {.hidden = hidden, .init = InitScheme::rlkit, .last_layer_init = 3e-3};
  c.agent.policy_optimizer.lr = 7e-5;
  c.agent.critic_optimizer.lr = 7e-5;
  c.agent.gamma = 0.9;
  c.agent.alpha = 0.01;
  c.agent.tau = 0.005;
  c.agent.grad_clip_value = 18;
  c.wrapper.episodes_per_task = task == Task::reach ? 2 : 3;
  c.iterations = task == Task::pick_and_place ? 4000 : 2000;
  c.rl_updates_per_iteration = 1000;
  c.vae_updates_per_iteration = 25;
  c.vae_sequences_per_task = task == Task::reach ? 2 : 3;
  c.vae_buffer_capacity = 50000;
  c.policy_buffer_capacity = 1000000;
  return c;
}

/// Tuned for 2 cores and a 30-minute budget; every difference from `reference` is listed in
/// docs/results.md with its reason. Reach (kinematic backend) as before; Push and Pick-And-Place simulate
/// ~800 env steps/s on Bullet (~900-1,700 on MuJoCo), so they also collect fewer meta-episodes per iteration.
template <class Config>
Config fast(Task task) {
  Config c = reference<Config>(task);
  c.batch_per_task = 64;
  c.vae_updates_per_iteration = 10;
  c.agent.policy_optimizer.lr = 3e-4;
  c.agent.critic_optimizer.lr = 3e-4;
  c.vae_buffer_capacity = 20000;
  c.policy_buffer_capacity = 100000;
  if (task == Task::reach) {
    c.iterations = 150;
    c.rl_updates_per_iteration = 150;
  } else {
    c.iterations = 100;
    c.rl_updates_per_iteration = 120;
    c.initial_rollouts = 2;
    c.rollouts_per_task = 2;
  }
  return c;
}

}  // namespace simbelief::presets::panda
