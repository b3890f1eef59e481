// SPDX-License-Identifier: MIT
/// @file
/// @brief PearlTrainer: the PEARL baseline (Rakelly et al., 2019; docs/baselines.md, "PEARL") on the
/// library's tasks, SAC and evaluation protocol: a permutation-invariant context encoder trained
/// through the critic loss plus a KL to the prior, its own two buffers and collection schedule, and
/// posterior sampling at meta-test.
#pragma once
#include <simbelief/belief/permutation_invariant_encoder.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/execution_context.hpp>
#include <simbelief/core/math.hpp>
#include <simbelief/core/training_progress.hpp>
#include <simbelief/detail/exact_sqrt.hpp>
#include <simbelief/env/bamdp_wrapper.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/optim/adam.hpp>
#include <simbelief/rl/sac.hpp>
#include <simbelief/rl/tanh_gaussian_policy.hpp>
#include <simbelief/rl/task_replay.hpp>
#include <simbelief/rl/twin_critic.hpp>
#include <simbelief/training/iteration_stats.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <vector>

namespace simbelief {

/// What one PEARL update reports on the encoder side.
struct PearlStats {
  double kl = 0;                 ///< sum over the batch's tasks and dims of KL(q(z | c) || N(0, I))
  double posterior_variance = 0; ///< mean posterior variance over the batch's tasks and dims
  double encoder_grad_norm = 0;  ///< of dL_Q/dtheta + kl_weight dKL/dtheta
  bool finite = true;
};
inline void accumulate_stats(PearlStats& sum, const PearlStats& x, double weight) {
  sum.kl += weight * x.kl, sum.posterior_variance += weight * x.posterior_variance;
  sum.encoder_grad_norm += weight * x.encoder_grad_norm;
  sum.finite = sum.finite && x.finite;
}
inline void keep_maxima(PearlStats& max, const PearlStats& x) {
  using detail::max_keeping_nan;
  max.kl = max_keeping_nan(max.kl, x.kl);
  max.posterior_variance = max_keeping_nan(max.posterior_variance, x.posterior_variance);
  max.encoder_grad_norm = max_keeping_nan(max.encoder_grad_norm, x.encoder_grad_norm);
  max.finite = max.finite && x.finite;
}
/// metrics.jsonl: the encoder's KL, posterior width and gradient norm.
template <class V>
void describe_metrics(V& v, const PearlStats& mean, const PearlStats& max) {
  v("encoder_kl", mean.kl), v("posterior_variance", mean.posterior_variance);
  v("encoder_grad_norm", mean.encoder_grad_norm), v("encoder_grad_norm_max", max.encoder_grad_norm);
}

/// KL(N(mean, variance) || N(0, I)) summed over all entries: 0.5 sum (var + mu^2 - 1 - ln var).
template <class S>
double kl_to_standard_normal(ConstMatrixRef<S> mean, ConstMatrixRef<S> variance) {
  double kl = 0;
  for (Index i = 0; i < mean.size(); ++i) {
    const double m = double(mean.data()[i]), v = double(variance.data()[i]);
    kl += 0.5 * (v + m * m - 1.0 - std::log(v));
  }
  return kl;
}

/// PEARL's training loop and meta-test, in its shared-SAC form: the library's SAC (twin critics,
/// target critics, fixed alpha) on x = [o, z], with alpha = 1 / reward_scale standing in for PEARL's
/// SAC-v1 reward scale, and the critic's gradient into the encoder scaled back to PEARL's units
/// (Config::reward_scale; docs/baselines.md, "PEARL"). One RL update:
/// 1. for each of `meta_batch` train tasks drawn with replacement, `context_batch` transitions drawn
///    uniformly, unordered, from its encoder buffer; q(z | c) = the product of their factors
///    (PermutationInvariantEncoder), z = mu + sigma eps, one z per task;
/// 2. the critic step on `batch_per_task` rows per task from its RL buffer with x = [o, z] and
///    x' = [o', z]; reward_scale^2 dL_Q/dz (the z rows of dL_Q/dx, summed over each task's rows) and
///    kl_weight * dKL/d(mu, var) (the KL summed over tasks and dims) train the encoder, one Adam step;
/// 3. the actor step on x with z held fixed (no gradient into the encoder).
/// Collection per iteration (oyster's rl_algorithm): for `tasks_per_iteration` random train tasks,
/// clear its encoder buffer, then `prior_episodes` episodes with z ~ N(0, I) resampled per episode
/// (to both buffers), `posterior_episodes` episodes whose z after each episode is sampled from the
/// posterior of a fresh context from the encoder buffer (both buffers), and
/// `extra_posterior_episodes` more the same way (RL buffer only). Iteration 0 first gives every train
/// task `initial_episodes` prior episodes. Episodes are inner episodes of H steps; the policy sees
/// the inner observation (without the BAMDP flag unless `observe_done_flag`).
/// Meta-test (evaluate): per task, N episodes; episode k < `prior_eval_episodes` acts on a fresh
/// prior sample, later episodes on one sample from the posterior of every transition of the
/// meta-episode so far (the posterior does not change inside an episode unless `online_posterior`);
/// the action is the policy's mean.
/// @tparam Tasks models TaskDistribution
/// @tparam EncoderNet models Module: the per-transition net of the encoder
/// @tparam Agent models MetaTrainerAgent, e.g. SAC
template <TaskDistribution Tasks, Module EncoderNet = MLP,
          MetaTrainerAgent Agent = SAC<TanhGaussianPolicy<MLP>, TwinCritic<MLP>>>
  requires std::same_as<typename EncoderNet::Scalar, typename Agent::Scalar>
class PearlTrainer {
 public:
  using S = typename Agent::Scalar;
  using Encoder = PermutationInvariantEncoder<EncoderNet>;
  using Env = BamdpWrapper<typename Tasks::Environment>;
  using Stats = BasicIterationStats<typename Agent::Stats, PearlStats, NoSequenceStats>;
  /// The belief while acting: the posterior (or prior) and the z the policy is conditioned on.
  using ActingState = SampledTaskBelief<S>;
  using Step = EvaluationStep<S, ActingState>;

  struct Config {
    typename Encoder::Config encoder{};   ///< q(z | c): [200, 200, 200] rlkit, K = 5
    typename Agent::Config agent{};       ///< SAC on [o, z] (input dims are derived)
    AdamConfig encoder_optimizer{.lr = 3e-4};
    BamdpWrapperConfig wrapper{};         ///< N of the meta-test
    Index iterations = 500;               ///< num_iterations (oyster's default)
    Index initial_episodes = 2;           ///< prior episodes per train task before iteration 0 (num_initial_steps)
    Index tasks_per_iteration = 10;       ///< num_tasks_sample
    Index prior_episodes = 2;             ///< num_steps_prior, in episodes
    Index posterior_episodes = 15;        ///< num_steps_posterior, in episodes
    Index extra_posterior_episodes = 0;   ///< num_extra_rl_steps_posterior, in episodes (RL buffer only)
    Index rl_updates_per_iteration = 1000;  ///< num_train_steps_per_itr
    Index meta_batch = 16;                ///< tasks per update, drawn with replacement every update
    Index batch_per_task = 256;           ///< RL rows per task per update (batch_size)
    Index context_batch = 1024;           ///< context transitions per task per update (embedding_batch_size)
    double kl_weight = 1.0;               ///< kl_lambda (the KL is summed over tasks and dims)
    /// PEARL's reward scale c (oyster: 100 on the sparse point robot, 5 on cheetah and walker). The
    /// library's SAC trains on r with alpha = 1/c (set by the presets), whose Q values are 1/c of
    /// PEARL's; the critic's gradient into the encoder, 2 (Q - y) dQ/dz, is then 1/c^2 of PEARL's.
    /// It is multiplied by c^2 before the KL's is added, so that L_Q and kl_weight KL keep PEARL's
    /// balance (without it the KL wins and the posterior collapses to the prior).
    double reward_scale = 100.0;
    bool context_next_obs = false;        ///< context c = [o, a, r, o'] (use_next_obs_in_context) instead of [o, a, r]
    bool observe_done_flag = false;       ///< the policy and the context see the BAMDP flag (PEARL: no)
    /// A goal-reaching step stops bootstrapping (SimBelief's rule); false: PEARL's, whose envs never end early.
    bool terminal_on_success = false;
    Index prior_eval_episodes = 1;        ///< num_exp_traj_eval: meta-test episodes on a prior sample
    /// Meta-test: after the prior episodes, re-infer the posterior and resample z after every step
    /// (PEARL's "online" evaluation) instead of once per episode.
    bool online_posterior = false;
    Index policy_buffer_capacity = 1000000;   ///< rows per task (grows on demand)
    Index encoder_buffer_capacity = 1000000;  ///< rows per task (grows on demand)
    Index threads = 1;                    ///< >= 2: large products cut over two cores (same results)
    ProductPrecision products = ProductPrecision::float32;
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("encoder", c.encoder);
      v("agent", c.agent);
      v("encoder_optimizer", c.encoder_optimizer);
      v("wrapper", c.wrapper);
      v("iterations", c.iterations);
      v("initial_episodes", c.initial_episodes);
      v("tasks_per_iteration", c.tasks_per_iteration);
      v("prior_episodes", c.prior_episodes);
      v("posterior_episodes", c.posterior_episodes);
      v("extra_posterior_episodes", c.extra_posterior_episodes);
      v("rl_updates_per_iteration", c.rl_updates_per_iteration);
      v("meta_batch", c.meta_batch);
      v("batch_per_task", c.batch_per_task);
      v("context_batch", c.context_batch);
      v("kl_weight", c.kl_weight);
      v("reward_scale", c.reward_scale);
      v("context_next_obs", c.context_next_obs);
      v("observe_done_flag", c.observe_done_flag);
      v("terminal_on_success", c.terminal_on_success);
      v("prior_eval_episodes", c.prior_eval_episodes);
      v("online_posterior", c.online_posterior);
      v("policy_buffer_capacity", c.policy_buffer_capacity);
      v("encoder_buffer_capacity", c.encoder_buffer_capacity);
      v("threads", c.threads);
      v("products", c.products);
    }
  };

  /// Builds the networks from `rng`; the training and evaluation streams are seeded from a copy.
  PearlTrainer(Tasks tasks, Config config, Rng& rng) : PearlTrainer(std::move(tasks), std::move(config), rng, 0) {
    seed_trainer_streams(rng, training_rng_, evaluation_rng_);
  }
  /// Everything from one seed, as MetaTrainer's seeded constructor (the run layer uses it).
  PearlTrainer(Tasks tasks, Config config, std::uint64_t seed)
      : PearlTrainer(std::move(tasks), std::move(config), Rng(seed + 1), 0) {
    seed_trainer_streams(seed, training_rng_, evaluation_rng_);
  }

 private:
  template <class InitRng>
  PearlTrainer(Tasks tasks, Config config, InitRng&& rng, int)
      : tasks_(std::move(tasks)), config_(validated(std::move(config))),
        context_(std::make_unique<ExecutionContext>(
            ExecutionConfig{.threads = config_.threads, .products = config_.products})),
        env_(tasks_.make_environment(), config_.wrapper),
        obs_dim_(env_.observation_dim() - (config_.observe_done_flag ? 0 : 1)),
        act_dim_(env_.action_dim()),
        encoder_(context_dim(), config_.encoder, rng),
        agent_({.obs = obs_dim_ + config_.encoder.latent_dim, .act = act_dim_}, config_.agent, rng),
        encoder_optim_(encoder_.parameters().size(), config_.encoder_optimizer),
        policy_buffers_(Index(tasks_.train_tasks().size()), obs_dim_, act_dim_, config_.policy_buffer_capacity),
        encoder_buffers_(Index(tasks_.train_tasks().size()), obs_dim_, act_dim_, config_.encoder_buffer_capacity) {}

 public:
  /// One iteration: collection (the initial pool first), then the RL updates. True once done.
  bool step() { return step(training_rng_); }
  bool step(Rng& rng);

  EvaluationResult evaluate(const std::vector<typename Tasks::Task>& tasks) { return evaluate(tasks, evaluation_rng_); }
  EvaluationResult evaluate(const std::vector<typename Tasks::Task>& tasks, Rng& rng) {
    return evaluate(tasks, rng, env_.episodes_per_task(), [](const Step&) {});
  }
  /// The meta-test over `episodes` episodes per task, observer(const Step&) after every step; `rng`
  /// draws the start states and the z samples.
  template <class Observer>
  EvaluationResult evaluate(const std::vector<typename Tasks::Task>& tasks, Rng& rng, Index episodes,
                            Observer&& observer);
  template <class Observer>
  EvaluationResult evaluate(const std::vector<typename Tasks::Task>& tasks, Index episodes, Observer&& observer) {
    return evaluate(tasks, evaluation_rng_, episodes, std::forward<Observer>(observer));
  }

  /// One RL update on `meta_batch` fresh tasks (exposed for tests and benchmarks).
  Stats rl_update_once(Rng& rng) {
    Stats stats;
    rl_update(rng, stats, context_->compute());
    return stats;
  }

  std::vector<typename Tasks::Task> task_list(const Tasks& set, const std::vector<Index>& ids) const {
    return tasks_by_id(set, ids);
  }

  /// The complete training state (networks, optimizer moments, both buffers of every task, counters
  /// and the trainer's streams); resume with the same task set.
  template <class Archive>
  void serialize(Archive& ar) {
    ar("iteration", iteration_);
    ar("env_steps", env_steps_);
    constexpr Index max_count = Index(1) << 53;
    if (iteration_ < 0 || env_steps_ < 0 || iteration_ > max_count || env_steps_ > max_count)
      throw SerializationError("PearlTrainer: iteration " + std::to_string(iteration_) + " or env_steps " +
                               std::to_string(env_steps_) + " is outside [0, 2^53]");
    ar("encoder", encoder_);
    ar("encoder_optimizer", encoder_optim_);
    ar("agent", agent_);
    ar("policy_buffers", policy_buffers_);
    ar("encoder_buffers", encoder_buffers_);
    ar("training_rng", training_rng_);
    ar("evaluation_rng", evaluation_rng_);
    if (iteration_ > 0)
      for (Index t = 0; t < policy_buffers_.num_tasks(); ++t)
        if (policy_buffers_.task(t).size() == 0)
          throw SerializationError("PearlTrainer: train task slot " + std::to_string(t) + " has no data at iteration " +
                                   std::to_string(iteration_));
  }

  TrainingProgress progress() const noexcept {
    const Index H = env_.inner().episode_length(), train = Index(tasks_.train_tasks().size());
    const Index per_task = config_.prior_episodes + config_.posterior_episodes + config_.extra_posterior_episodes;
    return {.iteration = iteration_,
            .iterations = config_.iterations,
            .env_steps = env_steps_,
            .total_env_steps =
                H * (train * config_.initial_episodes + config_.iterations * config_.tasks_per_iteration * per_task)};
  }
  Index iteration() const noexcept { return iteration_; }
  Index env_steps() const noexcept { return env_steps_; }
  const Stats& last_stats() const noexcept { return last_; }
  const Tasks& tasks() const noexcept { return tasks_; }
  const Config& config() const noexcept { return config_; }
  Encoder& encoder() noexcept { return encoder_; }
  Agent& agent() noexcept { return agent_; }
  const Agent& agent() const noexcept { return agent_; }
  Rng& training_rng() noexcept { return training_rng_; }
  Rng& evaluation_rng() noexcept { return evaluation_rng_; }
  /// The per-task buffers: RL rows, and the encoder's context (cleared when the task is collected).
  const TaskReplay<S>& policy_buffers() const noexcept { return policy_buffers_; }
  const TaskReplay<S>& encoder_buffers() const noexcept { return encoder_buffers_; }
  /// What the last RL update's encoder step read: the context (d_c x meta_batch * context_batch),
  /// the reparameterisation noise (K x meta_batch) and the critic's dL_Q/dz (K x meta_batch, before
  /// the reward_scale^2 factor). Valid until the next step() or update.
  struct LastUpdate {
    const Matrix<S>& context;
    const Matrix<S>& eps;
    const Matrix<S>& z_gradient;
  };
  LastUpdate last_update() const noexcept { return {contexts_, eps_, dz_}; }
  /// Width of one context transition: [o, a, r] or [o, a, r, o'].
  Index context_dim() const noexcept { return obs_dim_ + act_dim_ + 1 + (config_.context_next_obs ? obs_dim_ : 0); }
  /// Width of the policy's observation part (the inner observation, with the flag if configured).
  Index observation_dim() const noexcept { return obs_dim_; }

 private:
  static Config validated(Config c);
  enum class Z { prior, posterior };
  // Collects `episodes` inner episodes of train slot `slot` with z from the prior or (after each
  // episode) from the posterior of a fresh encoder-buffer context; the first uses the prior.
  void collect(Index slot, Index episodes, Z schedule, bool to_encoder_buffer, Rng& rng);
  void sample_prior_z(Rng& rng) { acting_.sample_prior(encoder_.latent_dim(), rng); }
  // The acting belief from the posterior of one task's context (d_c x N), and one z from it.
  void sample_posterior_z(ConstMatrixRef<S> context, Rng& rng);
  // The context transitions [o; a; r (; o')] of sampled buffer rows, into contexts_ (d_c x rows).
  void assemble_context(const Batch<S>& rows);
  void rl_update(Rng& rng, Stats& stats, const Compute& compute);
  // x = [o; z] of one observation (policy input).
  void policy_input(const Eigen::VectorXd& obs, const Matrix<S>& z, Matrix<S>& x) const {
    x.resize(obs_dim_ + z.rows(), 1);
    x.topRows(obs_dim_) = obs.head(obs_dim_).template cast<S>();
    x.bottomRows(z.rows()) = z;
  }

  Tasks tasks_;
  Config config_;
  std::unique_ptr<ExecutionContext> context_;
  Env env_;
  Index obs_dim_, act_dim_;
  Encoder encoder_;
  Agent agent_;
  BasicAdam<S> encoder_optim_;
  TaskReplay<S> policy_buffers_, encoder_buffers_;
  Index iteration_ = 0, env_steps_ = 0;
  Stats last_{};
  Rng training_rng_, evaluation_rng_;
  std::vector<Index> update_tasks_;
  Batch<S> rows_, context_rows_, agent_batch_;
  ActingState acting_{};
  Matrix<S> contexts_, eps_, z_, dz_, d_mean_, d_variance_, x_, episode_context_;
};

static_assert(MetaTrainerAgent<SAC<TanhGaussianPolicy<MLP>, TwinCritic<MLP>>>);

}  // namespace simbelief

#include <simbelief/training/pearl_trainer_members.hpp>
