// SPDX-License-Identifier: MIT
/// @file
/// @brief What the trainers report: BasicIterationStats (one iteration), EvaluationResult (one
/// evaluation of a task list) and EvaluationStep (one step of an evaluation, for observers), with the
/// small helpers every trainer shares (folding update statistics, seeding the trainer's streams).
#pragma once
#include <simbelief/belief/bisim_belief_learner.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/core/step_result.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/detail/exact_sqrt.hpp>
#include <simbelief/rl/sac.hpp>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <vector>

namespace simbelief {

/// Evaluation of a set of tasks: one meta-episode per task, deterministic policy (docs/algorithm.md §5.5).
struct EvaluationResult {
  double success = 0;                   ///< fraction of tasks whose goal held after any step
  double return_mean = 0;               ///< mean meta-episode return (sum over the N episodes)
  std::vector<double> episode_returns;  ///< mean return of episode k = 0..N-1 (the last one also holds any extra episodes of inner envs that end early)
  Index tasks = 0;
};

/// The bookkeeping every trainer's evaluate() shares: per task, the return of each inner episode,
/// the meta-episode return and whether the goal held after any step; then the means over the tasks.
class EvaluationTally {
 public:
  EvaluationTally(Index tasks, Index episodes) {
    result_.tasks = tasks;
    result_.episode_returns.assign(std::size_t(episodes), 0.0);
  }
  void begin_task() {
    total_ = 0;
    success_ = false;
  }
  /// One step of inner episode `episode` (0-based). An inner env that ends early (e.g. a fall)
  /// starts extra episodes within the N H steps; their returns go to the last slot.
  void add_step(Index episode, const StepResult& r) {
    result_.episode_returns[std::min(std::size_t(episode), result_.episode_returns.size() - 1)] += r.reward;
    total_ += r.reward;
    success_ = success_ || r.success;
  }
  void end_task() {
    result_.return_mean += total_;
    result_.success += success_ ? 1.0 : 0.0;
  }
  /// The means over the tasks (an empty list gives zeros).
  EvaluationResult finish() {
    const double n = std::max<double>(1.0, double(result_.tasks));
    result_.return_mean /= n;
    result_.success /= n;
    for (double& v : result_.episode_returns) v /= n;
    return result_;
  }

 private:
  EvaluationResult result_;
  double total_ = 0;
  bool success_ = false;
};

/// The tasks of `set` with the given ids, in order (the trainers' task_list).
template <class Tasks>
std::vector<typename Tasks::Task> tasks_by_id(const Tasks& set, const std::vector<Index>& ids) {
  std::vector<typename Tasks::Task> out;
  out.reserve(ids.size());
  for (Index i : ids) out.push_back(set.task(i));
  return out;
}

/// One step of an evaluation, as passed to an evaluate() observer: the observation the policy acted
/// on, its deterministic action, the step's result, and the belief the action was conditioned on:
/// the learner's acting state (BisimBeliefLearner: b_r and b_l, each K x 1) and the agent input x
/// built from it (BisimBeliefLearner: [o; mixture mean; mixture log-variance]). At step 0 of the
/// meta-episode these are the priors.
/// @tparam S the learner's scalar
/// @tparam BeliefState the learner's ActingState
template <class S, class BeliefState>
struct EvaluationStep {
  Index task = 0;     ///< position of the task in the evaluated list
  Index episode = 0;  ///< inner episode 0..N-1
  Index step = 0;     ///< step within the inner episode, 0..H-1
  const Eigen::VectorXd* observation = nullptr;       ///< what the policy acted on
  const Eigen::VectorXd* next_observation = nullptr;  ///< the observation after the step
  const Eigen::VectorXd* action = nullptr;
  const StepResult* result = nullptr;
  const BeliefState* belief = nullptr;   ///< the learner's belief the action was chosen from
  const Matrix<S>* agent_input = nullptr;  ///< x, the policy's input (agent_input_dim x 1)
};

/// The belief an acting agent holds, a diagonal Gaussian, and the sample z it acts on (PEARL's and
/// MetaCURE's acting state; the belief dumps write all three).
template <class S>
struct SampledTaskBelief {
  Matrix<S> mean, variance, z;  ///< K x 1 each
  /// The prior N(0, I) and one sample of it.
  void sample_prior(Index K, Rng& rng) {
    mean.setZero(K, 1);
    variance.setOnes(K, 1);
    z.resize(K, 1);
    fill_standard_normal(z, rng);
  }
  /// A fresh z = mean + sqrt(variance) eps of the belief held.
  void resample(Rng& rng) {
    z.resize(mean.rows(), 1);
    fill_standard_normal(z, rng);
    z.array() = mean.array() + detail::exact_sqrt(variance.array()) * z.array();
  }
};

/// The statistics of a part a trainer does not have (PEARL's and RL²'s sequence side, RL²'s
/// learner side): nothing to report.
struct NoSequenceStats {
  bool finite = true;
};
inline void accumulate_stats(NoSequenceStats& sum, const NoSequenceStats& x, double) {
  sum.finite = sum.finite && x.finite;
}
inline void keep_maxima(NoSequenceStats& max, const NoSequenceStats& x) { max.finite = max.finite && x.finite; }
template <class V>
void describe_metrics(V&, const NoSequenceStats&) {}
template <class V>
void describe_metrics(V&, const NoSequenceStats&, const NoSequenceStats&) {}

/// What one iteration did, for an agent whose steps report AgentStats and a learner whose updates
/// report LearnerStats (RL side) and SequenceStats (sequence side); each models UpdateStatistics.
template <class AgentStats, class LearnerStats, class SequenceStats>
struct BasicIterationStats {
  Index iteration = 0;            ///< iterations completed
  Index env_steps = 0;            ///< environment steps so far
  double collection_seconds = 0;  ///< this iteration's data collection
  double rl_seconds = 0;          ///< this iteration's RL updates (critic, learner's step, actor)
  double vae_seconds = 0;         ///< this iteration's sequence (VAE) updates (overlapped with RL when threads > 1)
  double wall_seconds = 0;        ///< this iteration's wall time
  AgentStats sac{};               ///< last RL update, agent side
  LearnerStats latent{};          ///< last RL update, learner side
  SequenceStats elbo{};           ///< last sequence update
  // The block of updates as a whole: means over this iteration's RL (sequence) updates, and the
  // fieldwise maxima over its RL updates (e.g. the largest gradient norms before clipping).
  // Non-finite updates make these non-finite too.
  AgentStats sac_mean{};          ///< mean over the iteration's RL updates
  LearnerStats latent_mean{};     ///< mean over the iteration's RL updates
  SequenceStats elbo_mean{};      ///< mean over the iteration's sequence updates
  AgentStats sac_max{};           ///< fieldwise maximum over the iteration's RL updates
  LearnerStats latent_max{};      ///< fieldwise maximum over the iteration's RL updates
  Index rl_updates = 0, vae_updates = 0;  ///< updates this iteration made
  bool finite = true;             ///< every update of the iteration reported finite values
};

/// A trainer's training and evaluation streams from a copy of `rng` (one draw each), leaving `rng`
/// as it was: the trainers' constructors that take the caller's stream.
inline void seed_trainer_streams(const Rng& rng, Rng& training, Rng& evaluation) {
  Rng copy = rng;
  training.seed(copy());
  evaluation.seed(copy());
}
/// A trainer's training and evaluation streams from one run seed (the networks use seed + 1): the
/// trainers' seeded constructors, which MetaRun uses.
inline void seed_trainer_streams(std::uint64_t seed, Rng& training, Rng& evaluation) {
  training.seed(seed);
  evaluation.seed(seed ^ 0x9e3779b97f4a7c15ULL);
}

/// Folds RL update `u` (0-based) of an iteration's `count` into its means and maxima; stats.sac and
/// stats.latent hold that update's statistics.
template <class AgentStats, class LearnerStats, class SequenceStats>
void fold_update_stats(BasicIterationStats<AgentStats, LearnerStats, SequenceStats>& stats, Index u, Index count) {
  const double w = 1.0 / double(count);
  accumulate_stats(stats.sac_mean, stats.sac, w);
  accumulate_stats(stats.latent_mean, stats.latent, w);
  if (u == 0) {
    stats.sac_max = stats.sac;
    stats.latent_max = stats.latent;
  } else {
    keep_maxima(stats.sac_max, stats.sac);
    keep_maxima(stats.latent_max, stats.latent);
  }
}

/// Closes an iteration without sequence updates (PEARL, RL²): its counters and the times of its
/// collection (t0 to t1) and RL updates (t1 to t2).
template <class AgentStats, class LearnerStats, class SequenceStats>
void close_iteration(BasicIterationStats<AgentStats, LearnerStats, SequenceStats>& stats, Index iteration,
                     Index env_steps, Index rl_updates, std::chrono::steady_clock::time_point t0,
                     std::chrono::steady_clock::time_point t1, std::chrono::steady_clock::time_point t2) {
  stats.rl_updates = rl_updates;
  stats.iteration = iteration;
  stats.env_steps = env_steps;
  stats.collection_seconds = std::chrono::duration<double>(t1 - t0).count();
  stats.rl_seconds = std::chrono::duration<double>(t2 - t1).count();
  stats.wall_seconds = std::chrono::duration<double>(t2 - t0).count();
}

/// The statistics of the default composition (SAC and BisimBeliefLearner).
using IterationStats = BasicIterationStats<SACStats, LatentStats, ElboStats>;

}  // namespace simbelief
