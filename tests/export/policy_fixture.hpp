// SPDX-License-Identifier: MIT
// Shared by the policy-export generator and its test: small seeded MetaTrainers (one per variant)
// over a point-robot task set whose environments record every action they receive.
#pragma once
#include <simbelief/env/point_robot.hpp>
#include <simbelief/training/meta_trainer.hpp>

#include <memory>
#include <string>
#include <vector>

namespace export_fixture {
namespace sb = simbelief;

/// Every (inner-box) action any copy of the environment received, in order.
struct ActionLog {
  std::vector<Eigen::VectorXd> actions;
};

/// PointRobot that appends each action to a shared log.
class RecordingRobot {
 public:
  using Task = sb::PointRobot::Task;
  RecordingRobot(sb::PointRobot inner, std::shared_ptr<ActionLog> log) : inner_(std::move(inner)), log_(std::move(log)) {}
  sb::Index observation_dim() const { return inner_.observation_dim(); }
  sb::Index action_dim() const { return inner_.action_dim(); }
  sb::Index episode_length() const { return inner_.episode_length(); }
  const Eigen::VectorXd& action_low() const { return inner_.action_low(); }
  const Eigen::VectorXd& action_high() const { return inner_.action_high(); }
  const Eigen::VectorXd& reset(sb::Rng& rng) { return inner_.reset(rng); }
  sb::StepResult step(const Eigen::VectorXd& a) {
    log_->actions.push_back(a);
    return inner_.step(a);
  }
  const Eigen::VectorXd& observation() const { return inner_.observation(); }
  void set_task(const Task& t) { inner_.set_task(t); }

 private:
  sb::PointRobot inner_;
  std::shared_ptr<ActionLog> log_;
};

class RecordingTasks {
 public:
  using Environment = RecordingRobot;
  using Task = sb::PointRobotTasks::Task;
  RecordingTasks(sb::PointRobotTasks tasks, std::shared_ptr<ActionLog> log) : tasks_(std::move(tasks)), log_(std::move(log)) {}
  sb::Index num_tasks() const { return tasks_.num_tasks(); }
  const Task& task(sb::Index i) const { return tasks_.task(i); }
  const std::vector<sb::Index>& train_tasks() const { return tasks_.train_tasks(); }
  const std::vector<sb::Index>& eval_tasks() const { return tasks_.eval_tasks(); }
  RecordingRobot make_environment() const { return RecordingRobot(tasks_.make_environment(), log_); }
  const sb::PointRobotTasks& inner() const { return tasks_; }
  ActionLog& log() const { return *log_; }

 private:
  sb::PointRobotTasks tasks_;
  std::shared_ptr<ActionLog> log_;
};

using Trainer = sb::MetaTrainer<RecordingTasks>;

/// The exported variants: names (also the generated namespaces) and their configurations.
inline const std::vector<std::string>& variants() {
  static const std::vector<std::string> v{"policy_reference_encoder", "policy_offset_inside", "policy_offset_outside_latent_off"};
  return v;
}

inline Trainer::Config config(const std::string& variant) {
  Trainer::Config c;
  // Small everywhere except where a variant exercises a kernel path (GEMV column blocks, packet tails).
  c.learner.vae.encoder = {.hidden_dim = 20, .latent_dim = 3, .action_embedding = 4, .state_embedding = 8, .reward_embedding = 4};
  c.learner.vae.decoder = {.state_embedding = 8, .hidden = {16}};
  c.learner.dynamics.reward = {.hidden = {16}};
  c.learner.dynamics.transition = {.hidden = {16}, .output_activation = sb::Activation::relu};
  c.learner.dynamics.inverse = {.hidden = {16}};
  c.learner.dynamics.action_embedding = 0;
  c.learner.dynamics.latent_state_dim = 8;
  c.learner.dynamics.transition_width = 16;
  c.learner.latent_belief_hidden = {16};
  c.learner.belief.offset_hidden = {16};
  c.agent.policy.net = {.hidden = {136, 24}};  // 136 inputs to the second layer: Eigen's 16-column GEMV blocks
  c.agent.critic.net = {.hidden = {32, 32}};
  c.iterations = 2;
  c.initial_rollouts = 1;
  c.tasks_per_iteration = 2;
  c.rollouts_per_task = 1;
  c.rl_updates_per_iteration = 4;
  c.vae_updates_per_iteration = 3;
  c.meta_batch = 4;
  c.batch_per_task = 8;
  if (variant == "policy_reference_encoder") {
    // The reference point-robot encoder (H = 128: W_hh is 384 x 128, cut into row panels and column blocks).
    c.learner.vae.encoder = {.hidden_dim = 128, .latent_dim = 5, .action_embedding = 0, .state_embedding = 32, .reward_embedding = 8};
    c.learner.latent_belief_hidden = {64, 64};
  } else if (variant == "policy_offset_inside") {
    c.learner.belief.offset = sb::OffsetMode::inside;
    c.learner.belief.weight_specific = 0.3;
    c.learner.belief.weight_latent = 0.7;
    c.fix_eval_prior = true;
    c.fix_reset_after_encode = true;
  } else if (variant == "policy_offset_outside_latent_off") {
    c.learner.belief.offset = sb::OffsetMode::outside;
    c.learner.latent_belief = false;
    c.wrapper.episodes_per_task = 3;
  }
  return c;
}

/// A trainer of `variant` after its training iterations (seeded: equal calls give equal bits).
inline Trainer trained(const std::string& variant) {
  sb::Rng rng{20250101};
  RecordingTasks tasks(sb::PointRobotTasks({.num_tasks = 10, .num_train = 8, .num_eval = 2}, rng), std::make_shared<ActionLog>());
  Trainer trainer(std::move(tasks), config(variant), rng);
  while (!trainer.step(rng)) {
  }
  return trainer;
}

}  // namespace export_fixture
