// SPDX-License-Identifier: MIT
// Both MuJoCo task families plug into MetaTrainer unchanged (BamdpWrapper inside): one tiny
// iteration each, finite statistics, evaluation over eval tasks, identical runs for equal seeds; their
// Configs' describe() names every field (tests/io/test_config_describe.cpp does the others).
#include <doctest/doctest.h>
#include <simbelief/adapters/mujoco/mujoco.hpp>
#include <simbelief/training/meta_trainer.hpp>

#include "support/config_description_check.hpp"

#include <algorithm>

namespace sb = simbelief;

namespace {
template <class Config>
Config tiny_config() {
  Config c;
  c.learner.vae.encoder = {.hidden_dim = 16, .latent_dim = 3, .action_embedding = 4, .state_embedding = 8, .reward_embedding = 4};
  c.learner.vae.decoder = {.state_embedding = 8, .hidden = {16}};
  c.learner.dynamics.reward = {.hidden = {16}};
  c.learner.dynamics.transition = {.hidden = {16}, .output_activation = sb::Activation::relu};
  c.learner.dynamics.inverse = {.hidden = {16}};
  c.learner.dynamics.latent_state_dim = 8;
  c.learner.dynamics.transition_width = 16;
  c.learner.latent_belief_hidden = {16};
  c.learner.belief.offset_hidden = {16};
  c.agent.policy.net = {.hidden = {16, 16}};
  c.agent.critic.net = {.hidden = {16, 16}};
  c.iterations = 1;
  c.initial_rollouts = 1;
  c.tasks_per_iteration = 1;
  c.rollouts_per_task = 1;
  c.rl_updates_per_iteration = 2;
  c.vae_updates_per_iteration = 1;
  c.meta_batch = 2;
  c.batch_per_task = 8;
  c.policy_buffer_capacity = 2000;
  c.vae_buffer_capacity = 2000;
  return c;
}

template <class Tasks>
void run_tiny(const Tasks& tasks, sb::Index obs_dim) {
  using Trainer = sb::MetaTrainer<Tasks>;
  double returns[2] = {0, 0};
  for (double& ret : returns) {
    sb::Rng rng(5);
    Trainer trainer(tasks, tiny_config<typename Trainer::Config>(), rng);
    CHECK(trainer.step(rng));
    CHECK(trainer.last_stats().finite);
    // 3 train tasks x 1 warm-up meta-episode + 1 policy meta-episode, T = 2 * 200
    CHECK(trainer.env_steps() == (3 + 1) * 400);
    const auto eval = trainer.evaluate(trainer.task_list(tasks, tasks.eval_tasks()), rng);
    CHECK(eval.tasks == 2);
    CHECK(std::isfinite(eval.return_mean));
    CHECK(eval.episode_returns.size() == 2);
    ret = eval.return_mean;
  }
  CHECK(returns[0] == returns[1]);
  CHECK(sb::BamdpWrapper<typename Tasks::Environment>(tasks.make_environment()).observation_dim() == obs_dim);
}
}  // namespace

TEST_CASE("MetaTrainer runs on CheetahVelSparseTasks unchanged") {
  sb::Rng rng(73);
  run_tiny(sb::CheetahVelSparseTasks({.num_tasks = 5, .num_train = 3, .num_eval = 2}, rng), 21);
}

TEST_CASE("MetaTrainer runs on WalkerRandParamsTasks unchanged") {
  sb::Rng rng(73);
  run_tiny(sb::WalkerRandParamsTasks({.num_tasks = 5, .num_train = 3, .num_eval = 2}, rng), 18);
}

TEST_CASE("MetaTrainer evaluates inner envs that end early (the walker's fall): extra episodes go to the last slot") {
  sb::Rng rng(73);
  sb::WalkerRandParamsTasksConfig config{.num_tasks = 5, .num_train = 3, .num_eval = 2};
  config.env.terminate_when_fallen = true;
  const sb::WalkerRandParamsTasks tasks(config, rng);
  using Trainer = sb::MetaTrainer<sb::WalkerRandParamsTasks>;
  Trainer trainer(tasks, tiny_config<Trainer::Config>(), rng);
  CHECK(trainer.step(rng));
  CHECK(trainer.last_stats().finite);
  // The untrained policy falls well within H = 200 steps, so each meta-episode of T = 400 steps
  // holds more than N = 2 inner episodes.
  sb::Index last_episode = 0;
  const auto eval = trainer.evaluate(trainer.task_list(tasks, tasks.eval_tasks()), rng, 2,
                                     [&](const auto& step) { last_episode = std::max(last_episode, step.episode); });
  CHECK(last_episode > 1);
  REQUIRE(eval.episode_returns.size() == 2);
  CHECK(std::isfinite(eval.return_mean));
  CHECK(eval.return_mean != 0.0);
  CHECK(eval.episode_returns[0] + eval.episode_returns[1] == doctest::Approx(eval.return_mean).epsilon(1e-9));
}

TEST_CASE("the MuJoCo task configs' describe() names each of their fields once") {
  sb::test::check_description<sb::CheetahVelSparseConfig>("CheetahVelSparseConfig");
  sb::test::check_description<sb::CheetahVelSparseTasksConfig>("CheetahVelSparseTasksConfig");
  sb::test::check_description<sb::WalkerRandParamsConfig>("WalkerRandParamsConfig");
  sb::test::check_description<sb::WalkerRandParamsTasksConfig>("WalkerRandParamsTasksConfig");
}
