// SPDX-License-Identifier: MIT
/// @file
/// @brief Rl2Trainer's longer members, defined out of the class: collection of one meta-episode
/// and the meta-test (docs/baselines.md, "RL²"). Included by rl2_trainer.hpp.
#pragma once
#include <simbelief/training/rl2_trainer.hpp>

namespace simbelief {

template <TaskDistribution Tasks, Module Net, RecurrentModule Rnn>
  requires std::same_as<typename Net::Scalar, typename Rnn::Scalar>
void Rl2Trainer<Tasks, Net, Rnn>::collect(Index slot, bool random_actions, Rng& rng) {
  const Index d_a = env_.action_dim(), T = env_.episode_length();
  env_.set_task(tasks_.task(tasks_.train_tasks()[std::size_t(slot)]));
  Eigen::VectorXd obs = env_.reset(rng);
  episode_obs_.resize(env_.observation_dim(), T + 1);
  episode_action_.resize(d_a, T);
  episode_reward_.resize(1, T);
  episode_terminal_.resize(1, T);
  typename Agent::Actor::State state = agent_.actor().initial_state(1);
  prev_action_.setZero(d_a, 1);
  prev_reward_.setZero(1, 1);
  Eigen::VectorXd action(d_a);
  for (Index t = 0; t < T; ++t) {
    obs_ = obs.cast<S>();
    episode_obs_.col(t) = obs_;
    if (random_actions) {
      for (Index d = 0; d < d_a; ++d) action[d] = uniform(rng, -1.0, 1.0);
    } else {
      action = agent_.actor().act_sample(prev_action_, prev_reward_, obs_, state, rng, Compute{})
                   .action.col(0).template cast<double>();
    }
    const StepResult r = env_.step(action);
    episode_action_.col(t) = action.cast<S>();
    episode_reward_(0, t) = S(r.reward);
    episode_terminal_(0, t) = config_.terminal_on_success && r.success ? S(1) : S(0);
    prev_action_ = episode_action_.col(t);
    prev_reward_(0, 0) = S(r.reward);
    ++env_steps_;
    obs = env_.acting_observation();  // the next input's o (the wrapper's boundary rule)
  }
  episode_obs_.col(T) = obs.cast<S>();
  buffer_.add(episode_obs_, episode_action_, episode_reward_, episode_terminal_);
}

template <TaskDistribution Tasks, Module Net, RecurrentModule Rnn>
  requires std::same_as<typename Net::Scalar, typename Rnn::Scalar>
template <class Observer>
EvaluationResult Rl2Trainer<Tasks, Net, Rnn>::evaluate(const std::vector<typename Tasks::Task>& tasks, Rng& rng,
                                                         Index episodes, Observer&& observer) {
  detail::require(episodes >= 1, "Rl2Trainer::evaluate", "episodes", "must be >= 1", episodes);
  BamdpWrapperConfig wrapper = env_.config();
  wrapper.episodes_per_task = episodes;
  EvaluationTally tally(Index(tasks.size()), episodes);
  Step info;
  info.belief = &acting_;
  const Index d_a = env_.action_dim();
  Eigen::VectorXd action(d_a);
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    Env env(env_.inner(), wrapper);
    env.set_task(tasks[i]);
    Eigen::VectorXd obs = env.reset(rng);
    typename Agent::Actor::State state = agent_.actor().initial_state(1);  // reset at the meta-episode start only
    prev_action_.setZero(d_a, 1);
    prev_reward_.setZero(1, 1);
    tally.begin_task();
    info.task = Index(i);
    while (!env.done()) {
      obs_ = obs.cast<S>();
      action = agent_.actor().act_mean(prev_action_, prev_reward_, obs_, state, Compute{}).col(0).template cast<double>();
      acting_.hidden = state;
      info.agent_input = &agent_.actor().last_step_input();
      const StepResult r = env.step(action);
      const Eigen::VectorXd& next = env.observation();
      tally.add_step(env.episode_index(), r);
      info.episode = env.episode_index();
      info.step = env.step_in_episode() - 1;
      info.observation = &obs;
      info.next_observation = &next;
      info.action = &action;
      info.result = &r;
      observer(static_cast<const Step&>(info));
      prev_action_ = action.cast<S>();
      prev_reward_(0, 0) = S(r.reward);
      obs = env.acting_observation();
    }
    tally.end_task();
  }
  return tally.finish();
}

}  // namespace simbelief
