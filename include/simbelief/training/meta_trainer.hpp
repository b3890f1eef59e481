// SPDX-License-Identifier: MIT
/// @file
/// @brief MetaTrainer: SimBelief's iteration schedule (docs/algorithm.md §5.3–5.5) and update order (§3.7)
/// behind a user-driven step(), with evaluation over N-episode meta-episodes.
#pragma once
#include <simbelief/belief/bisim_belief_learner.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/execution_context.hpp>
#include <simbelief/core/math.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/training_progress.hpp>
#include <simbelief/detail/lanes.hpp>
#include <simbelief/env/bamdp_wrapper.hpp>
#include <simbelief/nn/mlp.hpp>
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

/// The SimBelief training loop as a component: the user calls step(rng) until it returns true.
/// Reference quirks are reproduced by default, each with a named fix (docs/algorithm.md §8): B4 (hidden reset
/// before encoding the last transition), B5 (warm-up actions drawn from the inner env's box and fed
/// as policy actions), B6 (lives in BamdpWrapperConfig), B8 (evaluation starts b_l at (0, 0)).
/// The trainer owns the buffers, the schedule and the acting loop; everything belief-specific goes
/// through the BeliefLearner contract (core/concepts.hpp), so another learner (e.g. the latent-off
/// VariBAD form, or a learner of the user's) plugs in without changes here.
/// @tparam Tasks models TaskDistribution
/// @tparam Learner models BeliefLearner, e.g. BisimBeliefLearner
/// @tparam Agent models MetaTrainerAgent over the learner's agent input, e.g. SAC
template <TaskDistribution Tasks, BeliefLearner Learner = BisimBeliefLearner<>,
          MetaTrainerAgent Agent = SAC<TanhGaussianPolicy<MLP>, TwinCritic<MLP>>>
  requires std::same_as<typename Learner::Scalar, typename Agent::Scalar>
class MetaTrainer {
 public:
  using S = typename Learner::Scalar;
  using Env = BamdpWrapper<typename Tasks::Environment>;
  using ActingState = typename Learner::ActingState;
  using Stats = BasicIterationStats<typename Agent::Stats, typename Learner::UpdateStats,
                                    typename Learner::SequenceStats>;
  using Step = EvaluationStep<S, ActingState>;  ///< what an evaluate() observer receives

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
    Index threads = 1;                      ///< >= 2: VAE updates beside the RL updates, the critic step beside the latent step, large products cut over two cores (same results for every count; ExecutionContext)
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
    /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("learner", c.learner);
      v("agent", c.agent);
      v("wrapper", c.wrapper);
      v("iterations", c.iterations);
      v("initial_rollouts", c.initial_rollouts);
      v("tasks_per_iteration", c.tasks_per_iteration);
      v("rollouts_per_task", c.rollouts_per_task);
      v("rl_updates_per_iteration", c.rl_updates_per_iteration);
      v("vae_updates_per_iteration", c.vae_updates_per_iteration);
      v("meta_batch", c.meta_batch);
      v("batch_per_task", c.batch_per_task);
      v("vae_sequences_per_task", c.vae_sequences_per_task);
      v("policy_buffer_capacity", c.policy_buffer_capacity);
      v("vae_buffer_capacity", c.vae_buffer_capacity);
      v("threads", c.threads);
      v("parallel_latent_min_rows", c.parallel_latent_min_rows);
      v("fix_reset_after_encode", c.fix_reset_after_encode);
      v("fix_warmup_actions", c.fix_warmup_actions);
      v("fix_eval_prior", c.fix_eval_prior);
      v("sac_lr_decay_start", c.sac_lr_decay_start);
      v("sac_lr_final_scale", c.sac_lr_final_scale);
      v("products", c.products);
    }
  };

  /// Builds the networks from `rng`. The trainer's own training and evaluation streams (step(),
  /// evaluate(tasks)) are seeded from a copy of it, so `rng` advances by the networks' draws only.
  MetaTrainer(Tasks tasks, Config config, Rng& rng) : MetaTrainer(std::move(tasks), std::move(config), rng, 0) {
    seed_trainer_streams(rng, training_rng_, evaluation_rng_);
  }

  /// Everything from one seed, as the run layer (MetaRun) and the examples do: the networks from
  /// stream seed + 1, training from stream seed, evaluation from stream seed ^ 0x9e3779b97f4a7c15.
  /// The trainer owns and checkpoints these streams (serialize), so a resumed run draws what an
  /// uninterrupted one would.
  MetaTrainer(Tasks tasks, Config config, std::uint64_t seed)
      : MetaTrainer(std::move(tasks), std::move(config), Rng(seed + 1), 0) {
    seed_trainer_streams(seed, training_rng_, evaluation_rng_);
  }

  /// One iteration drawing from the trainer's own training stream.
  bool step() { return step(training_rng_); }
  /// Evaluation drawing start states from the trainer's own evaluation stream.
  EvaluationResult evaluate(const std::vector<typename Tasks::Task>& tasks) { return evaluate(tasks, evaluation_rng_); }
  template <class Observer>
  EvaluationResult evaluate(const std::vector<typename Tasks::Task>& tasks, Index episodes, Observer&& observer) {
    return evaluate(tasks, evaluation_rng_, episodes, std::forward<Observer>(observer));
  }
  /// The trainer's own streams (step(), evaluate(tasks)); part of serialize().
  Rng& training_rng() noexcept { return training_rng_; }
  Rng& evaluation_rng() noexcept { return evaluation_rng_; }

 private:
  template <class InitRng>  // Rng& or a temporary Rng, which lives until this constructor returns
  MetaTrainer(Tasks tasks, Config config, InitRng&& rng, int)
      : tasks_(std::move(tasks)), config_(validated(std::move(config))),
        context_(std::make_unique<ExecutionContext>(
            ExecutionConfig{.threads = config_.threads, .products = config_.products})),
        env_(tasks_.make_environment(), config_.wrapper),
        learner_({.obs = env_.observation_dim(), .act = env_.action_dim()}, config_.learner, rng),
        agent_({.obs = learner_.agent_input_dim(), .act = env_.action_dim()}, config_.agent, rng),
        policy_buffers_(Index(tasks_.train_tasks().size()), learner_.stored_dim(), env_.action_dim(),
                        config_.policy_buffer_capacity),
        vae_buffers_(Index(tasks_.train_tasks().size()), env_.observation_dim(), env_.action_dim(),
                     env_.episode_length(), config_.vae_buffer_capacity) {}

 public:
  /// One iteration (initial pool on the first call, collection, RL updates, VAE updates).
  /// Returns true once `iterations` iterations are done.
  bool step(Rng& rng) {
    if (iteration_ >= config_.iterations) return true;
    const auto t0 = std::chrono::steady_clock::now();
    const TrainingProgress at_start = progress();
    Stats stats;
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
    if constexpr (learner_begins_iterations)
      learner_.begin_iteration(at_start, vae_buffers_, update_tasks_, rng, context_->compute());
    agent_.set_learning_rate_scale(sac_learning_rate_scale(iteration_));
    // The VAE stream is split off first so results do not depend on the thread count.
    Rng vae_rng(rng());
    double vae_seconds = 0;
    auto vae_work = [&] {
      const auto v0 = std::chrono::steady_clock::now();
      for (Index u = 0; u < config_.vae_updates_per_iteration; ++u) {
        vae_buffers_.sample(update_tasks_, config_.vae_sequences_per_task, vae_rng, sequences_);
        stats.elbo = learner_.sequence_update(sequences_, vae_rng, Compute{});  // side worker: float32, no lane
        vae_finite_ = vae_finite_ && stats.elbo.finite;
        accumulate_stats(stats.elbo_mean, stats.elbo, 1.0 / double(config_.vae_updates_per_iteration));
      }
      stats.vae_updates = config_.vae_updates_per_iteration;
      vae_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - v0).count();
    };
    // RL updates only read stored beliefs and never touch the encoder, so the VAE updates may run
    // concurrently with them (on the context's side worker); the VAE then reads the same data as it
    // would after them.
    auto rl_work = [&] {
      const auto r0 = std::chrono::steady_clock::now();
      rl_updates(rng, stats, context_->compute());
      stats.rl_updates = config_.rl_updates_per_iteration;
      stats.rl_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - r0).count();
    };
    context_->run_beside(vae_work, rl_work);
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
    return evaluate(tasks, rng, env_.episodes_per_task(), [](const Step&) {});
  }

  /// As above with `episodes` inner episodes per meta-episode (instead of the configured N, e.g. 5
  /// for the paper's "first 5 rollouts" OOD protocol), calling observer(const Step&) after every
  /// step. Same random draws as evaluate(tasks, rng) when episodes equals N.
  template <class Observer>
  EvaluationResult evaluate(const std::vector<typename Tasks::Task>& tasks, Rng& rng, Index episodes, Observer&& observer);

  /// One RL update (critic, latent losses, actor) on a fresh batch from the current iteration's
  /// tasks; exposed for benchmarks and custom schedules. step() calls it rl_updates_per_iteration times.
  /// With `draw_next_batch`, the next update's batch is drawn beside this one's actor step, as step()
  /// does between its updates, and the next call uses it: the draws from rng are those of two plain
  /// calls, provided nothing else draws from rng or changes the buffers in between.
  Stats rl_update_once(Rng& rng, bool draw_next_batch = false) {
    if (update_tasks_.empty()) draw_update_tasks(rng);
    Stats stats;
    rl_update(rng, stats, draw_next_batch, context_->compute());
    return stats;
  }

  /// Collects one meta-episode of train task slot `train_slot` with the stochastic policy (or
  /// random warm-up actions) into the buffers.
  void collect_meta_episode(Index train_slot, bool warmup, Rng& rng) { collect(train_slot, warmup, rng); }

  /// The tasks of `ids` in a task set (e.g. `tasks().eval_tasks()`).
  std::vector<typename Tasks::Task> task_list(const Tasks& set, const std::vector<Index>& ids) const {
    return tasks_by_id(set, ids);
  }

  /// The complete training state: networks and targets, optimizer moments and step counts, both
  /// kinds of buffers, counters and the current iteration's task draw. The task set itself is not
  /// stored: resume by constructing the trainer with the same task set (same seed), then reading.
  /// The trainer's own random streams are part of it; streams a caller passes to step(rng) or
  /// evaluate(tasks, rng) are the caller's to store (the archives handle Rng).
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
    ar("training_rng", training_rng_);
    ar("evaluation_rng", evaluation_rng_);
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
  /// Where the run stands between iterations: iterations and env steps so far, and the env steps of
  /// the whole run (the initial pool and every iteration's collection).
  TrainingProgress progress() const noexcept {
    const Index T = env_.episode_length(), train_count = Index(tasks_.train_tasks().size());
    return {.iteration = iteration_,
            .iterations = config_.iterations,
            .env_steps = env_steps_,
            .total_env_steps = T * (train_count * config_.initial_rollouts +
                                    config_.iterations * config_.tasks_per_iteration * config_.rollouts_per_task)};
  }
  const Stats& last_stats() const noexcept { return last_; }
  const Tasks& tasks() const noexcept { return tasks_; }
  const Config& config() const noexcept { return config_; }
  Learner& learner() noexcept { return learner_; }
  Agent& agent() noexcept { return agent_; }
  const Learner& learner() const noexcept { return learner_; }
  const Agent& agent() const noexcept { return agent_; }
  /// Where the RL and VAE updates run: Config::threads and Config::products.
  ExecutionContext& execution_context() noexcept { return *context_; }

 private:
  enum class Mode { warmup, explore, evaluate };
  // The learner's optional hooks (BeliefLearner): a call at the start of every iteration's updates,
  // and one after every collected meta-episode with its stored rows and rewards.
  static constexpr bool learner_begins_iterations =
      requires(Learner& l, const MetaEpisodeBuffer<S>& e, const std::vector<Index>& t, Rng& r) {
        l.begin_iteration(TrainingProgress{}, e, t, r, Compute{});
      };
  static constexpr bool learner_observes_collection = requires(Learner& l, const Matrix<S>& m, Rng& r) {
    l.observe_collected_meta_episode(m, m, r, Compute{});
  };

  /// This iteration's RL updates, with their means and maxima.
  void rl_updates(Rng& rng, Stats& stats, const Compute& compute) {
    for (Index u = 0; u < config_.rl_updates_per_iteration; ++u) {
      rl_update(rng, stats, u + 1 < config_.rl_updates_per_iteration, compute);
      fold_update_stats(stats, u, config_.rl_updates_per_iteration);
    }
  }

  static Config validated(Config c);

  // Runs one meta-episode of `env` (task already set), calling on_step(episode, result, obs,
  // action) after every env step, before the beliefs see the transition; in explore/warm-up mode
  // stores the transitions of train task `task_slot`.
  template <class OnStep>
  void run_meta_episode(Env& env, Rng& rng, Mode mode, OnStep&& on_step, Index task_slot = -1);
  // The prior belief of a meta-episode; B8: the reference's evaluation prior unless fix_eval_prior.
  void begin_meta_episode(Mode mode);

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

  // The update's batch: sampled rows and the agent's inputs built from them (the current psi_l).
  void draw_batch(Rng& rng, Batch<S>& agent_batch, const Compute& compute) {
    policy_buffers_.sample(update_tasks_, config_.batch_per_task, rng, batch_);
    learner_.prepare_agent_batch(batch_, agent_batch, compute);
  }

  /// One RL update; with `draw_next`, also the next update's batch, beside the actor step's second
  /// part (see below), so that the next call starts from it.
  // The critic step handed to the learner's update (CriticStep).
  struct CriticStepOf {
    Agent& agent;
    const Batch<S>& batch;
    Rng& rng;
    typename Agent::Stats& stats;
    bool beside;
    const Matrix<S>& run(bool input_gradient, const Compute& compute) {
      agent.update_critic(batch, rng, stats, input_gradient, compute);
      return agent.critic_obs_gradient();
    }
    bool may_run_beside() const { return beside; }
  };

  void rl_update(Rng& rng, Stats& stats, bool draw_next, const Compute& compute);

  Tasks tasks_;
  Config config_;
  std::unique_ptr<ExecutionContext> context_;  // threads and product precision of the updates (a pointer: it owns threads)
  Env env_;
  Learner learner_;
  Agent agent_;
  TaskReplay<S> policy_buffers_;
  MetaEpisodeBuffer<S> vae_buffers_;
  Index iteration_ = 0, env_steps_ = 0;
  Stats last_{};
  Rng training_rng_, evaluation_rng_;
  bool vae_finite_ = true;
  std::vector<Index> update_tasks_;
  Batch<S> batch_;
  Batch<S> agent_batches_[2];  // the current update's agent inputs and the next one's (drawn beside the actor step)
  int current_batch_ = 0;
  bool batch_drawn_ = false;  // agent_batches_[current_batch_] already holds this update's batch
  SequenceBatch<S> sequences_;
  ActingState acting_{};  // the belief of the meta-episode being run
  Matrix<S> aug_, next_aug_, x_, obs_f_, next_f_, action_f_, reward_f_;
  Matrix<S> episode_actions_, episode_next_obs_, episode_rewards_;
  Matrix<S> episode_next_rows_;  // the stored rows after each step, for learner_observes_collection
};

static_assert(MetaTrainerAgent<SAC<TanhGaussianPolicy<MLP>, TwinCritic<MLP>>>);

}  // namespace simbelief

#include <simbelief/training/meta_trainer_members.hpp>
