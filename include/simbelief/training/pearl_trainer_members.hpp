// SPDX-License-Identifier: MIT
/// @file
/// @brief PearlTrainer's longer members, defined out of the class: Config validation, collection, one
/// RL update and the meta-test (docs/baselines.md, "PEARL"). Included by pearl_trainer.hpp.
#pragma once
#include <simbelief/training/pearl_trainer.hpp>

namespace simbelief {

template <TaskDistribution Tasks, Module EncoderNet, MetaTrainerAgent Agent>
  requires std::same_as<typename EncoderNet::Scalar, typename Agent::Scalar>
auto PearlTrainer<Tasks, EncoderNet, Agent>::validated(Config c) -> Config {
  constexpr const char* where = "PearlTrainer::Config";
  detail::require(c.iterations >= 0, where, "iterations", "must be >= 0", c.iterations);
  detail::require(c.initial_episodes >= 1, where, "initial_episodes", "must be >= 1 (every task needs data)",
                  c.initial_episodes);
  detail::require(c.tasks_per_iteration >= 0, where, "tasks_per_iteration", "must be >= 0", c.tasks_per_iteration);
  detail::require(c.prior_episodes >= 0, where, "prior_episodes", "must be >= 0", c.prior_episodes);
  detail::require(c.posterior_episodes >= 0, where, "posterior_episodes", "must be >= 0", c.posterior_episodes);
  detail::require(c.extra_posterior_episodes >= 0, where, "extra_posterior_episodes", "must be >= 0",
                  c.extra_posterior_episodes);
  detail::require(c.tasks_per_iteration == 0 || c.prior_episodes + c.posterior_episodes >= 1, where,
                  "posterior_episodes", "prior_episodes + posterior_episodes must be >= 1 (a collected task's "
                  "encoder buffer is cleared and must be refilled)", c.posterior_episodes);
  detail::require(c.rl_updates_per_iteration >= 0, where, "rl_updates_per_iteration", "must be >= 0",
                  c.rl_updates_per_iteration);
  detail::require(c.meta_batch >= 1, where, "meta_batch", "must be >= 1", c.meta_batch);
  detail::require(c.batch_per_task >= 1, where, "batch_per_task", "must be >= 1", c.batch_per_task);
  detail::require(c.context_batch >= 1, where, "context_batch", "must be >= 1", c.context_batch);
  detail::require(std::isfinite(c.kl_weight) && c.kl_weight >= 0, where, "kl_weight", "must be finite and >= 0",
                  c.kl_weight);
  detail::require(std::isfinite(c.reward_scale) && c.reward_scale > 0, where, "reward_scale", "must be finite and > 0",
                  c.reward_scale);
  detail::require(c.prior_eval_episodes >= 0, where, "prior_eval_episodes", "must be >= 0", c.prior_eval_episodes);
  detail::require(c.policy_buffer_capacity >= 1, where, "policy_buffer_capacity", "must be >= 1",
                  c.policy_buffer_capacity);
  detail::require(c.encoder_buffer_capacity >= 1, where, "encoder_buffer_capacity", "must be >= 1",
                  c.encoder_buffer_capacity);
  ExecutionContext::check(c.threads, c.products, where);
  return c;
}

template <TaskDistribution Tasks, Module EncoderNet, MetaTrainerAgent Agent>
  requires std::same_as<typename EncoderNet::Scalar, typename Agent::Scalar>
bool PearlTrainer<Tasks, EncoderNet, Agent>::step(Rng& rng) {
  if (iteration_ >= config_.iterations) return true;
  const auto t0 = std::chrono::steady_clock::now();
  Stats stats;
  const Index train_count = Index(tasks_.train_tasks().size());
  if (iteration_ == 0)
    for (Index t = 0; t < train_count; ++t) collect(t, config_.initial_episodes, Z::prior, true, rng);
  for (Index k = 0; k < config_.tasks_per_iteration; ++k) {
    const Index t = Index(uniform_index(rng, std::uint64_t(train_count)));
    encoder_buffers_.task(t).clear();
    collect(t, config_.prior_episodes, Z::prior, true, rng);
    collect(t, config_.posterior_episodes, Z::posterior, true, rng);
    collect(t, config_.extra_posterior_episodes, Z::posterior, false, rng);
  }
  const auto t1 = std::chrono::steady_clock::now();
  const Compute compute = context_->compute();
  for (Index u = 0; u < config_.rl_updates_per_iteration; ++u) {
    rl_update(rng, stats, compute);
    fold_update_stats(stats, u, config_.rl_updates_per_iteration);
  }
  const auto t2 = std::chrono::steady_clock::now();
  close_iteration(stats, ++iteration_, env_steps_, config_.rl_updates_per_iteration, t0, t1, t2);
  last_ = stats;
  return iteration_ >= config_.iterations;
}

template <TaskDistribution Tasks, Module EncoderNet, MetaTrainerAgent Agent>
  requires std::same_as<typename EncoderNet::Scalar, typename Agent::Scalar>
void PearlTrainer<Tasks, EncoderNet, Agent>::sample_posterior_z(ConstMatrixRef<S> context, Rng& rng) {
  encoder_.posterior(context, 1);
  acting_.mean = encoder_.mean();
  acting_.variance = encoder_.variance();
  acting_.resample(rng);
}

template <TaskDistribution Tasks, Module EncoderNet, MetaTrainerAgent Agent>
  requires std::same_as<typename EncoderNet::Scalar, typename Agent::Scalar>
void PearlTrainer<Tasks, EncoderNet, Agent>::assemble_context(const Batch<S>& rows) {
  const Index n = rows.size();
  contexts_.resize(context_dim(), n);
  contexts_.topRows(obs_dim_) = rows.obs;
  contexts_.middleRows(obs_dim_, act_dim_) = rows.action;
  contexts_.row(obs_dim_ + act_dim_) = rows.reward;
  if (config_.context_next_obs) contexts_.bottomRows(obs_dim_) = rows.next_obs;
}

template <TaskDistribution Tasks, Module EncoderNet, MetaTrainerAgent Agent>
  requires std::same_as<typename EncoderNet::Scalar, typename Agent::Scalar>
void PearlTrainer<Tasks, EncoderNet, Agent>::collect(Index slot, Index episodes, Z schedule, bool to_encoder_buffer,
                                                      Rng& rng) {
  if (episodes == 0) return;
  // One inner episode per BAMDP meta-episode: PEARL's trajectories are separate episodes.
  Env env(env_.inner(), {.episodes_per_task = 1, .fix_inner_boundary = false});
  env.set_task(tasks_.task(tasks_.train_tasks()[std::size_t(slot)]));
  sample_prior_z(rng);  // each collection call starts from the prior (oyster: clear_z)
  Eigen::VectorXd action(act_dim_);
  for (Index e = 0; e < episodes; ++e) {
    Eigen::VectorXd obs = env.reset(rng);
    while (!env.done()) {
      policy_input(obs, acting_.z, x_);
      action = agent_.policy().sample_detached(x_, rng, Compute{}).action.col(0).template cast<double>();
      const StepResult r = env.step(action);
      const Eigen::VectorXd& next = env.observation();
      const bool terminal = config_.terminal_on_success && r.success;
      const auto o = obs.head(obs_dim_);
      const auto o_next = next.head(obs_dim_);
      policy_buffers_.task(slot).add(o, action, r.reward, o_next, terminal);
      if (to_encoder_buffer) encoder_buffers_.task(slot).add(o, action, r.reward, o_next, terminal);
      ++env_steps_;
      obs = next;
    }
    if (schedule == Z::posterior && encoder_buffers_.task(slot).size() > 0) {
      encoder_buffers_.task(slot).sample(config_.context_batch, rng, context_rows_);
      assemble_context(context_rows_);
      sample_posterior_z(contexts_, rng);
    } else {
      sample_prior_z(rng);
    }
  }
}

template <TaskDistribution Tasks, Module EncoderNet, MetaTrainerAgent Agent>
  requires std::same_as<typename EncoderNet::Scalar, typename Agent::Scalar>
void PearlTrainer<Tasks, EncoderNet, Agent>::rl_update(Rng& rng, Stats& stats, const Compute& compute) {
  const Index M = config_.meta_batch, B = config_.batch_per_task, N = config_.context_batch;
  const Index K = encoder_.latent_dim(), train_count = Index(tasks_.train_tasks().size());
  update_tasks_.resize(std::size_t(M));
  for (auto& t : update_tasks_) t = Index(uniform_index(rng, std::uint64_t(train_count)));
  // 1. q(z | c) per task from an unordered context of its encoder buffer; one z per task.
  encoder_buffers_.sample(update_tasks_, N, rng, context_rows_);
  assemble_context(context_rows_);
  encoder_.zero_grad();
  encoder_.infer(contexts_, M, compute);
  const Matrix<S>& mean = encoder_.mean();
  const Matrix<S>& variance = encoder_.variance();
  eps_.resize(K, M);
  fill_standard_normal(eps_, rng);
  z_ = mean.array() + detail::exact_sqrt(variance.array()) * eps_.array();
  // 2. The critic step on x = [o, z], x' = [o', z]; its dL_Q/dz and the KL train the encoder.
  policy_buffers_.sample(update_tasks_, B, rng, rows_);
  const Index d_x = obs_dim_ + K;
  agent_batch_.resize(d_x, act_dim_, M * B);
  agent_batch_.obs.topRows(obs_dim_) = rows_.obs;
  agent_batch_.next_obs.topRows(obs_dim_) = rows_.next_obs;
  for (Index m = 0; m < M; ++m) {
    agent_batch_.obs.block(obs_dim_, m * B, K, B).colwise() = z_.col(m);
    agent_batch_.next_obs.block(obs_dim_, m * B, K, B).colwise() = z_.col(m);
  }
  agent_batch_.action = rows_.action;
  agent_batch_.reward = rows_.reward;
  agent_batch_.terminal = rows_.terminal;
  typename Agent::Stats sac;
  agent_.update_critic(agent_batch_, rng, sac, true, compute);
  const Matrix<S>& d_x_q = agent_.critic_obs_gradient();
  dz_.resize(K, M);
  for (Index m = 0; m < M; ++m) dz_.col(m) = d_x_q.block(obs_dim_, m * B, K, B).rowwise().sum();
  // z = mu + sqrt(var) eps: dz/dvar = eps / (2 sqrt(var)); KL(q || N(0, I)) summed: d/dmu = mu,
  // d/dvar = (1 - 1/var) / 2. The critic's part in PEARL's units: times c^2 (Config::reward_scale).
  const S w = S(config_.kl_weight), scale = S(config_.reward_scale * config_.reward_scale);
  d_variance_ = scale * dz_.array() * eps_.array() / (S(2) * detail::exact_sqrt(variance.array())) +
                w * S(0.5) * (S(1) - variance.array().inverse());
  d_mean_ = scale * dz_ + w * mean;
  PearlStats pearl;
  pearl.kl = kl_to_standard_normal<S>(mean, variance);
  pearl.posterior_variance = double(variance.mean());
  encoder_.backward(d_mean_, d_variance_, compute);
  pearl.encoder_grad_norm = double(encoder_.gradients().norm());
  pearl.finite = std::isfinite(pearl.kl) && std::isfinite(pearl.encoder_grad_norm);
  encoder_optim_.step(encoder_.parameters(), encoder_.gradients());
  // 3. The actor step on x with z held fixed.
  agent_.update_actor(agent_batch_.obs, rng, sac, false, compute);
  stats.sac = sac;
  stats.latent = pearl;
  stats.finite = stats.finite && sac.finite && pearl.finite;
}

template <TaskDistribution Tasks, Module EncoderNet, MetaTrainerAgent Agent>
  requires std::same_as<typename EncoderNet::Scalar, typename Agent::Scalar>
template <class Observer>
EvaluationResult PearlTrainer<Tasks, EncoderNet, Agent>::evaluate(const std::vector<typename Tasks::Task>& tasks,
                                                                   Rng& rng, Index episodes, Observer&& observer) {
  detail::require(episodes >= 1, "PearlTrainer::evaluate", "episodes", "must be >= 1", episodes);
  BamdpWrapperConfig wrapper = env_.config();
  wrapper.episodes_per_task = episodes;
  wrapper.fix_inner_boundary = true;  // PEARL's episodes are separate trajectories: act on the new start
  EvaluationTally tally(Index(tasks.size()), episodes);
  Step info;
  info.belief = &acting_;
  info.agent_input = &x_;
  Eigen::VectorXd action(act_dim_);
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    Env env(env_.inner(), wrapper);
    env.set_task(tasks[i]);
    Eigen::VectorXd obs = env.reset(rng);
    episode_context_.resize(context_dim(), env.episode_length());
    Index seen = 0, finished = 0;
    sample_prior_z(rng);
    tally.begin_task();
    info.task = Index(i);
    while (!env.done()) {
      policy_input(obs, acting_.z, x_);
      action = agent_.policy().mean_action(x_, Compute{}).col(0).template cast<double>();
      const StepResult r = env.step(action);
      const Eigen::VectorXd& next = env.observation();
      auto c = episode_context_.col(seen++);
      c.head(obs_dim_) = obs.head(obs_dim_).template cast<S>();
      c.segment(obs_dim_, act_dim_) = action.template cast<S>();
      c(obs_dim_ + act_dim_) = S(r.reward);
      if (config_.context_next_obs) c.tail(obs_dim_) = next.head(obs_dim_).template cast<S>();
      tally.add_step(env.episode_index(), r);
      info.episode = env.episode_index();
      info.step = env.step_in_episode() - 1;
      info.observation = &obs;
      info.next_observation = &next;
      info.action = &action;
      info.result = &r;
      observer(static_cast<const Step&>(info));
      if (env.done()) break;
      const bool boundary = env.inner_done();
      if (boundary) ++finished;
      // Between episodes: a prior sample for the first prior_eval_episodes, then one sample of the
      // posterior of everything seen in this meta-episode; online, that posterior after every step.
      const bool posterior = finished >= config_.prior_eval_episodes;
      if (posterior && (boundary || config_.online_posterior)) {
        sample_posterior_z(episode_context_.leftCols(seen), rng);
      } else if (boundary) {
        sample_prior_z(rng);
      }
      obs = env.acting_observation();
    }
    tally.end_task();
  }
  return tally.finish();
}

}  // namespace simbelief
