// SPDX-License-Identifier: MIT
/// @file
/// @brief MetacureTrainer's longer members, defined out of the class: Config validation, collection,
/// one RL update and the meta-test (docs/baselines.md, "MetaCURE"). Included by metacure_trainer.hpp.
#pragma once
#include <simbelief/training/metacure_trainer.hpp>

namespace simbelief {

template <TaskDistribution Tasks, MetaTrainerAgent Agent, CausalBeliefEncoder Encoder>
  requires std::same_as<typename Encoder::Scalar, typename Agent::Scalar>
auto MetacureTrainer<Tasks, Agent, Encoder>::validated(Config c) -> Config {
  constexpr const char* where = "MetacureTrainer::Config";
  detail::require(c.exploration_episodes >= 1, where, "exploration_episodes", "must be >= 1", c.exploration_episodes);
  detail::require(c.iterations >= 0, where, "iterations", "must be >= 0", c.iterations);
  detail::require(c.initial_exploration_rollouts >= 1, where, "initial_exploration_rollouts",
                  "must be >= 1 (every task's encoder buffer needs a sequence)", c.initial_exploration_rollouts);
  detail::require(c.initial_episodes >= 0, where, "initial_episodes", "must be >= 0", c.initial_episodes);
  detail::require(c.tasks_per_iteration >= 0, where, "tasks_per_iteration", "must be >= 0", c.tasks_per_iteration);
  detail::require(c.exploration_rollouts >= 0, where, "exploration_rollouts", "must be >= 0", c.exploration_rollouts);
  detail::require(c.prior_episodes >= 0, where, "prior_episodes", "must be >= 0", c.prior_episodes);
  detail::require(c.posterior_episodes >= 0, where, "posterior_episodes", "must be >= 0", c.posterior_episodes);
  detail::require(c.extra_posterior_episodes >= 0, where, "extra_posterior_episodes", "must be >= 0",
                  c.extra_posterior_episodes);
  detail::require(c.rl_updates_per_iteration >= 0, where, "rl_updates_per_iteration", "must be >= 0",
                  c.rl_updates_per_iteration);
  detail::require(c.meta_batch >= 1, where, "meta_batch", "must be >= 1", c.meta_batch);
  detail::require(c.batch_per_task >= 0, where, "batch_per_task", "must be >= 0 (0: E H)", c.batch_per_task);
  for (const auto& [name, value] : {std::pair<const char*, double>{"kl_weight", c.kl_weight},
                                    {"intrinsic_weight", c.intrinsic_weight},
                                    {"reward_prediction_scale", c.reward_prediction_scale},
                                    {"transition_prediction_scale", c.transition_prediction_scale}})
    detail::require(std::isfinite(value) && value >= 0, where, name, "must be finite and >= 0", value);
  detail::require(std::isfinite(c.reward_scale) && c.reward_scale > 0, where, "reward_scale", "must be finite and > 0",
                  c.reward_scale);
  detail::require(c.resample_every >= 1, where, "resample_every", "must be >= 1", c.resample_every);
  detail::require(c.policy_buffer_capacity >= 1, where, "policy_buffer_capacity", "must be >= 1",
                  c.policy_buffer_capacity);
  detail::require(c.encoder_buffer_capacity >= 1, where, "encoder_buffer_capacity", "must be >= 1",
                  c.encoder_buffer_capacity);
  ExecutionContext::check(c.threads, c.products, where);
  return c;
}

template <TaskDistribution Tasks, MetaTrainerAgent Agent, CausalBeliefEncoder Encoder>
  requires std::same_as<typename Encoder::Scalar, typename Agent::Scalar>
bool MetacureTrainer<Tasks, Agent, Encoder>::step(Rng& rng) {
  if (iteration_ >= config_.iterations) return true;
  const auto t0 = std::chrono::steady_clock::now();
  Stats stats;
  const Index train_count = Index(tasks_.train_tasks().size());
  if (iteration_ == 0)
    for (Index t = 0; t < train_count; ++t) {
      for (Index r = 0; r < config_.initial_exploration_rollouts; ++r) collect_exploration(t, rng);
      collect_exploitation(t, config_.initial_episodes, false, rng);
    }
  for (Index k = 0; k < config_.tasks_per_iteration; ++k) {
    const Index t = Index(uniform_index(rng, std::uint64_t(train_count)));
    for (Index r = 0; r < config_.exploration_rollouts; ++r) collect_exploration(t, rng);
    collect_exploitation(t, config_.prior_episodes, false, rng);
    collect_exploitation(t, config_.posterior_episodes + config_.extra_posterior_episodes, true, rng);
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

template <TaskDistribution Tasks, MetaTrainerAgent Agent, CausalBeliefEncoder Encoder>
  requires std::same_as<typename Encoder::Scalar, typename Agent::Scalar>
void MetacureTrainer<Tasks, Agent, Encoder>::belief_after_sequence(const MaskedSequenceBatch<S>& seq) {
  const Index L = seq.steps;
  hidden_ = encoder_.initial_state(1);
  step_action_.setZero(act_dim_, 1);
  step_reward_.setZero(1, 1);
  for (Index k = 0; k <= L; ++k) {
    previous_step(seq, k, step_action_.col(0), step_reward_(0, 0));
    encoder_.step(step_action_, step_reward_, seq.obs.col(k), hidden_);
  }
  acting_.mean = encoder_.step_mean();
  acting_.variance = encoder_.step_variance();
}

template <TaskDistribution Tasks, MetaTrainerAgent Agent, CausalBeliefEncoder Encoder>
  requires std::same_as<typename Encoder::Scalar, typename Agent::Scalar>
void MetacureTrainer<Tasks, Agent, Encoder>::collect_exploration(Index slot, Rng& rng) {
  Env env(env_.inner(), {.episodes_per_task = config_.exploration_episodes, .fix_inner_boundary = true});
  env.set_task(tasks_.task(tasks_.train_tasks()[std::size_t(slot)]));
  const Index L = sequence_length_;
  seq_obs_.resize(obs_dim_, L + 1);
  seq_action_.resize(act_dim_, L);
  seq_reward_.resize(1, L);
  seq_boundary_.resize(1, L);
  hidden_ = encoder_.initial_state(1);
  step_action_.setZero(act_dim_, 1);
  step_reward_.setZero(1, 1);
  Eigen::VectorXd obs = env.reset(rng), action(act_dim_);
  for (Index k = 0; !env.done(); ++k) {
    step_obs_ = obs.head(obs_dim_).template cast<S>();
    encoder_.step(step_action_, step_reward_, step_obs_, hidden_);
    if (k % config_.resample_every == 0) {
      acting_.mean = encoder_.step_mean();
      acting_.variance = encoder_.step_variance();
    }
    policy_input(obs, acting_.mean, &acting_.variance, x_);
    action = exploration_.policy().sample_detached(x_, rng, Compute{}).action.col(0).template cast<double>();
    const StepResult r = env.step(action);
    const Eigen::VectorXd& next = env.observation();
    const bool terminal = config_.terminal_on_success && r.success;
    policy_buffers_.task(slot).add(obs.head(obs_dim_), action, r.reward, next.head(obs_dim_), terminal);
    ++env_steps_;
    seq_obs_.col(k) = step_obs_;
    seq_action_.col(k) = action.template cast<S>();
    seq_reward_(0, k) = S(r.reward);
    const bool boundary = env.inner_done() && !env.done();
    seq_boundary_(0, k) = boundary ? S(1) : S(0);
    if (boundary) {
      step_action_.setZero();
      step_reward_.setZero();
    } else {
      step_action_ = seq_action_.col(k);
      step_reward_(0, 0) = S(r.reward);
    }
    obs = env.done() ? next : env.acting_observation();
  }
  seq_obs_.col(L) = obs.head(obs_dim_).template cast<S>();
  encoder_buffers_[std::size_t(slot)].add(seq_obs_, seq_action_, seq_reward_, seq_boundary_);
}

template <TaskDistribution Tasks, MetaTrainerAgent Agent, CausalBeliefEncoder Encoder>
  requires std::same_as<typename Encoder::Scalar, typename Agent::Scalar>
void MetacureTrainer<Tasks, Agent, Encoder>::collect_exploitation(Index slot, Index episodes, bool posterior, Rng& rng) {
  if (episodes == 0) return;
  Env env(env_.inner(), {.episodes_per_task = 1, .fix_inner_boundary = false});
  env.set_task(tasks_.task(tasks_.train_tasks()[std::size_t(slot)]));
  Eigen::VectorXd action(act_dim_);
  for (Index e = 0; e < episodes; ++e) {
    if (posterior) {
      encoder_buffers_[std::size_t(slot)].sample(1, rng, sequence_);
      belief_after_sequence(sequence_);
      acting_.resample(rng);
    } else {
      acting_.sample_prior(encoder_.latent_dim(), rng);
    }
    Eigen::VectorXd obs = env.reset(rng);
    while (!env.done()) {
      policy_input(obs, acting_.z, nullptr, x_);
      action = exploitation_.policy().sample_detached(x_, rng, Compute{}).action.col(0).template cast<double>();
      const StepResult r = env.step(action);
      const Eigen::VectorXd& next = env.observation();
      const bool terminal = config_.terminal_on_success && r.success;
      policy_buffers_.task(slot).add(obs.head(obs_dim_), action, r.reward, next.head(obs_dim_), terminal);
      ++env_steps_;
      obs = next;
    }
  }
}

template <TaskDistribution Tasks, MetaTrainerAgent Agent, CausalBeliefEncoder Encoder>
  requires std::same_as<typename Encoder::Scalar, typename Agent::Scalar>
void MetacureTrainer<Tasks, Agent, Encoder>::rl_update(Rng& rng, Stats& stats, const Compute& compute) {
  const Index M = config_.meta_batch, L = sequence_length_, B = L, K = encoder_.latent_dim();
  const Index train_count = Index(tasks_.train_tasks().size());
  update_tasks_.resize(std::size_t(M));
  for (auto& t : update_tasks_) t = Index(uniform_index(rng, std::uint64_t(train_count)));
  // 1. One exploration meta-episode per task: inputs x_0..x_L, time-major (column k M + m).
  enc_obs_.resize(obs_dim_, (L + 1) * M);
  enc_prev_action_.resize(act_dim_, (L + 1) * M);
  enc_prev_reward_.resize(1, (L + 1) * M);
  for (Index m = 0; m < M; ++m) {
    encoder_buffers_[std::size_t(update_tasks_[std::size_t(m)])].sample(1, rng, sequence_);
    SIMBELIEF_ASSERT(sequence_.steps == L, "MetacureTrainer: stored sequences have E H steps");
    for (Index k = 0; k <= L; ++k) {
      const Index c = k * M + m;
      enc_obs_.col(c) = sequence_.obs.col(k);
      previous_step(sequence_, k, enc_prev_action_.col(c), enc_prev_reward_(0, c));
    }
  }
  encoder_.zero_grad();
  encoder_.forward(enc_prev_action_, enc_prev_reward_, enc_obs_, M, compute);
  pre_mean_ = encoder_.mean().leftCols(L * M);
  pre_variance_ = encoder_.variance().leftCols(L * M);
  if (config_.post_belief == MetacurePostBelief::continued) {
    post_mean_ = encoder_.mean().rightCols(L * M);
    post_variance_ = encoder_.variance().rightCols(L * M);
  }
  eps_.resize(K, L * M);
  fill_standard_normal(eps_, rng);
  z_ = pre_mean_.array() + detail::exact_sqrt(pre_variance_.array()) * eps_.array();
  // 2. The exploitation critic on RL row n of task m paired with belief n of that task's sequence.
  policy_buffers_.sample(update_tasks_, B, rng, rows_);
  agent_batch_.resize(obs_dim_ + K, act_dim_, M * B);
  agent_batch_.obs.topRows(obs_dim_) = rows_.obs;
  agent_batch_.next_obs.topRows(obs_dim_) = rows_.next_obs;
  predictor_in_.resize(2 * K + obs_dim_ + act_dim_, M * B);
  for_each_pair([&](Index row, Index step) {
    agent_batch_.obs.col(row).tail(K) = z_.col(step);
    agent_batch_.next_obs.col(row).tail(K) = z_.col(step);
    predictor_in_.col(row).head(K) = pre_mean_.col(step);
    predictor_in_.col(row).segment(K, K) = pre_variance_.col(step);
  });
  predictor_in_.middleRows(2 * K, obs_dim_) = rows_.obs;
  predictor_in_.bottomRows(act_dim_) = rows_.action;
  agent_batch_.action = rows_.action;
  agent_batch_.reward = rows_.reward;
  agent_batch_.terminal = rows_.terminal;
  typename Agent::Stats sac;
  exploitation_.update_critic(agent_batch_, rng, sac, true, compute);
  const Matrix<S>& d_x_q = exploitation_.critic_obs_gradient();
  MetacureStats mc;
  mc.kl = metacure_kl<S>(pre_mean_, pre_variance_, config_.kl, d_kl_mean_, d_kl_variance_);
  mc.posterior_variance = double(pre_variance_.mean());
  // z = mu + sqrt(var) eps: dz/dvar = eps / (2 sqrt(var)). The critic's part in the code's units:
  // times c^2 (Config::reward_scale). Beliefs after x_L get no gradient.
  const S w = S(config_.kl_weight), scale = S(config_.reward_scale * config_.reward_scale);
  d_mean_.setZero(K, (L + 1) * M);
  d_variance_.setZero(K, (L + 1) * M);
  for_each_pair([&](Index row, Index step) {
    const auto dz = d_x_q.col(row).segment(obs_dim_, K);
    d_mean_.col(step) = scale * dz + w * d_kl_mean_.col(step);
    d_variance_.col(step) =
        (scale * dz.array() * eps_.col(step).array() / (S(2) * detail::exact_sqrt(pre_variance_.col(step).array())))
            .matrix() +
        w * d_kl_variance_.col(step);
  });
  encoder_.backward(d_mean_, d_variance_, compute);
  mc.encoder_grad_norm = encoder_optim_.step(encoder_);
  exploitation_.update_actor(agent_batch_.obs, rng, sac, false, compute);
  // 3. The predictors on detached beliefs, then the intrinsic reward from the stepped predictors.
  {
    const Matrix<S>& y = reward_predictor_.forward(predictor_in_, compute);
    d_pred_ = y - rows_.reward;
    mc.reward_prediction = config_.reward_prediction_scale * double(d_pred_.squaredNorm()) / double(d_pred_.size());
    d_pred_ *= S(2.0 * config_.reward_prediction_scale / double(d_pred_.size()));
    reward_predictor_.zero_grad();
    reward_predictor_.backward_parameters(d_pred_, compute);
    reward_predictor_optim_.step(reward_predictor_.parameters(), reward_predictor_.gradients());
  }
  if (config_.consider_dynamics) {
    const Matrix<S>& y = transition_predictor_.forward(predictor_in_, compute);
    d_transition_pred_ = y - rows_.next_obs;
    d_transition_pred_ *= S(2.0 * config_.transition_prediction_scale / double(d_transition_pred_.size()));
    transition_predictor_.zero_grad();
    transition_predictor_.backward_parameters(d_transition_pred_, compute);
    transition_predictor_optim_.step(transition_predictor_.parameters(), transition_predictor_.gradients());
  }
  task_in_.resize(obs_dim_ + act_dim_, M * B);
  task_in_.topRows(obs_dim_) = rows_.obs;
  task_in_.bottomRows(act_dim_) = rows_.action;
  mc.task_reward_prediction =
      task_reward_predictor_.fit(update_tasks_, task_in_, rows_.reward, config_.reward_prediction_scale, compute);
  if (config_.consider_dynamics)
    task_transition_predictor_.fit(update_tasks_, task_in_, rows_.next_obs, config_.transition_prediction_scale,
                                   compute);
  reward_belief_ = reward_predictor_.predict(predictor_in_, compute);
  information_gain_reward<S>(reward_belief_, task_reward_predictor_.predict(update_tasks_, task_in_, compute),
                             rows_.reward, intrinsic_);
  if (config_.consider_dynamics) {
    transition_gain_ = transition_predictor_.predict(predictor_in_, compute);
    add_transition_information_gain<S>(transition_gain_,
                                       task_transition_predictor_.predict(update_tasks_, task_in_, compute),
                                       rows_.next_obs, intrinsic_);
  }
  mc.intrinsic_reward = double(intrinsic_.mean());
  // 4. The exploration agent on [o, b_n] -> [o', b'_n], reward r + w r_int (the encoder as updated).
  if (config_.post_belief == MetacurePostBelief::shifted) {
    // x_1..x_L, and x_L once more so that the pass has the first pass's shape (no reallocation);
    // the beliefs are causal, so the repeated input changes none of the first L.
    auto shift = [L, M](const Matrix<S>& from, Matrix<S>& to) {
      to.resize(from.rows(), from.cols());
      to.leftCols(L * M) = from.rightCols(L * M);
      to.rightCols(M) = from.rightCols(M);
    };
    shift(enc_prev_action_, shifted_prev_action_);
    shift(enc_prev_reward_, shifted_prev_reward_);
    shift(enc_obs_, shifted_obs_);
    encoder_.forward(shifted_prev_action_, shifted_prev_reward_, shifted_obs_, M, compute);
    post_mean_ = encoder_.mean().leftCols(L * M);
    post_variance_ = encoder_.variance().leftCols(L * M);
  }
  exploration_batch_.resize(obs_dim_ + 2 * K, act_dim_, M * B);
  exploration_batch_.obs.topRows(obs_dim_) = rows_.obs;
  exploration_batch_.next_obs.topRows(obs_dim_) = rows_.next_obs;
  for_each_pair([&](Index row, Index step) {
    exploration_batch_.obs.col(row).segment(obs_dim_, K) = pre_mean_.col(step);
    exploration_batch_.obs.col(row).tail(K) = pre_variance_.col(step);
    exploration_batch_.next_obs.col(row).segment(obs_dim_, K) = post_mean_.col(step);
    exploration_batch_.next_obs.col(row).tail(K) = post_variance_.col(step);
  });
  exploration_batch_.action = rows_.action;
  exploration_batch_.reward = rows_.reward + S(config_.intrinsic_weight) * intrinsic_;
  exploration_batch_.terminal = rows_.terminal;
  typename Agent::Stats explore;
  exploration_.update_critic(exploration_batch_, rng, explore, false, compute);
  exploration_.update_actor(exploration_batch_.obs, rng, explore, false, compute);
  mc.exploration_q_loss = explore.q_loss;
  mc.exploration_q_mean = explore.q_mean;
  mc.finite = std::isfinite(mc.kl) && std::isfinite(mc.encoder_grad_norm) && std::isfinite(mc.reward_prediction) &&
              std::isfinite(mc.task_reward_prediction) && std::isfinite(mc.intrinsic_reward) && explore.finite;
  stats.sac = sac;
  stats.latent = mc;
  stats.finite = stats.finite && sac.finite && mc.finite;
}

template <TaskDistribution Tasks, MetaTrainerAgent Agent, CausalBeliefEncoder Encoder>
  requires std::same_as<typename Encoder::Scalar, typename Agent::Scalar>
template <class Observer>
EvaluationResult MetacureTrainer<Tasks, Agent, Encoder>::evaluate(const std::vector<typename Tasks::Task>& tasks, Rng& rng, Index episodes,
                                               Observer&& observer) {
  detail::require(episodes >= 1, "MetacureTrainer::evaluate", "episodes", "must be >= 1", episodes);
  BamdpWrapperConfig wrapper = env_.config();
  wrapper.episodes_per_task = episodes;
  wrapper.fix_inner_boundary = true;  // every episode acts on its own start
  const Index exploring_episodes = std::min(config_.exploration_episodes, episodes - 1);
  EvaluationTally tally(Index(tasks.size()), episodes);
  Step info;
  info.belief = &acting_;
  info.agent_input = &x_;
  Eigen::VectorXd action(act_dim_);
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    Env env(env_.inner(), wrapper);
    env.set_task(tasks[i]);
    Eigen::VectorXd obs = env.reset(rng);
    hidden_ = encoder_.initial_state(1);
    step_action_.setZero(act_dim_, 1);
    step_reward_.setZero(1, 1);
    bool exploring = exploring_episodes > 0;
    Index finished = 0;
    if (!exploring) acting_.sample_prior(encoder_.latent_dim(), rng);
    tally.begin_task();
    info.task = Index(i);
    while (!env.done()) {
      if (exploring) {
        step_obs_ = obs.head(obs_dim_).template cast<S>();
        encoder_.step(step_action_, step_reward_, step_obs_, hidden_);
        acting_.mean = encoder_.step_mean();
        acting_.variance = encoder_.step_variance();
        acting_.z = acting_.mean;
        policy_input(obs, acting_.mean, &acting_.variance, x_);
        action = exploration_.policy().mean_action(x_, Compute{}).col(0).template cast<double>();
      } else {
        policy_input(obs, acting_.z, nullptr, x_);
        action = exploitation_.policy().mean_action(x_, Compute{}).col(0).template cast<double>();
      }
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
      if (env.done()) break;
      const bool boundary = env.inner_done();
      if (boundary) ++finished;
      if (exploring) {
        step_action_ = action.template cast<S>();
        step_reward_(0, 0) = S(r.reward);
        if (boundary && finished == exploring_episodes) {
          // The belief after the whole exploration context (its last input: the final o', a, r).
          step_obs_ = next.head(obs_dim_).template cast<S>();
          encoder_.step(step_action_, step_reward_, step_obs_, hidden_);
          acting_.mean = encoder_.step_mean();
          acting_.variance = encoder_.step_variance();
          acting_.resample(rng);
          exploring = false;
        } else if (boundary) {
          step_action_.setZero();
          step_reward_.setZero();
        }
      }
      obs = env.acting_observation();
    }
    tally.end_task();
  }
  return tally.finish();
}

}  // namespace simbelief
