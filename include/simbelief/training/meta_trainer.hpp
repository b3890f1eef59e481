// SPDX-License-Identifier: MIT
/// @file
/// @brief MetaTrainer: SimBelief's iteration schedule (spec §5.3–5.5) and update order (§3.7)
/// behind a user-driven step(), with evaluation over N-episode meta-episodes.
#pragma once
#include <simbelief/belief/bisim_belief_learner.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/detail/lanes.hpp>
#include <simbelief/env/bamdp_wrapper.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/rl/sac.hpp>
#include <simbelief/rl/tanh_gaussian_policy.hpp>
#include <simbelief/rl/task_replay.hpp>
#include <simbelief/rl/twin_critic.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <thread>
#include <vector>

namespace simbelief {

/// Evaluation of a set of tasks: one meta-episode per task, deterministic policy (spec §5.5).
struct EvaluationResult {
  double success = 0;                   ///< fraction of tasks whose goal held after any step
  double return_mean = 0;               ///< mean meta-episode return (sum over the N episodes)
  std::vector<double> episode_returns;  ///< mean return of episode k = 0..N-1 (the last one also holds any extra episodes of inner envs that end early)
  Index tasks = 0;
};

/// One step of an evaluation, as passed to an evaluate() observer: the observation the policy acted
/// on, its deterministic action, the step's result, and the beliefs the action was conditioned on
/// (b_r, b_l and their mixture as fed to the agent; each K x 1). At step 0 of the meta-episode these
/// are the priors.
template <class S>
struct EvaluationStep {
  Index task = 0;     ///< position of the task in the evaluated list
  Index episode = 0;  ///< inner episode 0..N-1
  Index step = 0;     ///< step within the inner episode, 0..H-1
  const Eigen::VectorXd* observation = nullptr;       ///< what the policy acted on
  const Eigen::VectorXd* next_observation = nullptr;  ///< the observation after the step
  const Eigen::VectorXd* action = nullptr;
  const StepResult* result = nullptr;
  const Matrix<S>* mu_r = nullptr;
  const Matrix<S>* logvar_r = nullptr;
  const Matrix<S>* mu_l = nullptr;
  const Matrix<S>* logvar_l = nullptr;
  Matrix<S> mu_mix, logvar_mix;  ///< the mixture block of the agent's input
};

/// What one iteration did.
struct IterationStats {
  Index iteration = 0;            ///< iterations completed
  Index env_steps = 0;            ///< environment steps so far
  double collection_seconds = 0;  ///< this iteration's data collection
  double rl_seconds = 0;          ///< this iteration's RL updates (critic, latent, actor)
  double vae_seconds = 0;         ///< this iteration's VAE updates (overlapped with RL when threads > 1)
  double wall_seconds = 0;        ///< this iteration's wall time
  SACStats sac{};                 ///< last RL update
  LatentStats latent{};           ///< last RL update
  ElboStats elbo{};               ///< last VAE update
  // The block of updates as a whole: means over this iteration's RL (VAE) updates, and the largest
  // gradient norms (before clipping) any of them saw. Non-finite updates make these non-finite too.
  SACStats sac_mean{};            ///< mean over the iteration's RL updates
  LatentStats latent_mean{};      ///< mean over the iteration's RL updates
  ElboStats elbo_mean{};          ///< mean over the iteration's VAE updates
  double critic_grad_norm_max = 0, policy_grad_norm_max = 0;           ///< max over RL updates
  double latent_grad_norm_max = 0, state_encoder_grad_norm_max = 0;    ///< max over RL updates
  Index rl_updates = 0, vae_updates = 0;  ///< updates this iteration made
  bool finite = true;             ///< every update of the iteration reported finite values
};

namespace detail {
/// Running sums behind IterationStats' block means (sum += x, then scale by 1/n).
inline void accumulate_stats(SACStats& sum, const SACStats& x, double w) {
  sum.q_loss += w * x.q_loss, sum.policy_loss += w * x.policy_loss, sum.alpha += w * x.alpha;
  sum.alpha_loss += w * x.alpha_loss, sum.q_mean += w * x.q_mean, sum.log_prob_mean += w * x.log_prob_mean;
  sum.critic_grad_norm += w * x.critic_grad_norm, sum.policy_grad_norm += w * x.policy_grad_norm;
  sum.finite = sum.finite && x.finite;
}
inline void accumulate_stats(LatentStats& sum, const LatentStats& x, double w) {
  sum.transition += w * x.transition, sum.reward += w * x.reward, sum.inverse += w * x.inverse;
  sum.dynamics += w * x.dynamics, sum.bisim += w * x.bisim, sum.kl += w * x.kl, sum.offset += w * x.offset;
  sum.latent_grad_norm += w * x.latent_grad_norm, sum.state_encoder_grad_norm += w * x.state_encoder_grad_norm;
  sum.finite = sum.finite && x.finite;
}
inline void accumulate_stats(ElboStats& sum, const ElboStats& x, double w) {
  sum.reconstruction += w * x.reconstruction, sum.kl += w * x.kl, sum.total += w * x.total;
  sum.finite = sum.finite && x.finite;
}
/// max that lets a NaN through (std::max would drop it when it is the second argument).
inline double max_keeping_nan(double a, double b) { return (b > a || std::isnan(b)) && !std::isnan(a) ? b : a; }
}  // namespace detail

/// The SimBelief training loop as a component: the user calls step(rng) until it returns true.
/// Reference quirks are reproduced by default, each with a named fix (spec §8): B4 (hidden reset
/// before encoding the last transition), B5 (warm-up actions drawn from the inner env's box and fed
/// as policy actions), B6 (lives in BamdpWrapperConfig), B8 (evaluation starts b_l at (0, 0)).
/// @tparam Tasks models TaskDistribution
/// @tparam Learner a BisimBeliefLearner
/// @tparam Agent a SAC over the learner's agent input
template <TaskDistribution Tasks, class Learner = BisimBeliefLearner<>,
          class Agent = SAC<TanhGaussianPolicy<MLP>, TwinCritic<MLP>>>
class MetaTrainer {
 public:
  using S = typename Learner::Scalar;
  using Env = BamdpWrapper<typename Tasks::Environment>;
  using State = typename Learner::State;

  struct Config {
    typename Learner::Config learner{};     ///< belief side
    typename Agent::Config agent{};         ///< SAC (input dims are derived)
    BamdpWrapperConfig wrapper{};           ///< N and the B6 fix
    Index iterations = 4000;                ///< num_iters (reference point 4000; paper 2000)
    Index initial_rollouts = 5;             ///< random meta-episodes per train task before iteration 0
    Index tasks_per_iteration = 5;          ///< num_tasks_sample
    Index rollouts_per_task = 5;            ///< num_rollouts_per_iter
    Index rl_updates_per_iteration = 1000;  ///< rl_updates_per_iter
    Index vae_updates_per_iteration = 25;   ///< vae_updates_per_iter
    Index meta_batch = 16;                  ///< tasks per update, drawn with replacement once per iteration
    Index batch_per_task = 256;             ///< transitions per task per RL update
    Index vae_sequences_per_task = 2;       ///< meta-episodes per task per VAE update
    Index policy_buffer_capacity = 1000000; ///< rows per task (grows on demand)
    Index vae_buffer_capacity = 50000;      ///< rows per task (FIFO of floor(C/T) meta-episodes)
    Index threads = 1;                      ///< 2: VAE updates beside the RL updates, the critic step beside the latent step, large products cut over both cores (same results)
    Index parallel_latent_min_rows = 2048;  ///< with 2 threads, the latent step runs beside the critic step from this batch size (bench_meta_trainer: it pays at 4096 rows, not at 1024)
    bool fix_reset_after_encode = false;    ///< B4 fix: zero h after, not before, the last transition
    bool fix_warmup_actions = false;        ///< B5 fix: warm-up actions uniform in [-1, 1]
    bool fix_eval_prior = false;            ///< B8 fix: evaluation starts b_l at psi_l(0)
    /// Late learning-rate decay of the actor and critics (not in the reference, which keeps them
    /// constant): from iteration sac_lr_decay_start * iterations on, their rates fall linearly to
    /// sac_lr_final_scale times the configured rate at the last iteration. 1 (the default) is off.
    double sac_lr_decay_start = 1.0;        ///< fraction of `iterations`, in [0, 1]
    double sac_lr_final_scale = 1.0;        ///< rate multiplier at the last iteration, in (0, 1]
    /// Precision of the RL updates' dense products (SAC and the latent losses): float32 is the
    /// reference code's arithmetic; bfloat16 rounds the products' operands to bfloat16 and sums in
    /// float (needs AVX512-BF16; weights, gradients and everything element-wise stay float). Not
    /// the VAE updates, acting or evaluation.
    ProductPrecision products = ProductPrecision::float32;
  };

  MetaTrainer(Tasks tasks, Config config, Rng& rng)
      : tasks_(std::move(tasks)), config_(validated(std::move(config))),
        env_(tasks_.make_environment(), config_.wrapper),
        learner_({.obs = env_.observation_dim(), .act = env_.action_dim()}, config_.learner, rng),
        agent_({.obs = learner_.agent_input_dim(), .act = env_.action_dim()}, config_.agent, rng),
        policy_buffers_(Index(tasks_.train_tasks().size()), learner_.layout().size(), env_.action_dim(),
                        config_.policy_buffer_capacity),
        vae_buffers_(Index(tasks_.train_tasks().size()), env_.observation_dim(), env_.action_dim(),
                     env_.episode_length(), config_.vae_buffer_capacity) {}

  /// One iteration (initial pool on the first call, collection, RL updates, VAE updates).
  /// Returns true once `iterations` iterations are done.
  bool step(Rng& rng) {
    if (iteration_ >= config_.iterations) return true;
    const auto t0 = std::chrono::steady_clock::now();
    IterationStats stats;
    const Index train_count = Index(tasks_.train_tasks().size());
    if (iteration_ == 0)
      for (Index t = 0; t < train_count; ++t)
        for (Index r = 0; r < config_.initial_rollouts; ++r) collect(t, true, rng);
    for (Index k = 0; k < config_.tasks_per_iteration; ++k) {
      const Index t = Index(uniform_index(rng, std::uint64_t(train_count)));
      for (Index r = 0; r < config_.rollouts_per_task; ++r) collect(t, false, rng);
    }
    const auto t1 = std::chrono::steady_clock::now();
    draw_update_tasks(rng);
    agent_.set_learning_rate_scale(sac_learning_rate_scale(iteration_));
    // The VAE stream is split off first so results do not depend on the thread count.
    Rng vae_rng(rng());
    double vae_seconds = 0;
    auto vae_work = [&] {
      const auto v0 = std::chrono::steady_clock::now();
      for (Index u = 0; u < config_.vae_updates_per_iteration; ++u) {
        vae_buffers_.sample(update_tasks_, config_.vae_sequences_per_task, vae_rng, sequences_);
        stats.elbo = learner_.vae_update(sequences_, vae_rng);
        vae_finite_ = vae_finite_ && stats.elbo.finite;
        detail::accumulate_stats(stats.elbo_mean, stats.elbo, 1.0 / double(config_.vae_updates_per_iteration));
      }
      stats.vae_updates = config_.vae_updates_per_iteration;
      vae_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - v0).count();
    };
    // RL updates only read stored beliefs and never touch the encoder, so the VAE updates may run
    // concurrently with them; the VAE then reads the same data as it would after them.
    std::thread vae_thread;
    if (config_.threads > 1) vae_thread = std::thread(vae_work);
    const auto r0 = std::chrono::steady_clock::now();
    for (Index u = 0; u < config_.rl_updates_per_iteration; ++u) {
      rl_update(rng, stats, u + 1 < config_.rl_updates_per_iteration);
      const double w = 1.0 / double(config_.rl_updates_per_iteration);
      detail::accumulate_stats(stats.sac_mean, stats.sac, w);
      detail::accumulate_stats(stats.latent_mean, stats.latent, w);
      stats.critic_grad_norm_max = detail::max_keeping_nan(stats.critic_grad_norm_max, stats.sac.critic_grad_norm);
      stats.policy_grad_norm_max = detail::max_keeping_nan(stats.policy_grad_norm_max, stats.sac.policy_grad_norm);
      stats.latent_grad_norm_max = detail::max_keeping_nan(stats.latent_grad_norm_max, stats.latent.latent_grad_norm);
      stats.state_encoder_grad_norm_max =
          detail::max_keeping_nan(stats.state_encoder_grad_norm_max, stats.latent.state_encoder_grad_norm);
    }
    stats.rl_updates = config_.rl_updates_per_iteration;
    stats.rl_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - r0).count();
    if (config_.threads > 1) vae_thread.join();
    else vae_work();
    stats.vae_seconds = vae_seconds;
    stats.finite = stats.finite && vae_finite_;
    vae_finite_ = true;
    ++iteration_;
    stats.iteration = iteration_;
    stats.env_steps = env_steps_;
    stats.collection_seconds = std::chrono::duration<double>(t1 - t0).count();
    stats.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    last_ = stats;
    return iteration_ >= config_.iterations;
  }

  /// Evaluates the deterministic policy on the given tasks, one meta-episode each, beliefs
  /// carried across the N episodes. Uses `rng` only for start states.
  EvaluationResult evaluate(const std::vector<typename Tasks::Task>& tasks, Rng& rng) {
    return evaluate(tasks, rng, env_.episodes_per_task(), [](const EvaluationStep<S>&) {});
  }

  /// As above with `episodes` inner episodes per meta-episode (instead of the configured N, e.g. 5
  /// for the paper's "first 5 rollouts" OOD protocol), calling observer(const EvaluationStep<S>&)
  /// after every step. Same random draws as evaluate(tasks, rng) when episodes equals N.
  template <class Observer>
  EvaluationResult evaluate(const std::vector<typename Tasks::Task>& tasks, Rng& rng, Index episodes, Observer&& observer) {
    detail::require(episodes >= 1, "MetaTrainer::evaluate", "episodes", "must be >= 1", episodes);
    BamdpWrapperConfig wrapper = env_.config();
    wrapper.episodes_per_task = episodes;
    EvaluationResult result;
    result.tasks = Index(tasks.size());
    result.episode_returns.assign(std::size_t(episodes), 0.0);
    EvaluationStep<S> info;
    info.mu_r = &mu_r_;
    info.logvar_r = &lv_r_;
    info.mu_l = &mu_l_;
    info.logvar_l = &lv_l_;
    const Index d_o = env_.observation_dim(), k = learner_.latent_dim();
    for (std::size_t i = 0; i < tasks.size(); ++i) {
      Env env(env_.inner(), wrapper);
      env.set_task(tasks[i]);
      double total = 0;
      bool success = false;
      info.task = Index(i);
      run_meta_episode(env, rng, Mode::evaluate, [&](Index episode, const StepResult& r, const Eigen::VectorXd& obs,
                                                     const Eigen::VectorXd& action) {
        // An inner env that ends early (e.g. the walker's fall) starts extra episodes within the
        // T = N * H steps; their returns go to the last slot.
        result.episode_returns[std::min(std::size_t(episode), result.episode_returns.size() - 1)] += r.reward;
        total += r.reward;
        success = success || r.success;
        info.episode = episode;
        info.step = env.step_in_episode() - 1;
        info.observation = &obs;
        info.next_observation = &env.observation();
        info.action = &action;
        info.result = &r;
        info.mu_mix = x_.middleRows(d_o, k);
        info.logvar_mix = x_.middleRows(d_o + k, k);
        observer(static_cast<const EvaluationStep<S>&>(info));
      });
      result.return_mean += total;
      result.success += success ? 1.0 : 0.0;
    }
    const double n = std::max<double>(1.0, double(tasks.size()));
    result.return_mean /= n;
    result.success /= n;
    for (double& v : result.episode_returns) v /= n;
    return result;
  }

  /// One RL update (critic, latent losses, actor) on a fresh batch from the current iteration's
  /// tasks; exposed for benchmarks and custom schedules. step() calls it rl_updates_per_iteration times.
  /// With `draw_next_batch`, the next update's batch is drawn beside this one's actor step, as step()
  /// does between its updates, and the next call uses it: the draws from rng are those of two plain
  /// calls, provided nothing else draws from rng or changes the buffers in between.
  IterationStats rl_update_once(Rng& rng, bool draw_next_batch = false) {
    if (update_tasks_.empty()) draw_update_tasks(rng);
    IterationStats stats;
    rl_update(rng, stats, draw_next_batch);
    return stats;
  }

  /// Collects one meta-episode of train task slot `train_slot` with the stochastic policy (or
  /// random warm-up actions) into the buffers.
  void collect_meta_episode(Index train_slot, bool warmup, Rng& rng) { collect(train_slot, warmup, rng); }

  /// The tasks of `ids` in a task set (e.g. `tasks().eval_tasks()`).
  std::vector<typename Tasks::Task> task_list(const Tasks& set, const std::vector<Index>& ids) const {
    std::vector<typename Tasks::Task> out;
    for (Index i : ids) out.push_back(set.task(i));
    return out;
  }

  /// The complete training state: networks and targets, optimizer moments and step counts, both
  /// kinds of buffers, counters and the current iteration's task draw. The task set itself is not
  /// stored: resume by constructing the trainer with the same task set (same seed), then reading.
  /// Random streams are the caller's (store them beside this; the archives handle Rng).
  template <class Archive>
  void serialize(Archive& ar) {
    ar("iteration", iteration_);
    ar("env_steps", env_steps_);
    ar("update_tasks", update_tasks_);
    const Index train_count = Index(tasks_.train_tasks().size());
    constexpr Index max_count = Index(1) << 53;  // far beyond any run; keeps counter arithmetic exact
    if (iteration_ < 0 || env_steps_ < 0 || iteration_ > max_count || env_steps_ > max_count)
      throw SerializationError("MetaTrainer: iteration " + std::to_string(iteration_) + " or env_steps " +
                               std::to_string(env_steps_) + " is outside [0, 2^53]");
    for (Index t : update_tasks_)
      if (t < 0 || t >= train_count)
        throw SerializationError("MetaTrainer: update task " + std::to_string(t) + " is not a train slot (0.." +
                                 std::to_string(train_count - 1) + ")");
    ar("learner", learner_);
    ar("agent", agent_);
    ar("policy_buffers", policy_buffers_);
    ar("vae_buffers", vae_buffers_);
    // After the first iteration every train task has data (the initial pool); updates sample them.
    if (iteration_ > 0)
      for (Index t = 0; t < train_count; ++t)
        if (policy_buffers_.task(t).size() == 0 || vae_buffers_.episodes(t) == 0)
          throw SerializationError("MetaTrainer: train task slot " + std::to_string(t) + " has no data at iteration " +
                                   std::to_string(iteration_));
  }

  /// The actor's and critics' learning-rate multiplier during 0-based iteration `it`: 1 before
  /// s = sac_lr_decay_start * iterations, then 1 - (1 - sac_lr_final_scale) * (it + 1 - s) / (iterations - s),
  /// which reaches sac_lr_final_scale in the last iteration (it = iterations - 1).
  double sac_learning_rate_scale(Index it) const noexcept {
    const double total = double(config_.iterations);
    const double start = config_.sac_lr_decay_start * total;
    if (config_.sac_lr_final_scale == 1.0 || double(it + 1) <= start || total <= start) return 1.0;
    const double progress = std::min(1.0, (double(it + 1) - start) / (total - start));
    return 1.0 - (1.0 - config_.sac_lr_final_scale) * progress;
  }

  Index iteration() const noexcept { return iteration_; }
  Index env_steps() const noexcept { return env_steps_; }
  const IterationStats& last_stats() const noexcept { return last_; }
  const Tasks& tasks() const noexcept { return tasks_; }
  const Config& config() const noexcept { return config_; }
  Learner& learner() noexcept { return learner_; }
  Agent& agent() noexcept { return agent_; }
  const Learner& learner() const noexcept { return learner_; }
  const Agent& agent() const noexcept { return agent_; }

 private:
  enum class Mode { warmup, explore, evaluate };

  static Config validated(Config c) {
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
    detail::require(c.products == ProductPrecision::float32 || detail::bf16_products_available, where, "products",
                    "bfloat16 needs a build whose target has AVX512-BF16 (e.g. -march=native on AMD Zen 4/5 or Intel "
                    "Sapphire Rapids), and this build has not", "bfloat16");
    detail::require(c.meta_batch >= 1, where, "meta_batch", "must be >= 1", c.meta_batch);
    detail::require(c.batch_per_task >= 1, where, "batch_per_task", "must be >= 1", c.batch_per_task);
    detail::require(c.vae_sequences_per_task >= 1, where, "vae_sequences_per_task", "must be >= 1",
                    c.vae_sequences_per_task);
    detail::require(c.policy_buffer_capacity >= 1, where, "policy_buffer_capacity", "must be >= 1",
                    c.policy_buffer_capacity);
    detail::require(c.threads >= 1 && c.threads <= 2, where, "threads", "must be 1 or 2", c.threads);
    detail::require(c.sac_lr_decay_start >= 0 && c.sac_lr_decay_start <= 1, where, "sac_lr_decay_start",
                    "must be in [0, 1]", c.sac_lr_decay_start);
    detail::require(c.sac_lr_final_scale > 0 && c.sac_lr_final_scale <= 1, where, "sac_lr_final_scale",
                    "must be in (0, 1]", c.sac_lr_final_scale);
    return c;
  }

  // Runs one meta-episode of `env` (task already set), calling on_step(episode, result, obs,
  // action) after every env step, before the beliefs see the transition; in explore/warm-up mode
  // stores the transitions of train task `task_slot`.
  template <class OnStep>
  void run_meta_episode(Env& env, Rng& rng, Mode mode, OnStep&& on_step, Index task_slot = -1) {
    const Index k = learner_.latent_dim(), d_o = env.observation_dim(), d_a = env.action_dim();
    const Index T = env.episode_length();
    const AugmentedLayout& layout = learner_.layout();
    Eigen::VectorXd obs = env.reset(rng);
    State h = learner_.encoder().initial_state(1);
    learner_.encoder().prior(1, mu_r_, lv_r_);
    if (mode == Mode::evaluate && !config_.fix_eval_prior) {  // B8: b_l starts at (0, 0)
      mu_l_.setZero(k, 1);
      lv_l_.setZero(k, 1);
    } else {
      learner_.latent_belief(h, mu_l_, lv_l_);
    }
    aug_.resize(layout.size(), 1);
    next_aug_.resize(layout.size(), 1);
    write_aug(obs, h, aug_);
    if (mode != Mode::evaluate) {
      episode_actions_.resize(d_a, T);
      episode_next_obs_.resize(d_o, T);
      episode_rewards_.resize(1, T);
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
        learner_.agent_input(obs_f_, mu_r_, lv_r_, mu_l_, lv_l_, h, x_);
        if (mode == Mode::evaluate) action = agent_.policy().mean_action(x_).col(0).template cast<double>();
        else action = agent_.policy().sample_detached(x_, rng).action.col(0).template cast<double>();
      }
      const StepResult r = env.step(action);
      on_step(env.episode_index(), r, obs, action);  // beliefs still those the action was chosen from
      const Eigen::VectorXd& next = env.observation();
      next_f_ = next.cast<S>();
      action_f_ = action.cast<S>();
      reward_f_.setConstant(1, 1, S(r.reward));
      const bool meta_done = r.done;
      if (meta_done && !config_.fix_reset_after_encode) h.setZero();  // B4: reset before encoding
      learner_.encoder().step(action_f_, next_f_, reward_f_, h);
      mu_r_ = learner_.encoder().step_mean();
      lv_r_ = learner_.encoder().step_logvar();
      learner_.latent_belief(h, mu_l_, lv_l_);
      if (mode != Mode::evaluate) {
        write_aug(next, h, next_aug_);
        policy_buffers_.task(task_slot).add(aug_, action, r.reward, next_aug_, r.success);
        episode_actions_.col(t) = action_f_;
        episode_next_obs_.col(t) = next_f_;
        episode_rewards_(0, t) = S(r.reward);
        aug_.swap(next_aug_);
        ++env_steps_;
      }
      obs = env.acting_observation();  // B6 handled by the wrapper's config
    }
    if (mode != Mode::evaluate) vae_buffers_.add(task_slot, episode_actions_, episode_next_obs_, episode_rewards_);
  }

  void draw_update_tasks(Rng& rng) {
    const Index train_count = Index(tasks_.train_tasks().size());
    update_tasks_.resize(std::size_t(config_.meta_batch));
    for (auto& t : update_tasks_) t = Index(uniform_index(rng, std::uint64_t(train_count)));
  }

  void collect(Index train_slot, bool warmup, Rng& rng) {
    Env env = env_;
    env.set_task(tasks_.task(tasks_.train_tasks()[std::size_t(train_slot)]));
    run_meta_episode(env, rng, warmup ? Mode::warmup : Mode::explore,
                     [](Index, const StepResult&, const Eigen::VectorXd&, const Eigen::VectorXd&) {}, train_slot);
  }

  void write_aug(const Eigen::VectorXd& obs, const State& h, Matrix<S>& out) const {
    const AugmentedLayout& l = learner_.layout();
    out.block(0, 0, l.obs, 1) = obs.cast<S>();
    out.block(l.mu_r(), 0, l.latent, 1) = mu_r_;
    out.block(l.lv_r(), 0, l.latent, 1) = lv_r_;
    out.block(l.mu_l(), 0, l.latent, 1) = mu_l_;
    out.block(l.lv_l(), 0, l.latent, 1) = lv_l_;
    out.block(l.h(), 0, l.hidden, 1) = h;
  }

  // The update's batch: sampled rows and the agent's inputs built from them (the current psi_l).
  void draw_batch(Rng& rng, Batch<S>& agent_batch) {
    policy_buffers_.sample(update_tasks_, config_.batch_per_task, rng, batch_);
    learner_.build_agent_inputs(batch_, agent_batch.obs, agent_batch.next_obs);
    agent_batch.action = batch_.action;
    agent_batch.reward = batch_.reward;
    agent_batch.terminal = batch_.terminal;
  }

  /// One RL update; with `draw_next`, also the next update's batch, beside the actor step's second
  /// part (see below), so that the next call starts from it.
  void rl_update(Rng& rng, IterationStats& stats, bool draw_next) {
    // With 2 threads every large product is cut in two halves that may run on the second core
    // (detail/lanes.hpp); the cut depends only on shapes, so the results do not depend on it.
    if (config_.threads > 1 && !lane_) lane_ = std::make_unique<detail::WorkerLane>();
    detail::LaneScope lane_scope(config_.threads > 1 ? lane_.get() : nullptr);
    detail::ProductPrecisionScope precision_scope(config_.products);  // the lane takes it with each job
    Batch<S>& agent_batch = agent_batches_[current_batch_];
    if (!batch_drawn_) draw_batch(rng, agent_batch);
    batch_drawn_ = false;
    SACStats sac;
    const bool offset = config_.learner.belief.offset != OffsetMode::none;
    // The critic step (SAC parameters) and the latent step (psi_l, g, T_l, R_l, I_l) read the same
    // inputs and write disjoint state, so with 2 threads the critic step (followed by the
    // bisimulation targets) runs on the lane beside L_dyn (BisimBeliefLearner::latent_update). The
    // latent step has its own random stream either way, so the results do not depend on it.
    Rng latent_rng(rng());
    auto critic_work = [&] { agent_.update_critic(agent_batch, rng, sac, false); };
    if (offset) {  // the offset step needs the critic step's dL/dx first
      agent_.update_critic(agent_batch, rng, sac, true);
      learner_.offset_critic_step(agent_.critic_obs_gradient());
      stats.latent = learner_.latent_update(batch_, config_.meta_batch, config_.batch_per_task, latent_rng);
    } else if (config_.threads > 1 && batch_.size() >= config_.parallel_latent_min_rows) {
      stats.latent = learner_.latent_update(batch_, config_.meta_batch, config_.batch_per_task, latent_rng, critic_work);
    } else {
      critic_work();
      stats.latent = learner_.latent_update(batch_, config_.meta_batch, config_.batch_per_task, latent_rng);
    }
    learner_.rebuild_actor_input(batch_, agent_batch.obs);
    bool actor_done = false;
    if constexpr (requires { agent_.begin_actor_update(agent_batch.obs, rng); }) {
      if (draw_next) {
        // After the actor step's draws nothing of this update uses rng, batch_ or the learner's
        // input buffers, and psi_l has had its step: the next update's batch (the next draws from
        // rng, as in sequence) is built beside the rest of the actor step, into the other buffer.
        // Without a lane it simply runs first; either way the bits are those of one update after
        // the other.
        agent_.begin_actor_update(agent_batch.obs, rng);
        Batch<S>& next = agent_batches_[1 - current_batch_];
        auto next_batch = [&] { draw_batch(rng, next); };
        detail::run_beside(next_batch, [&] { agent_.finish_actor_update(agent_batch.obs, sac); });
        current_batch_ = 1 - current_batch_;
        batch_drawn_ = true;
        actor_done = true;
      }
    }
    if (!actor_done) agent_.update_actor(agent_batch.obs, rng, sac);
    stats.sac = sac;
    stats.finite = stats.finite && sac.finite && stats.latent.finite;
  }

  Tasks tasks_;
  Config config_;
  std::unique_ptr<detail::WorkerLane> lane_;  // the second core's lane (threads = 2), made on first use
  Env env_;
  Learner learner_;
  Agent agent_;
  TaskReplay<S> policy_buffers_;
  MetaEpisodeBuffer<S> vae_buffers_;
  Index iteration_ = 0, env_steps_ = 0;
  IterationStats last_{};
  bool vae_finite_ = true;
  std::vector<Index> update_tasks_;
  Batch<S> batch_;
  Batch<S> agent_batches_[2];  // the current update's agent inputs and the next one's (drawn beside the actor step)
  int current_batch_ = 0;
  bool batch_drawn_ = false;  // agent_batches_[current_batch_] already holds this update's batch
  SequenceBatch<S> sequences_;
  Matrix<S> mu_r_, lv_r_, mu_l_, lv_l_, aug_, next_aug_, x_, obs_f_, next_f_, action_f_, reward_f_;
  Matrix<S> episode_actions_, episode_next_obs_, episode_rewards_;
};

}  // namespace simbelief
