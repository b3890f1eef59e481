// SPDX-License-Identifier: MIT
/// @file
/// @brief The MetaCURE baseline (docs/baselines.md, "MetaCURE"): presets that give its trainer
/// SimBelief's budget (matched) or MetaCURE's own values (native).
///
/// - `matched`: `metacure<Tasks>(simbelief_config)`: SimBelief's SAC (sizes, rates, gamma, alpha,
///   clipping) for both agents with reward_scale = 1 / alpha; the encoder's embeddings, recurrent
///   width and K from SimBelief's context encoder; predictors as wide as SimBelief's critic, the
///   per-task predictors [64, 64]; N, iterations, RL updates per iteration and meta-batch; E = N - 1
///   and B = L = E H; SimBelief's env steps per task split half into exploration meta-episodes and
///   half into exploitation episodes (a third prior, the rest posterior, as MetaCURE's equal prior,
///   posterior and extra counts), the initial pool the same way.
/// - `native`: `point_robot::metacure_native()`, MetaCURE's sparse point-robot values on our task set.
/// @code
/// auto config = simbelief::presets::metacure<simbelief::PointRobotTasks>(simbelief::presets::point_robot::fast());
/// simbelief::MetacureTrainer<simbelief::PointRobotTasks> trainer(tasks, config, seed);
/// @endcode
#pragma once
#include <simbelief/presets/point_robot.hpp>
#include <simbelief/training/meta_trainer.hpp>
#include <simbelief/training/metacure_trainer.hpp>

#include <algorithm>

namespace simbelief::presets {

/// A MetaCURE trainer Config at the budget and sizes of a Config of the default composition. With
/// the SNAIL encoder (MetacureTrainer<Tasks, Agent, SnailBeliefEncoder<S>>) only K is taken; SNAIL
/// keeps MetaCURE's widths.
/// @tparam Tasks the task family of both trainers
/// @tparam Trainer the MetaCURE trainer type (default: the recurrent encoder)
template <TaskDistribution Tasks, class Trainer = MetacureTrainer<Tasks>>
typename Trainer::Config metacure(const typename MetaTrainer<Tasks>::Config& simbelief) {
  typename Trainer::Config c;
  const Index N = simbelief.wrapper.episodes_per_task;
  const auto& encoder = simbelief.learner.vae.encoder;
  if constexpr (requires { c.encoder.trunk; c.encoder.rnn; }) {
    c.encoder.trunk = {.action_embedding = encoder.action_embedding,
                       .reward_embedding = encoder.reward_embedding,
                       .observation_embedding = encoder.state_embedding,
                       .hidden_dim = encoder.hidden_dim};
    c.encoder.rnn = encoder.net;
  }
  c.encoder.latent_dim = encoder.latent_dim;
  c.exploitation = simbelief.agent;
  c.exploration = simbelief.agent;
  c.predictor = simbelief.agent.critic.net;
  c.predictor.last_layer_init = 0;
  c.task_predictor.net = {.hidden = {64, 64}, .init = InitScheme::rlkit};
  c.wrapper = simbelief.wrapper;
  c.exploration_episodes = std::max<Index>(1, N - 1);
  c.iterations = simbelief.iterations;
  // SimBelief's steps per task (meta-episodes of N H), half exploring, half exploiting.
  const Index initial_episodes = simbelief.initial_rollouts * N, episodes = simbelief.rollouts_per_task * N;
  c.initial_exploration_rollouts = std::max<Index>(1, initial_episodes / 2 / c.exploration_episodes);
  c.initial_episodes = initial_episodes - c.initial_exploration_rollouts * c.exploration_episodes;
  c.tasks_per_iteration = simbelief.tasks_per_iteration;
  c.exploration_rollouts = episodes / 2 / c.exploration_episodes;
  const Index exploiting = episodes - c.exploration_rollouts * c.exploration_episodes;
  c.prior_episodes = exploiting / 3;
  c.posterior_episodes = (exploiting - c.prior_episodes) / 2;
  c.extra_posterior_episodes = exploiting - c.prior_episodes - c.posterior_episodes;
  c.rl_updates_per_iteration = simbelief.rl_updates_per_iteration;
  c.meta_batch = simbelief.meta_batch;
  c.batch_per_task = 0;  // L = E H
  c.reward_scale = 1.0 / simbelief.agent.alpha;  // alpha = 1 / c: the critic's scale for the encoder
  c.threads = simbelief.threads;
  c.products = simbelief.products;
  return c;
}

namespace point_robot {
/// MetaCURE's sparse point robot (configs/sparse-point-robot-metacure.json) on our task set (H 60,
/// N 2), in the shared-SAC form with the recurrent encoder: E = N - 1 = 1 (MetaCURE: 3), K 5, SAC
/// and predictors [300, 300, 300] at 3e-4 with alpha = 1 / reward_scale = 0.01, gamma 0.9, no
/// clipping; per-task reward predictors [300, 300, 300]; 2 initial exploration meta-episodes per
/// task, 10 tasks per iteration of 4 exploration meta-episodes and 2 prior, 2 posterior and 2 extra
/// exploitation episodes (MetaCURE's 128 steps each at H = 32); 1000 updates of 16 tasks x L = 60 rows,
/// KL weight 1e-3, intrinsic weight 0.2, reward prediction scale 10; 3000 iterations.
inline MetacureTrainer<PointRobotTasks>::Config metacure_native() {
  MetacureTrainer<PointRobotTasks>::Config c;  // the trainer's defaults are MetaCURE's point-robot values
  const Trainer::Config simbelief = reference();
  c.exploitation = simbelief.agent;  // rlkit init, gamma 0.9, alpha 0.01, tau 0.005
  c.exploitation.policy.net.hidden = {300, 300, 300};
  c.exploitation.critic.net.hidden = {300, 300, 300};
  c.exploitation.policy_optimizer.lr = 3e-4;
  c.exploitation.critic_optimizer.lr = 3e-4;
  c.exploitation.grad_clip_value = 0;
  c.exploration = c.exploitation;
  c.wrapper = simbelief.wrapper;
  c.iterations = 3000;
  return c;
}
}  // namespace point_robot

namespace cheetah_vel_sparse {
/// MetaCURE's sparse half-cheetah (configs/cheetah-vel-sparse-metacure.json, the same reward as ours)
/// on our task set (H 200, N 2), shared-SAC with the recurrent encoder: E = 1, K 2, SAC and
/// predictors [300, 300, 300] (rlkit init) at 3e-4, gamma 0.99, reward scale 10 (alpha 0.1), no
/// clipping; per train task 3 exploration meta-episodes and 1 exploitation episode first (its 256
/// steps), then per iteration 5 tasks of 4 exploration meta-episodes, 1 prior and 1 extra
/// exploitation episode (256 steps each at H = 64); 1000 updates of 16 tasks x L = 200 rows; KL
/// weight 1e-3, intrinsic weight 0.2, reward prediction scale 1; 5000 iterations. A template on the
/// Config type (the task types live in the MuJoCo adapter).
/// @tparam Config MetacureTrainer<CheetahVelSparseTasks>::Config
template <class Config>
Config metacure_native() {
  Config c;
  auto& a = c.exploitation;
  a.policy.net = {.hidden = {300, 300, 300}, .init = InitScheme::rlkit, .last_layer_init = 1e-3};
  a.critic.net = {.hidden = {300, 300, 300}, .init = InitScheme::rlkit, .last_layer_init = 3e-3};
  a.policy_optimizer.lr = 3e-4;
  a.critic_optimizer.lr = 3e-4;
  a.gamma = 0.99;
  a.tau = 0.005;
  a.alpha = 0.1;  // 1 / reward_scale
  a.grad_clip_value = 0;
  c.exploration = a;
  c.reward_scale = 10;
  c.encoder.latent_dim = 2;
  c.wrapper.episodes_per_task = 2;
  c.iterations = 5000;
  c.initial_exploration_rollouts = 3;
  c.initial_episodes = 1;
  c.tasks_per_iteration = 5;
  c.exploration_rollouts = 4;
  c.prior_episodes = 1;
  c.posterior_episodes = 0;
  c.extra_posterior_episodes = 1;
  c.reward_prediction_scale = 1;
  return c;
}
}  // namespace cheetah_vel_sparse

namespace walker_rand_params {
/// MetaCURE's walker (configs/walker-rand-params-metacure.json, whose wrapper's reward is ours) on
/// our task set (H 200, N 2): the cheetah's networks and SAC values with K 4, meta-batch 10,
/// transition predictors on (consider_dynamics, scale 1) and the one-hot task predictor [64, 64, 64]
/// (ExpSACFinSubtract4), the exploration belief refreshed every 4 steps; per train task 3
/// exploration meta-episodes and 10 prior exploitation episodes first (its 2000 steps), then per
/// iteration 5 tasks of 6 exploration meta-episodes and 1 prior, 1 posterior and 1 extra episode;
/// E = 1 (MetaCURE: 3, `exploration_episodes`, with N = 4); 5000 iterations.
/// @tparam Config MetacureTrainer<WalkerRandParamsTasks>::Config
template <class Config>
Config metacure_native() {
  Config c = cheetah_vel_sparse::metacure_native<Config>();
  c.encoder.latent_dim = 4;
  c.meta_batch = 10;
  c.consider_dynamics = true;
  c.transition_prediction_scale = 1;
  c.task_predictor.form = TaskPredictorForm::one_hot;
  c.task_predictor.net = {.hidden = {64, 64, 64}, .init = InitScheme::rlkit};
  c.resample_every = 4;
  c.initial_exploration_rollouts = 3;
  c.initial_episodes = 10;
  c.exploration_rollouts = 6;
  c.prior_episodes = 1;
  c.posterior_episodes = 1;
  c.extra_posterior_episodes = 1;
  return c;
}
/// MetaCURE's walker settings on a matched preset: transition predictors and the one-hot task predictor.
template <class Config>
void metacure_suite(Config& c) {
  c.consider_dynamics = true;
  c.task_predictor.form = TaskPredictorForm::one_hot;
  c.task_predictor.net = {.hidden = {64, 64, 64}, .init = InitScheme::rlkit};
}
}  // namespace walker_rand_params

}  // namespace simbelief::presets
