// SPDX-License-Identifier: MIT
/// @file
/// @brief MetacureTrainer: the MetaCURE baseline (Zhang et al., 2021; docs/baselines.md, "MetaCURE")
/// on the library's tasks, SAC and evaluation protocol: separate exploration and exploitation
/// agents sharing a causal task encoder, the exploration agent rewarded by an information gain for
/// task identification measured with a belief-conditioned and a task-aware predictor.
#pragma once
#include <simbelief/belief/recurrent_belief_encoder.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/execution_context.hpp>
#include <simbelief/core/math.hpp>
#include <simbelief/core/training_progress.hpp>
#include <simbelief/detail/exact_sqrt.hpp>
#include <simbelief/env/bamdp_wrapper.hpp>
#include <simbelief/exploration/information_gain_reward.hpp>
#include <simbelief/exploration/task_aware_predictor.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/optim/adam.hpp>
#include <simbelief/optim/block_adam.hpp>
#include <simbelief/rl/sac.hpp>
#include <simbelief/rl/sequence_replay.hpp>
#include <simbelief/rl/tanh_gaussian_policy.hpp>
#include <simbelief/rl/task_replay.hpp>
#include <simbelief/rl/twin_critic.hpp>
#include <simbelief/training/iteration_stats.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

namespace simbelief {

/// What one MetaCURE update reports beside the exploitation agent's SACStats.
struct MetacureStats {
  double kl = 0;                   ///< the belief's KL term (MetacureKl), mean over the batch's rows
  double posterior_variance = 0;   ///< mean belief variance over the batch's rows and dims
  double encoder_grad_norm = 0;    ///< of the exploitation critic's and the KL's gradients
  double reward_prediction = 0;    ///< scaled MSE of the belief-conditioned reward predictor (before its step)
  double task_reward_prediction = 0;  ///< scaled MSE of the task-aware reward predictor (before its step)
  double intrinsic_reward = 0;     ///< mean r_int on the batch (after the predictors' steps)
  double exploration_q_loss = 0;   ///< the exploration agent's critic loss
  double exploration_q_mean = 0;   ///< the exploration agent's mean Q1
  bool finite = true;
};
inline void accumulate_stats(MetacureStats& sum, const MetacureStats& x, double weight) {
  sum.kl += weight * x.kl, sum.posterior_variance += weight * x.posterior_variance;
  sum.encoder_grad_norm += weight * x.encoder_grad_norm, sum.reward_prediction += weight * x.reward_prediction;
  sum.task_reward_prediction += weight * x.task_reward_prediction;
  sum.intrinsic_reward += weight * x.intrinsic_reward, sum.exploration_q_loss += weight * x.exploration_q_loss;
  sum.exploration_q_mean += weight * x.exploration_q_mean;
  sum.finite = sum.finite && x.finite;
}
inline void keep_maxima(MetacureStats& max, const MetacureStats& x) {
  using detail::max_keeping_nan;
  max.kl = max_keeping_nan(max.kl, x.kl);
  max.posterior_variance = max_keeping_nan(max.posterior_variance, x.posterior_variance);
  max.encoder_grad_norm = max_keeping_nan(max.encoder_grad_norm, x.encoder_grad_norm);
  max.reward_prediction = max_keeping_nan(max.reward_prediction, x.reward_prediction);
  max.task_reward_prediction = max_keeping_nan(max.task_reward_prediction, x.task_reward_prediction);
  max.intrinsic_reward = max_keeping_nan(max.intrinsic_reward, x.intrinsic_reward);
  max.exploration_q_loss = max_keeping_nan(max.exploration_q_loss, x.exploration_q_loss);
  max.exploration_q_mean = max_keeping_nan(max.exploration_q_mean, x.exploration_q_mean);
  max.finite = max.finite && x.finite;
}
/// metrics.jsonl: the encoder's KL and width, the predictors' losses, the intrinsic reward and the
/// exploration critic.
template <class V>
void describe_metrics(V& v, const MetacureStats& mean, const MetacureStats& max) {
  v("encoder_kl", mean.kl), v("posterior_variance", mean.posterior_variance);
  v("encoder_grad_norm", mean.encoder_grad_norm), v("encoder_grad_norm_max", max.encoder_grad_norm);
  v("reward_prediction", mean.reward_prediction), v("task_reward_prediction", mean.task_reward_prediction);
  v("intrinsic_reward", mean.intrinsic_reward), v("intrinsic_reward_max", max.intrinsic_reward);
  v("exploration_q_loss", mean.exploration_q_loss), v("exploration_q_mean", mean.exploration_q_mean);
}

/// Which belief follows a transition in the exploration critic's bootstrap target.
enum class MetacurePostBelief {
  shifted,    ///< the code's: the encoder rerun on x_1..x_L (the window shifted by one, x_0 dropped)
  continued,  ///< the belief after x_{n+1} of the same pass over x_0..x_L
};
constexpr std::array<EnumName<MetacurePostBelief>, 2> enum_names(MetacurePostBelief) {
  return {{
      EnumName<MetacurePostBelief>{MetacurePostBelief::shifted, "shifted"},
      EnumName<MetacurePostBelief>{MetacurePostBelief::continued, "continued"},
  }};
}

/// MetaCURE's training loop and meta-test in the shared-SAC form (as PearlTrainer): two of the
/// library's SACs with alpha = 1 / reward_scale for the code's SAC-v1 reward scale, the
/// exploitation critic's gradient into the encoder scaled back to the code's units (times
/// reward_scale^2, Config::reward_scale).
///
/// Sequences: an exploration meta-episode of E inner episodes (L = E H steps) is read by the
/// encoder as inputs x_0..x_L, x_k = (o_k, a_{k-1}, r_{k-1}) with (a, r) = 0 at the start of every
/// inner episode and x_L = (o'_{L-1}, a_{L-1}, r_{L-1}); the belief b_k = (mu_k, var_k) after x_k.
/// One RL update, for `meta_batch` train tasks drawn with replacement:
/// 1. per task one exploration meta-episode from its encoder buffer; pre-beliefs b_0..b_{L-1}
///    (with gradient), and L RL rows from its RL buffer paired row n <-> b_n (the code's pairing of
///    unrelated rows; a `batch_per_task` other than L is a ConfigError);
/// 2. exploitation critic on [o, z_n], [o', z_n], z_n ~ b_n: its dL/dz and kl_weight times the KL
///    term (MetacureKl) train the encoder (one Adam step); exploitation actor on [o, z_n] held fixed;
/// 3. the belief-conditioned reward predictor R(mu, var, o, a) (and, with `consider_dynamics`, the
///    transition predictor) and the task-aware predictors fitted on detached beliefs, one Adam step
///    each; then r_int = information_gain_reward() from the stepped predictors;
/// 4. exploration agent on [o, mu_n, var_n] -> [o', b'_n] (MetacurePostBelief) with reward
///    r + intrinsic_weight r_int; no gradient into the encoder.
/// Collection (the code's ExpAlgorithmFin2): before iteration 0 every train task gets
/// `initial_exploration_rollouts` exploration meta-episodes and `initial_episodes` exploitation
/// episodes on the prior; each iteration, for `tasks_per_iteration` random train tasks,
/// `exploration_rollouts` exploration meta-episodes (to both buffers; the exploration policy's
/// belief re-inferred every `resample_every` steps), then exploitation episodes to the RL buffer only:
/// `prior_episodes` on z ~ N(0, I), `posterior_episodes + extra_posterior_episodes` on z from the
/// belief after a stored exploration meta-episode. The policies see the inner observation (without
/// the BAMDP flag unless `observe_done_flag`).
/// Meta-test (evaluate): per task, min(E, N - 1) exploration episodes on the exploration policy's
/// mean with the belief after every input, then the remaining episodes on the exploitation policy's
/// mean with one z from the belief after the whole exploration context (the prior if there was none).
/// @tparam Tasks models TaskDistribution
/// @tparam Agent models MetaTrainerAgent, e.g. SAC (both agents)
/// @tparam Encoder models CausalBeliefEncoder: RecurrentBeliefEncoder (default) or SnailBeliefEncoder
template <TaskDistribution Tasks, MetaTrainerAgent Agent = SAC<TanhGaussianPolicy<MLP>, TwinCritic<MLP>>,
          CausalBeliefEncoder Encoder = RecurrentBeliefEncoder<GRU>>
  requires std::same_as<typename Encoder::Scalar, typename Agent::Scalar>
class MetacureTrainer {
 public:
  using S = typename Agent::Scalar;
  using Predictor = BasicTaskAwarePredictor<S>;
  using Env = BamdpWrapper<typename Tasks::Environment>;
  using Stats = BasicIterationStats<typename Agent::Stats, MetacureStats, NoSequenceStats>;
  /// The belief while acting: the encoder's belief and the z the exploitation policy acts on (while
  /// exploring, z is the belief's mean).
  using ActingState = SampledTaskBelief<S>;
  using Step = EvaluationStep<S, ActingState>;

  struct Config {
    typename Encoder::Config encoder{};       ///< the causal encoder
    typename Agent::Config exploitation{};    ///< SAC on [o, z]
    typename Agent::Config exploration{};     ///< SAC on [o, mu, var]
    /// The belief-conditioned predictors on [mu, var, o, a] (MetaCURE: [300, 300, 300]).
    typename BasicMLP<S>::Config predictor{.hidden = {300, 300, 300}, .init = InitScheme::rlkit};
    typename Predictor::Config task_predictor{};  ///< the task-aware baselines
    AdamConfig encoder_optimizer{.lr = 3e-4};     ///< context_lr
    AdamConfig predictor_optimizer{.lr = 3e-4};   ///< context_lr
    BamdpWrapperConfig wrapper{};             ///< N of the meta-test
    Index exploration_episodes = 1;           ///< E (meta_episode_len): inner episodes per exploration meta-episode
    Index iterations = 500;
    Index initial_exploration_rollouts = 2;   ///< num_trajs_init, per train task
    Index initial_episodes = 0;               ///< exploitation prior episodes per train task (num_initial_steps)
    Index tasks_per_iteration = 10;           ///< num_tasks_sample
    Index exploration_rollouts = 4;           ///< num_trajs x 2 (the code collects "prior" and "posterior" alike)
    Index prior_episodes = 2;                 ///< num_steps_prior, in episodes (RL buffer)
    Index posterior_episodes = 2;             ///< num_steps_posterior, in episodes (RL buffer)
    Index extra_posterior_episodes = 2;       ///< num_extra_rl_steps_posterior, in episodes (RL buffer)
    Index rl_updates_per_iteration = 1000;    ///< num_train_steps_per_itr
    Index meta_batch = 16;
    /// B, RL rows per task per update: 0 takes L = E H; any other value must equal L (the code's
    /// row pairing of RL row n with the belief after encoder input n).
    Index batch_per_task = 0;
    double kl_weight = 1e-3;                  ///< kl_lambda
    MetacureKl kl = MetacureKl::code;
    MetacurePostBelief post_belief = MetacurePostBelief::shifted;
    double intrinsic_weight = 0.2;            ///< intrinsic_reward_weight
    double reward_prediction_scale = 10;      ///< prediction_reward_scale (point robot 10, else 1)
    double transition_prediction_scale = 1;   ///< prediction_transition_scale
    bool consider_dynamics = false;           ///< the transition predictors and their part of r_int (walker)
    Index resample_every = 1;                 ///< rsample_rate: the exploration belief's refresh while collecting
    /// The code's SAC-v1 reward scale c; alpha = 1/c (the presets) and the encoder's critic gradient
    /// times c^2, as in PearlTrainer.
    double reward_scale = 100.0;
    bool observe_done_flag = false;           ///< the policies and the encoder see the BAMDP flag (MetaCURE: no)
    bool terminal_on_success = false;         ///< a goal-reaching step stops bootstrapping (MetaCURE: no)
    Index policy_buffer_capacity = 1000000;   ///< RL rows per task (grows on demand)
    Index encoder_buffer_capacity = 1000000;  ///< exploration steps per task (FIFO; the code never flushes)
    Index threads = 1;
    ProductPrecision products = ProductPrecision::float32;
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("encoder", c.encoder);
      v("exploitation", c.exploitation);
      v("exploration", c.exploration);
      v("predictor", c.predictor);
      v("task_predictor", c.task_predictor);
      v("encoder_optimizer", c.encoder_optimizer);
      v("predictor_optimizer", c.predictor_optimizer);
      v("wrapper", c.wrapper);
      v("exploration_episodes", c.exploration_episodes);
      v("iterations", c.iterations);
      v("initial_exploration_rollouts", c.initial_exploration_rollouts);
      v("initial_episodes", c.initial_episodes);
      v("tasks_per_iteration", c.tasks_per_iteration);
      v("exploration_rollouts", c.exploration_rollouts);
      v("prior_episodes", c.prior_episodes);
      v("posterior_episodes", c.posterior_episodes);
      v("extra_posterior_episodes", c.extra_posterior_episodes);
      v("rl_updates_per_iteration", c.rl_updates_per_iteration);
      v("meta_batch", c.meta_batch);
      v("batch_per_task", c.batch_per_task);
      v("kl_weight", c.kl_weight);
      v("kl", c.kl);
      v("post_belief", c.post_belief);
      v("intrinsic_weight", c.intrinsic_weight);
      v("reward_prediction_scale", c.reward_prediction_scale);
      v("transition_prediction_scale", c.transition_prediction_scale);
      v("consider_dynamics", c.consider_dynamics);
      v("resample_every", c.resample_every);
      v("reward_scale", c.reward_scale);
      v("observe_done_flag", c.observe_done_flag);
      v("terminal_on_success", c.terminal_on_success);
      v("policy_buffer_capacity", c.policy_buffer_capacity);
      v("encoder_buffer_capacity", c.encoder_buffer_capacity);
      v("threads", c.threads);
      v("products", c.products);
    }
  };

  /// Builds the networks from `rng`; the training and evaluation streams are seeded from a copy.
  MetacureTrainer(Tasks tasks, Config config, Rng& rng)
      : MetacureTrainer(std::move(tasks), std::move(config), rng, 0) {
    seed_trainer_streams(rng, training_rng_, evaluation_rng_);
  }
  /// Everything from one seed, as MetaTrainer's seeded constructor (the run layer uses it).
  MetacureTrainer(Tasks tasks, Config config, std::uint64_t seed)
      : MetacureTrainer(std::move(tasks), std::move(config), Rng(seed + 1), 0) {
    seed_trainer_streams(seed, training_rng_, evaluation_rng_);
  }

 private:
  template <class InitRng>
  MetacureTrainer(Tasks tasks, Config config, InitRng&& rng, int)
      : tasks_(std::move(tasks)), config_(validated(std::move(config))),
        context_(std::make_unique<ExecutionContext>(
            ExecutionConfig{.threads = config_.threads, .products = config_.products})),
        env_(tasks_.make_environment(), config_.wrapper),
        obs_dim_(env_.observation_dim() - (config_.observe_done_flag ? 0 : 1)),
        act_dim_(env_.action_dim()),
        sequence_length_(checked_sequence_length(config_, env_.inner().episode_length())),
        encoder_({.obs = obs_dim_, .act = act_dim_}, config_.encoder, rng),
        exploitation_({.obs = obs_dim_ + config_.encoder.latent_dim, .act = act_dim_}, config_.exploitation, rng),
        exploration_({.obs = obs_dim_ + 2 * config_.encoder.latent_dim, .act = act_dim_}, config_.exploration, rng),
        reward_predictor_(predictor_input_dim(), 1, config_.predictor, rng),
        transition_predictor_(predictor_input_dim(), obs_dim_, config_.predictor, rng),
        task_reward_predictor_(Index(tasks_.train_tasks().size()), obs_dim_ + act_dim_, 1, config_.task_predictor, rng),
        task_transition_predictor_(Index(tasks_.train_tasks().size()), obs_dim_ + act_dim_, obs_dim_,
                                   config_.task_predictor, rng),
        encoder_optim_(encoder_, config_.encoder_optimizer),
        reward_predictor_optim_(reward_predictor_.parameters().size(), config_.predictor_optimizer),
        transition_predictor_optim_(transition_predictor_.parameters().size(), config_.predictor_optimizer),
        policy_buffers_(Index(tasks_.train_tasks().size()), obs_dim_, act_dim_, config_.policy_buffer_capacity) {
    for (std::size_t t = 0; t < tasks_.train_tasks().size(); ++t)
      encoder_buffers_.emplace_back(obs_dim_, act_dim_, config_.encoder_buffer_capacity);
  }

 public:
  /// One iteration: collection (the initial pools first), then the RL updates. True once done.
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

  /// The complete training state (encoder, both agents, every predictor with its optimizer, both
  /// buffers of every task, counters and the trainer's streams); resume with the same task set.
  template <class Archive>
  void serialize(Archive& ar) {
    ar("iteration", iteration_);
    ar("env_steps", env_steps_);
    constexpr Index max_count = Index(1) << 53;
    if (iteration_ < 0 || env_steps_ < 0 || iteration_ > max_count || env_steps_ > max_count)
      throw SerializationError("MetacureTrainer: iteration " + std::to_string(iteration_) + " or env_steps " +
                               std::to_string(env_steps_) + " is outside [0, 2^53]");
    ar("encoder", encoder_);
    ar("encoder_optimizer", encoder_optim_);
    ar("exploitation", exploitation_);
    ar("exploration", exploration_);
    ar("reward_predictor", reward_predictor_.parameters());
    ar("reward_predictor_optimizer", reward_predictor_optim_);
    ar("task_reward_predictor", task_reward_predictor_);
    if (config_.consider_dynamics) {
      ar("transition_predictor", transition_predictor_.parameters());
      ar("transition_predictor_optimizer", transition_predictor_optim_);
      ar("task_transition_predictor", task_transition_predictor_);
    }
    ar("policy_buffers", policy_buffers_);
    for (std::size_t t = 0; t < encoder_buffers_.size(); ++t)
      ar(("encoder_buffer" + std::to_string(t)).c_str(), encoder_buffers_[t]);
    ar("training_rng", training_rng_);
    ar("evaluation_rng", evaluation_rng_);
    if (iteration_ > 0)
      for (std::size_t t = 0; t < encoder_buffers_.size(); ++t)
        if (encoder_buffers_[t].size() == 0 || policy_buffers_.task(Index(t)).size() == 0)
          throw SerializationError("MetacureTrainer: train task slot " + std::to_string(t) +
                                   " has no data at iteration " + std::to_string(iteration_));
    for (const auto& b : encoder_buffers_)
      if (b.size() > 0 && b.max_length() != sequence_length_)
        throw SerializationError("MetacureTrainer: a stored exploration meta-episode has " +
                                 std::to_string(b.max_length()) + " steps, not E H = " +
                                 std::to_string(sequence_length_));
  }

  TrainingProgress progress() const noexcept {
    const Index H = env_.inner().episode_length(), train = Index(tasks_.train_tasks().size());
    const Index L = sequence_length_;
    const Index per_task = L * config_.exploration_rollouts +
                           H * (config_.prior_episodes + config_.posterior_episodes + config_.extra_posterior_episodes);
    return {.iteration = iteration_,
            .iterations = config_.iterations,
            .env_steps = env_steps_,
            .total_env_steps = train * (L * config_.initial_exploration_rollouts + H * config_.initial_episodes) +
                               config_.iterations * config_.tasks_per_iteration * per_task};
  }
  Index iteration() const noexcept { return iteration_; }
  Index env_steps() const noexcept { return env_steps_; }
  const Stats& last_stats() const noexcept { return last_; }
  const Tasks& tasks() const noexcept { return tasks_; }
  const Config& config() const noexcept { return config_; }
  Encoder& encoder() noexcept { return encoder_; }
  /// The exploitation agent (the one the meta-test scores after exploring); agent() for the run layer.
  Agent& agent() noexcept { return exploitation_; }
  const Agent& agent() const noexcept { return exploitation_; }
  Agent& exploration_agent() noexcept { return exploration_; }
  BasicMLP<S>& reward_predictor() noexcept { return reward_predictor_; }
  BasicMLP<S>& transition_predictor() noexcept { return transition_predictor_; }
  Predictor& task_reward_predictor() noexcept { return task_reward_predictor_; }
  Predictor& task_transition_predictor() noexcept { return task_transition_predictor_; }
  Rng& training_rng() noexcept { return training_rng_; }
  Rng& evaluation_rng() noexcept { return evaluation_rng_; }
  const TaskReplay<S>& policy_buffers() const noexcept { return policy_buffers_; }
  /// Train slot t's exploration meta-episodes (the sequence's terminal row holds the boundary flag:
  /// 1 after step k when input k + 1 starts an inner episode).
  const BasicSequenceReplay<S>& encoder_buffer(Index t) const { return encoder_buffers_[std::size_t(t)]; }
  /// L = E H, the encoder sequence and the RL rows per task of an update.
  Index sequence_length() const noexcept { return sequence_length_; }
  Index observation_dim() const noexcept { return obs_dim_; }
  /// What the last update read: the encoder inputs (time-major over meta_batch sequences of L + 1
  /// inputs), the reparameterisation noise (K x L*M, time-major), the intrinsic reward (1 x M*B,
  /// task-major) and the exploration agent's reward r + w r_int. Valid until the next update.
  struct LastUpdate {
    const Matrix<S>& prev_action;
    const Matrix<S>& prev_reward;
    const Matrix<S>& obs;
    const Matrix<S>& eps;
    const Matrix<S>& intrinsic_reward;
    const Matrix<S>& exploration_reward;
    const std::vector<Index>& tasks;
  };
  LastUpdate last_update() const noexcept {
    return {enc_prev_action_, enc_prev_reward_, enc_obs_, eps_, intrinsic_, exploration_batch_.reward, update_tasks_};
  }

 private:
  static Config validated(Config c);
  static Index checked_sequence_length(const Config& c, Index H) {
    const Index L = c.exploration_episodes * H;
    if (c.batch_per_task != 0 && c.batch_per_task != L)
      throw ConfigError("MetacureTrainer::Config: batch_per_task must equal the exploration meta-episode's length "
                        "E H = " + std::to_string(L) + " (MetaCURE pairs RL row n with the belief after encoder "
                        "input n), got " + std::to_string(c.batch_per_task));
    return L;
  }
  Index predictor_input_dim() const noexcept { return 2 * config_.encoder.latent_dim + obs_dim_ + act_dim_; }
  // One exploration meta-episode of train slot `slot` (training: sampled actions) into both buffers.
  void collect_exploration(Index slot, Rng& rng);
  // `episodes` exploitation episodes into the RL buffer, z from the prior or from a stored
  // exploration meta-episode's final belief (drawn afresh per episode).
  void collect_exploitation(Index slot, Index episodes, bool posterior, Rng& rng);
  // The belief after the whole stored sequence (the MaskedSequenceBatch of one), into acting_.
  void belief_after_sequence(const MaskedSequenceBatch<S>& seq);
  // The (a, r) part of encoder input k of a stored sequence: step k - 1's, or 0 where input k
  // starts an inner episode (k = 0, or the boundary flag after step k - 1).
  template <class ActionColumn>
  static void previous_step(const MaskedSequenceBatch<S>& seq, Index k, ActionColumn&& action, S& reward) {
    const bool starts_episode = k == 0 || seq.terminal(0, k - 1) != S(0);
    if (starts_episode) {
      action.setZero();
      reward = S(0);
    } else {
      action = seq.action.col(k - 1);
      reward = seq.reward(0, k - 1);
    }
  }
  // f(row, step) for every RL row m B + n of an update and the encoder step n M + m it is paired
  // with (task m's belief n; B = L rows per task, M tasks).
  template <class F>
  void for_each_pair(F&& f) const {
    const Index M = config_.meta_batch, B = sequence_length_;
    for (Index m = 0; m < M; ++m)
      for (Index n = 0; n < B; ++n) f(m * B + n, n * M + m);
  }
  void rl_update(Rng& rng, Stats& stats, const Compute& compute);
  // x = [o; b] of one observation (policy input).
  void policy_input(const Eigen::VectorXd& obs, const Matrix<S>& b1, const Matrix<S>* b2, Matrix<S>& x) const {
    const Index k1 = b1.rows(), k2 = b2 ? b2->rows() : 0;
    x.resize(obs_dim_ + k1 + k2, 1);
    x.topRows(obs_dim_) = obs.head(obs_dim_).template cast<S>();
    x.middleRows(obs_dim_, k1) = b1;
    if (b2) x.bottomRows(k2) = *b2;
  }

  Tasks tasks_;
  Config config_;
  std::unique_ptr<ExecutionContext> context_;
  Env env_;
  Index obs_dim_, act_dim_, sequence_length_;
  Encoder encoder_;
  Agent exploitation_, exploration_;
  BasicMLP<S> reward_predictor_, transition_predictor_;
  Predictor task_reward_predictor_, task_transition_predictor_;
  BlockAdam<S> encoder_optim_;
  BasicAdam<S> reward_predictor_optim_, transition_predictor_optim_;
  TaskReplay<S> policy_buffers_;
  std::vector<BasicSequenceReplay<S>> encoder_buffers_;
  Index iteration_ = 0, env_steps_ = 0;
  Stats last_{};
  Rng training_rng_, evaluation_rng_;
  std::vector<Index> update_tasks_;
  Batch<S> rows_, agent_batch_, exploration_batch_;
  MaskedSequenceBatch<S> sequence_;
  ActingState acting_{};
  typename Encoder::State hidden_;
  Matrix<S> enc_prev_action_, enc_prev_reward_, enc_obs_, pre_mean_, pre_variance_, post_mean_, post_variance_;
  Matrix<S> eps_, z_, d_mean_, d_variance_, d_kl_mean_, d_kl_variance_, predictor_in_, task_in_, d_pred_,
      d_transition_pred_;
  Matrix<S> reward_belief_, intrinsic_, transition_gain_, x_, step_action_, step_reward_, step_obs_;
  Matrix<S> seq_obs_, seq_action_, seq_reward_, seq_boundary_, shifted_prev_action_, shifted_prev_reward_, shifted_obs_;
};

}  // namespace simbelief

#include <simbelief/training/metacure_trainer_members.hpp>
