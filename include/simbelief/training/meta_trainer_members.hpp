// SPDX-License-Identifier: MIT
/// @file
/// @brief MetaTrainer's longer members, defined out of the class: evaluation, Config validation, one meta-episode
/// of acting (collection or evaluation, docs/algorithm.md §5.3, §5.5) and one RL update (§3.7).
/// Included by meta_trainer.hpp.
#pragma once
#include <simbelief/training/meta_trainer.hpp>

namespace simbelief {

template <TaskDistribution Tasks, BeliefLearner Learner, MetaTrainerAgent Agent>
  requires std::same_as<typename Learner::Scalar, typename Agent::Scalar>
template <class Observer>
EvaluationResult MetaTrainer<Tasks, Learner, Agent>::evaluate(const std::vector<typename Tasks::Task>& tasks, Rng& rng,
                                                              Index episodes, Observer&& observer) {
  detail::require(episodes >= 1, "MetaTrainer::evaluate", "episodes", "must be >= 1", episodes);
  BamdpWrapperConfig wrapper = env_.config();
  wrapper.episodes_per_task = episodes;
  EvaluationTally tally(Index(tasks.size()), episodes);
  Step info;
  info.belief = &acting_;
  info.agent_input = &x_;
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    Env env(env_.inner(), wrapper);
    env.set_task(tasks[i]);
    tally.begin_task();
    info.task = Index(i);
    run_meta_episode(env, rng, Mode::evaluate, [&](Index episode, const StepResult& r, const Eigen::VectorXd& obs,
                                                   const Eigen::VectorXd& action) {
      tally.add_step(episode, r);
      info.episode = episode;
      info.step = env.step_in_episode() - 1;
      info.observation = &obs;
      info.next_observation = &env.observation();
      info.action = &action;
      info.result = &r;
      observer(static_cast<const Step&>(info));
    });
    tally.end_task();
  }
  return tally.finish();
}

template <TaskDistribution Tasks, BeliefLearner Learner, MetaTrainerAgent Agent>
  requires std::same_as<typename Learner::Scalar, typename Agent::Scalar>
auto MetaTrainer<Tasks, Learner, Agent>::validated(Config c) -> Config {
  constexpr const char* where = "MetaTrainer::Config";
  detail::require(c.iterations >= 0, where, "iterations", "must be >= 0", c.iterations);
  detail::require(c.initial_rollouts >= 1, where, "initial_rollouts", "must be >= 1 (every task needs data)",
                  c.initial_rollouts);
  detail::require(c.tasks_per_iteration >= 0, where, "tasks_per_iteration", "must be >= 0", c.tasks_per_iteration);
  detail::require(c.rollouts_per_task >= 0, where, "rollouts_per_task", "must be >= 0", c.rollouts_per_task);
  detail::require(c.rl_updates_per_iteration >= 0, where, "rl_updates_per_iteration", "must be >= 0",
                  c.rl_updates_per_iteration);
  detail::require(c.vae_updates_per_iteration >= 0, where, "vae_updates_per_iteration", "must be >= 0",
                  c.vae_updates_per_iteration);
  ExecutionContext::check(c.threads, c.products, where);
  detail::require(c.meta_batch >= 1, where, "meta_batch", "must be >= 1", c.meta_batch);
  detail::require(c.batch_per_task >= 1, where, "batch_per_task", "must be >= 1", c.batch_per_task);
  detail::require(c.vae_sequences_per_task >= 1, where, "vae_sequences_per_task", "must be >= 1",
                  c.vae_sequences_per_task);
  detail::require(c.policy_buffer_capacity >= 1, where, "policy_buffer_capacity", "must be >= 1",
                  c.policy_buffer_capacity);
  detail::require(c.sac_lr_decay_start >= 0 && c.sac_lr_decay_start <= 1, where, "sac_lr_decay_start",
                  "must be in [0, 1]", c.sac_lr_decay_start);
  detail::require(c.sac_lr_final_scale > 0 && c.sac_lr_final_scale <= 1, where, "sac_lr_final_scale",
                  "must be in (0, 1]", c.sac_lr_final_scale);
  return c;
}

template <TaskDistribution Tasks, BeliefLearner Learner, MetaTrainerAgent Agent>
  requires std::same_as<typename Learner::Scalar, typename Agent::Scalar>
template <class OnStep>
void MetaTrainer<Tasks, Learner, Agent>::run_meta_episode(Env& env, Rng& rng, Mode mode, OnStep&& on_step,
                                                          Index task_slot) {
  const Index d_o = env.observation_dim(), d_a = env.action_dim();
  const Index T = env.episode_length();
  Eigen::VectorXd obs = env.reset(rng);
  begin_meta_episode(mode);
  if (mode != Mode::evaluate) {
    obs_f_ = obs.cast<S>();
    learner_.store_row(obs_f_, acting_, aug_);
    episode_actions_.resize(d_a, T);
    episode_next_obs_.resize(d_o, T);
    episode_rewards_.resize(1, T);
    if constexpr (learner_observes_collection) episode_next_rows_.resize(learner_.stored_dim(), T);
  }
  Eigen::VectorXd action(d_a);
  for (Index t = 0; t < T; ++t) {
    obs_f_ = obs.cast<S>();
    if (mode == Mode::warmup) {
      for (Index d = 0; d < d_a; ++d) {
        // B5: the reference samples the inner env's own box and feeds it as a policy action.
        const double lo = config_.fix_warmup_actions ? -1.0 : env.inner().action_low()[d];
        const double hi = config_.fix_warmup_actions ? 1.0 : env.inner().action_high()[d];
        action[d] = uniform(rng, lo, hi);
      }
    } else {
      learner_.agent_input(obs_f_, acting_, x_);
      if (mode == Mode::evaluate) action = agent_.policy().mean_action(x_, Compute{}).col(0).template cast<double>();
      else action = agent_.policy().sample_detached(x_, rng, Compute{}).action.col(0).template cast<double>();
    }
    const StepResult r = env.step(action);
    on_step(env.episode_index(), r, obs, action);  // beliefs still those the action was chosen from
    const Eigen::VectorXd& next = env.observation();
    next_f_ = next.cast<S>();
    action_f_ = action.cast<S>();
    reward_f_.setConstant(1, 1, S(r.reward));
    // B4: the reference zeroes the hidden state before encoding the meta-episode's last transition.
    learner_.observe(action_f_, next_f_, reward_f_, r.done && !config_.fix_reset_after_encode, acting_);
    if (mode != Mode::evaluate) {
      learner_.store_row(next_f_, acting_, next_aug_);
      policy_buffers_.task(task_slot).add(aug_, action, r.reward, next_aug_, r.success);
      episode_actions_.col(t) = action_f_;
      episode_next_obs_.col(t) = next_f_;
      episode_rewards_(0, t) = S(r.reward);
      if constexpr (learner_observes_collection) episode_next_rows_.col(t) = next_aug_;
      aug_.swap(next_aug_);
      ++env_steps_;
    }
    obs = env.acting_observation();  // B6 handled by the wrapper's config
  }
  if (mode != Mode::evaluate) {
    vae_buffers_.add(task_slot, episode_actions_, episode_next_obs_, episode_rewards_);
    if constexpr (learner_observes_collection)
      learner_.observe_collected_meta_episode(episode_next_rows_, episode_rewards_, rng, Compute{});
  }
}

template <TaskDistribution Tasks, BeliefLearner Learner, MetaTrainerAgent Agent>
  requires std::same_as<typename Learner::Scalar, typename Agent::Scalar>
void MetaTrainer<Tasks, Learner, Agent>::begin_meta_episode(Mode mode) {
  if constexpr (requires { learner_.reference_evaluation_prior(acting_); }) {
    if (mode == Mode::evaluate && !config_.fix_eval_prior) {
      learner_.reference_evaluation_prior(acting_);
      return;
    }
  }
  learner_.begin_meta_episode(acting_);
}

template <TaskDistribution Tasks, BeliefLearner Learner, MetaTrainerAgent Agent>
  requires std::same_as<typename Learner::Scalar, typename Agent::Scalar>
void MetaTrainer<Tasks, Learner, Agent>::rl_update(Rng& rng, Stats& stats, bool draw_next, const Compute& compute) {
  // `compute` is the context's: with 2 or more threads every large product is cut in two halves
  // that may run on the second core (detail/lanes.hpp); the cut depends only on shapes, so the
  // results do not depend on it.
  Batch<S>& agent_batch = agent_batches_[current_batch_];
  if (!batch_drawn_) draw_batch(rng, agent_batch, compute);
  batch_drawn_ = false;
  typename Agent::Stats sac;
  // The critic step (SAC parameters) and the learner's step read the same inputs and write
  // disjoint state; the learner decides where the critic step runs (BisimBeliefLearner: first when
  // an offset mode needs its dL/dx, else beside L_dyn on the lane from parallel_latent_min_rows).
  // The learner's step has its own random stream either way, so the results do not depend on it.
  Rng latent_rng(rng());
  CriticStepOf critic{agent_, agent_batch, rng, sac,
                      config_.threads > 1 && batch_.size() >= config_.parallel_latent_min_rows};
  stats.latent = learner_.update(batch_, config_.meta_batch, config_.batch_per_task, latent_rng, critic, compute);
  learner_.rebuild_actor_input(batch_, agent_batch.obs, compute);
  bool actor_done = false;
  if constexpr (requires { agent_.begin_actor_update(agent_batch.obs, rng, compute); }) {
    if (draw_next) {
      // After the actor step's draws nothing of this update uses rng, batch_ or the learner's
      // input buffers, and psi_l has had its step: the next update's batch (the next draws from
      // rng, as in sequence) is built beside the rest of the actor step, into the other buffer.
      // Without a lane it simply runs first; either way the bits are those of one update after
      // the other.
      agent_.begin_actor_update(agent_batch.obs, rng, compute);
      Batch<S>& next = agent_batches_[1 - current_batch_];
      auto next_batch = [&] { draw_batch(rng, next, compute.without_lane()); };
      detail::run_beside(compute, next_batch,
                         [&] { agent_.finish_actor_update(agent_batch.obs, sac, false, compute); });
      current_batch_ = 1 - current_batch_;
      batch_drawn_ = true;
      actor_done = true;
    }
  }
  if (!actor_done) agent_.update_actor(agent_batch.obs, rng, sac, false, compute);
  stats.sac = sac;
  stats.finite = stats.finite && sac.finite && stats.latent.finite;
}

}  // namespace simbelief
