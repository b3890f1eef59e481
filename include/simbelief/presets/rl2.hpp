// SPDX-License-Identifier: MIT
/// @file
/// @brief The RL² baseline in its off-policy form (docs/baselines.md, "RL²"): the presets that give
/// Rl2Trainer SimBelief's budget (matched) or pomdp-baselines' values (native).
///
/// - `matched`: `rl2<Tasks>(simbelief_config)`: SimBelief's SAC heads (sizes, init, rates, gamma,
///   tau, fixed alpha, clipping), each recurrent trunk shaped like SimBelief's context encoder
///   (its embeddings' widths and GRU), N, iterations, RL updates per iteration, the initial pool per
///   train task and the same meta-episodes per iteration; per update as many whole meta-episodes as
///   hold SimBelief's rows per update (meta_batch x batch_per_task: 9 of 120 steps for the point
///   robot's `fast`; pomdp-baselines' 32 would cost 3.6 times as much per update). Not carried over:
///   the `fast` presets' late learning-rate decay (RecurrentSAC has none).
/// - `native`: `point_robot::rl2_native()`, pomdp-baselines' point-robot values on our task set;
///   `cheetah_vel_sparse::rl2_native<Config>()` its cheetah values (also the walker's).
/// @code
/// auto config = simbelief::presets::rl2<simbelief::PointRobotTasks>(simbelief::presets::point_robot::fast());
/// simbelief::Rl2Trainer<simbelief::PointRobotTasks> trainer(tasks, config, seed);
/// @endcode
#pragma once
#include <simbelief/presets/point_robot.hpp>
#include <simbelief/training/meta_trainer.hpp>
#include <simbelief/training/rl2_trainer.hpp>

namespace simbelief::presets {

/// An RL² trainer Config at the budget and sizes of a Config of the default composition.
/// @tparam Tasks the task family of both trainers
template <TaskDistribution Tasks>
typename Rl2Trainer<Tasks>::Config rl2(const typename MetaTrainer<Tasks>::Config& simbelief) {
  typename Rl2Trainer<Tasks>::Config c;
  const auto& encoder = simbelief.learner.vae.encoder;
  const RecurrentTrunkConfig trunk{.action_embedding = encoder.action_embedding,
                                   .reward_embedding = encoder.reward_embedding,
                                   .observation_embedding = encoder.state_embedding,
                                   .hidden_dim = encoder.hidden_dim};
  auto& agent = c.agent;
  agent.actor.trunk = trunk;
  agent.actor.rnn = encoder.net;
  agent.actor.shortcut_embedding = trunk.observation_embedding;
  agent.actor.policy = simbelief.agent.policy;
  agent.critic.trunk = trunk;
  agent.critic.rnn = encoder.net;
  agent.critic.shortcut_embedding = trunk.action_embedding + trunk.reward_embedding + trunk.observation_embedding;
  agent.critic.head = simbelief.agent.critic.net;
  agent.actor_optimizer = simbelief.agent.policy_optimizer;
  agent.critic_optimizer = simbelief.agent.critic_optimizer;
  agent.alpha_optimizer = simbelief.agent.alpha_optimizer;
  agent.gamma = simbelief.agent.gamma;
  agent.tau = simbelief.agent.tau;
  agent.alpha = simbelief.agent.alpha;
  agent.auto_entropy = simbelief.agent.auto_entropy;
  agent.target_entropy = simbelief.agent.target_entropy;
  agent.grad_clip_value = simbelief.agent.grad_clip_value;
  c.wrapper = simbelief.wrapper;
  c.iterations = simbelief.iterations;
  c.initial_rollouts_per_task = simbelief.initial_rollouts;
  c.rollouts_per_iteration = simbelief.tasks_per_iteration * simbelief.rollouts_per_task;
  c.rl_updates_per_iteration = simbelief.rl_updates_per_iteration;
  c.batch_transitions = simbelief.meta_batch * simbelief.batch_per_task;  // 1024 on the point robot: 9 meta-episodes
  c.threads = simbelief.threads;
  c.products = simbelief.products;
  return c;
}

namespace point_robot {
/// pomdp-baselines' point robot (configs/meta/point_robot/rnn.yml) on our task set (H 60, N 2):
/// embeddings a0 / r8 / o32, GRU 128, policy and Q heads [128, 128], lr 3e-4, gamma 0.9, tau
/// 0.005, automatic alpha (target -|A|), 5 random meta-episodes per train task first (400 for 80
/// tasks), then per iteration 25 meta-episodes and 1000 updates of 32 meta-episodes, 500 iterations.
inline Rl2Trainer<PointRobotTasks>::Config rl2_native() {
  Rl2Trainer<PointRobotTasks>::Config c;  // the trainer's defaults are pomdp-baselines'
  const RecurrentTrunkConfig trunk{.action_embedding = 0, .reward_embedding = 8, .observation_embedding = 32,
                                   .hidden_dim = 128};
  c.agent.actor.trunk = trunk;
  c.agent.actor.shortcut_embedding = 32;
  c.agent.actor.policy.net = {.hidden = {128, 128}};
  c.agent.critic.trunk = trunk;
  c.agent.critic.shortcut_embedding = 40;
  c.agent.critic.head = {.hidden = {128, 128}};
  c.wrapper = reference().wrapper;
  return c;
}
}  // namespace point_robot

namespace cheetah_vel_sparse {
/// pomdp-baselines' half-cheetah velocity task (configs/meta/cheetah_vel/rnn.yml, written for its
/// dense reward) on our Cheetah-Vel-Sparse task set (H 200, N 2): embeddings a16 / r16 / o32, GRU
/// 128, heads [128, 128, 128], lr 3e-4, gamma 0.99, tau 0.005, automatic alpha, 5 random
/// meta-episodes per train task first (its 500 for 100 tasks), then per iteration 25 meta-episodes
/// and 200 updates of 32, a buffer of 1e6 steps, 500 iterations. A template on the Config type, as
/// the suite's other presets (the task types live in the MuJoCo adapter).
/// @tparam Config Rl2Trainer<CheetahVelSparseTasks>::Config
template <class Config>
Config rl2_native() {
  Config c;  // the trainer's defaults are pomdp-baselines' point-robot values
  const RecurrentTrunkConfig trunk{.action_embedding = 16, .reward_embedding = 16, .observation_embedding = 32,
                                   .hidden_dim = 128};
  c.agent.actor.trunk = trunk;
  c.agent.actor.shortcut_embedding = 32;
  c.agent.actor.policy.net = {.hidden = {128, 128, 128}};
  c.agent.critic.trunk = trunk;
  c.agent.critic.shortcut_embedding = 64;
  c.agent.critic.head = {.hidden = {128, 128, 128}};
  c.agent.gamma = 0.99;
  c.wrapper.episodes_per_task = 2;
  c.rl_updates_per_iteration = 200;
  c.buffer_capacity = 1000000;
  return c;
}
}  // namespace cheetah_vel_sparse

namespace walker_rand_params {
/// pomdp-baselines has no walker config; as docs/baselines.md recommends, the cheetah's values.
/// @tparam Config Rl2Trainer<WalkerRandParamsTasks>::Config
template <class Config>
Config rl2_native() {
  return cheetah_vel_sparse::rl2_native<Config>();
}
}  // namespace walker_rand_params

}  // namespace simbelief::presets
