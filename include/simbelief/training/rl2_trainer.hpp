// SPDX-License-Identifier: MIT
/// @file
/// @brief Rl2Trainer: the RL² baseline (Duan et al., 2016) in its off-policy form, recurrent SAC
/// with separate actor and critic RNNs over whole meta-episodes (docs/baselines.md, "RL²"), on
/// the library's tasks and evaluation protocol.
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/execution_context.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/core/training_progress.hpp>
#include <simbelief/env/bamdp_wrapper.hpp>
#include <simbelief/nn/gru.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/rl/recurrent_sac.hpp>
#include <simbelief/rl/sequence_replay.hpp>
#include <simbelief/training/iteration_stats.hpp>

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

namespace simbelief {

/// RL²'s training loop and meta-test. The agent's recurrent state is its task belief: it reads
/// (a_{t-1}, r_{t-1}, o_t) from the start of a meta-episode (h_0 = 0, a_{-1} = 0, r_{-1} = 0) and is
/// never reset inside it, so it carries what it learned across the N inner episodes.
/// Per iteration (pomdp-baselines' meta-RL loop): `rollouts_per_iteration` meta-episodes on train
/// tasks drawn uniformly with replacement, acting on samples of the policy; then
/// `rl_updates_per_iteration` RecurrentSAC updates, each on `batch_sequences()` whole meta-episodes
/// drawn uniformly from one sequence buffer over all train tasks. Before iteration 0 every train
/// task gets `initial_rollouts_per_task` meta-episodes of uniform random actions.
/// A step's terminal flag (stops bootstrapping) is "goal reached" (SimBelief's rule). The observation
/// after an inner-episode boundary is the wrapper's acting observation (BamdpWrapperConfig).
/// Meta-test (evaluate): per task one meta-episode of N episodes with tanh(mean) actions, the
/// recurrent state carried across episodes.
/// @tparam Tasks models TaskDistribution
/// @tparam Net models Module (policy and Q heads)
/// @tparam Rnn models RecurrentModule (the actor's and the critic's own recurrent nets)
template <TaskDistribution Tasks, Module Net = MLP, RecurrentModule Rnn = GRU>
  requires std::same_as<typename Net::Scalar, typename Rnn::Scalar>
class Rl2Trainer {
 public:
  using Agent = RecurrentSAC<Net, Rnn>;
  using S = typename Agent::Scalar;
  using Env = BamdpWrapper<typename Tasks::Environment>;
  using Stats = BasicIterationStats<SACStats, NoSequenceStats, NoSequenceStats>;
  /// The belief while acting: the actor's recurrent state after the current input (hidden x 1).
  struct ActingState {
    Matrix<S> hidden;
  };
  using Step = EvaluationStep<S, ActingState>;

  struct Config {
    typename Agent::Config agent{};  ///< recurrent SAC (input dims are derived)
    BamdpWrapperConfig wrapper{};    ///< N
    Index iterations = 500;
    Index initial_rollouts_per_task = 5;  ///< random-action meta-episodes per train task before iteration 0
    Index rollouts_per_iteration = 25;    ///< num_rollouts_per_iter
    Index rl_updates_per_iteration = 1000;  ///< num_updates_per_iter
    Index batch_sequences = 32;           ///< whole meta-episodes per update (pomdp-baselines' 32)
    /// > 0: instead of batch_sequences, as many meta-episodes per update as hold about this many
    /// transitions, max(1, round(batch_transitions / (N H))) (the matched presets: SimBelief's rows per update).
    Index batch_transitions = 0;
    Index buffer_capacity = 4000000;      ///< steps held (grows on demand; the oldest go first)
    bool terminal_on_success = true;      ///< a goal-reaching step stops bootstrapping
    Index threads = 1;                    ///< >= 2: large products cut over two cores (same results)
    ProductPrecision products = ProductPrecision::float32;
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("agent", c.agent);
      v("wrapper", c.wrapper);
      v("iterations", c.iterations);
      v("initial_rollouts_per_task", c.initial_rollouts_per_task);
      v("rollouts_per_iteration", c.rollouts_per_iteration);
      v("rl_updates_per_iteration", c.rl_updates_per_iteration);
      v("batch_sequences", c.batch_sequences);
      v("batch_transitions", c.batch_transitions);
      v("buffer_capacity", c.buffer_capacity);
      v("terminal_on_success", c.terminal_on_success);
      v("threads", c.threads);
      v("products", c.products);
    }
  };

  /// Builds the networks from `rng`; the training and evaluation streams are seeded from a copy.
  Rl2Trainer(Tasks tasks, Config config, Rng& rng) : Rl2Trainer(std::move(tasks), std::move(config), rng, 0) {
    seed_trainer_streams(rng, training_rng_, evaluation_rng_);
  }
  /// Everything from one seed, as MetaTrainer's seeded constructor (the run layer uses it).
  Rl2Trainer(Tasks tasks, Config config, std::uint64_t seed)
      : Rl2Trainer(std::move(tasks), std::move(config), Rng(seed + 1), 0) {
    seed_trainer_streams(seed, training_rng_, evaluation_rng_);
  }

 private:
  template <class InitRng>
  Rl2Trainer(Tasks tasks, Config config, InitRng&& rng, int)
      : tasks_(std::move(tasks)), config_(validated(std::move(config))),
        context_(std::make_unique<ExecutionContext>(
            ExecutionConfig{.threads = config_.threads, .products = config_.products})),
        env_(tasks_.make_environment(), config_.wrapper),
        agent_({.obs = env_.observation_dim(), .act = env_.action_dim()}, config_.agent, rng),
        buffer_(env_.observation_dim(), env_.action_dim(), config_.buffer_capacity),
        batch_sequences_(config_.batch_transitions > 0
                             ? std::max<Index>(1, (config_.batch_transitions + env_.episode_length() / 2) /
                                                      env_.episode_length())
                             : config_.batch_sequences) {}

 public:
  /// One iteration: collection (the initial pool first), then the RL updates. True once done.
  bool step() { return step(training_rng_); }
  bool step(Rng& rng) {
    if (iteration_ >= config_.iterations) return true;
    const auto t0 = std::chrono::steady_clock::now();
    Stats stats;
    const Index train_count = Index(tasks_.train_tasks().size());
    if (iteration_ == 0)
      for (Index t = 0; t < train_count; ++t)
        for (Index r = 0; r < config_.initial_rollouts_per_task; ++r) collect(t, true, rng);
    for (Index k = 0; k < config_.rollouts_per_iteration; ++k)
      collect(Index(uniform_index(rng, std::uint64_t(train_count))), false, rng);
    const auto t1 = std::chrono::steady_clock::now();
    const Compute compute = context_->compute();
    for (Index u = 0; u < config_.rl_updates_per_iteration; ++u) {
      buffer_.sample(batch_sequences_, rng, batch_);
      stats.sac = agent_.update(batch_, rng, compute);
      stats.finite = stats.finite && stats.sac.finite;
      fold_update_stats(stats, u, config_.rl_updates_per_iteration);
    }
    const auto t2 = std::chrono::steady_clock::now();
    close_iteration(stats, ++iteration_, env_steps_, config_.rl_updates_per_iteration, t0, t1, t2);
    last_ = stats;
    return iteration_ >= config_.iterations;
  }

  /// One meta-episode of train slot `slot` into the sequence buffer: uniform random actions, or
  /// samples of the policy (exposed for tests).
  void collect(Index slot, bool random_actions, Rng& rng);

  EvaluationResult evaluate(const std::vector<typename Tasks::Task>& tasks) { return evaluate(tasks, evaluation_rng_); }
  EvaluationResult evaluate(const std::vector<typename Tasks::Task>& tasks, Rng& rng) {
    return evaluate(tasks, rng, env_.episodes_per_task(), [](const Step&) {});
  }
  /// The meta-test over `episodes` episodes per task, observer(const Step&) after every step; `rng`
  /// draws the start states only (the policy acts on its mean).
  template <class Observer>
  EvaluationResult evaluate(const std::vector<typename Tasks::Task>& tasks, Rng& rng, Index episodes,
                            Observer&& observer);
  template <class Observer>
  EvaluationResult evaluate(const std::vector<typename Tasks::Task>& tasks, Index episodes, Observer&& observer) {
    return evaluate(tasks, evaluation_rng_, episodes, std::forward<Observer>(observer));
  }

  std::vector<typename Tasks::Task> task_list(const Tasks& set, const std::vector<Index>& ids) const {
    return tasks_by_id(set, ids);
  }

  /// The complete training state (networks, optimizer moments, the sequence buffer, counters and
  /// the trainer's streams); resume with the same task set.
  template <class Archive>
  void serialize(Archive& ar) {
    ar("iteration", iteration_);
    ar("env_steps", env_steps_);
    constexpr Index max_count = Index(1) << 53;
    if (iteration_ < 0 || env_steps_ < 0 || iteration_ > max_count || env_steps_ > max_count)
      throw SerializationError("Rl2Trainer: iteration " + std::to_string(iteration_) + " or env_steps " +
                               std::to_string(env_steps_) + " is outside [0, 2^53]");
    ar("agent", agent_);
    ar("buffer", buffer_);
    ar("training_rng", training_rng_);
    ar("evaluation_rng", evaluation_rng_);
    if (iteration_ > 0 && buffer_.size() == 0)
      throw SerializationError("Rl2Trainer: the sequence buffer is empty at iteration " + std::to_string(iteration_));
  }

  TrainingProgress progress() const noexcept {
    const Index T = env_.episode_length(), train = Index(tasks_.train_tasks().size());
    return {.iteration = iteration_,
            .iterations = config_.iterations,
            .env_steps = env_steps_,
            .total_env_steps = T * (train * config_.initial_rollouts_per_task +
                                    config_.iterations * config_.rollouts_per_iteration)};
  }
  Index iteration() const noexcept { return iteration_; }
  Index env_steps() const noexcept { return env_steps_; }
  const Stats& last_stats() const noexcept { return last_; }
  const Tasks& tasks() const noexcept { return tasks_; }
  const Config& config() const noexcept { return config_; }
  Agent& agent() noexcept { return agent_; }
  const Agent& agent() const noexcept { return agent_; }
  const BasicSequenceReplay<S>& buffer() const noexcept { return buffer_; }
  /// Meta-episodes per update (Config::batch_sequences, or derived from batch_transitions).
  Index batch_sequences() const noexcept { return batch_sequences_; }
  Rng& training_rng() noexcept { return training_rng_; }
  Rng& evaluation_rng() noexcept { return evaluation_rng_; }

 private:
  static Config validated(Config c) {
    constexpr const char* where = "Rl2Trainer::Config";
    detail::require(c.iterations >= 0, where, "iterations", "must be >= 0", c.iterations);
    detail::require(c.initial_rollouts_per_task >= 1, where, "initial_rollouts_per_task",
                    "must be >= 1 (the first update needs data)", c.initial_rollouts_per_task);
    detail::require(c.rollouts_per_iteration >= 0, where, "rollouts_per_iteration", "must be >= 0",
                    c.rollouts_per_iteration);
    detail::require(c.rl_updates_per_iteration >= 0, where, "rl_updates_per_iteration", "must be >= 0",
                    c.rl_updates_per_iteration);
    detail::require(c.batch_sequences >= 1, where, "batch_sequences", "must be >= 1", c.batch_sequences);
    detail::require(c.batch_transitions >= 0, where, "batch_transitions", "must be >= 0 (0: use batch_sequences)",
                    c.batch_transitions);
    detail::require(c.buffer_capacity >= 1, where, "buffer_capacity", "must be >= 1", c.buffer_capacity);
    ExecutionContext::check(c.threads, c.products, where);
    return c;
  }

  Tasks tasks_;
  Config config_;
  std::unique_ptr<ExecutionContext> context_;
  Env env_;
  Agent agent_;
  BasicSequenceReplay<S> buffer_;
  Index batch_sequences_;
  Index iteration_ = 0, env_steps_ = 0;
  Stats last_{};
  Rng training_rng_, evaluation_rng_;
  MaskedSequenceBatch<S> batch_;
  ActingState acting_{};
  // One meta-episode being collected or run: o_0..o_T, a, r, d; the acting inputs.
  Matrix<S> episode_obs_, episode_action_, episode_reward_, episode_terminal_;
  Matrix<S> prev_action_, prev_reward_, obs_;
};

}  // namespace simbelief

#include <simbelief/training/rl2_trainer_members.hpp>
