// SPDX-License-Identifier: MIT
/// @file
/// @brief BamdpWrapper<Env>: N inner episodes of one task as one meta-episode (docs/algorithm.md §6.1, §5.3).
///
/// The reference's VariBadWrapper, as a value type:
/// - A meta-episode is T = N * H steps (N = `episodes_per_task`, H = the inner episode length). `done`
///   of the wrapper's StepResult is the BAMDP done: true only on step T.
/// - Observation = inner observation with the inner done flag appended (dimension d + 1): 1 on the
///   last step of each inner episode, 0 after a reset and during the episode.
/// - Actions are taken in policy space [-1, 1]^A and mapped into the inner box by `map_action`:
///   a_env = lb + (a + 1) / 2 * (ub - lb), then clipped to [lb, ub].
/// - When an inner episode ends and the BAMDP is not over, the inner env is reset at once (same task,
///   new start). `observation()` is then the terminal observation (flag 1), `start_observation()` the
///   new start (flag 0). `acting_observation()` is what the agent acts on next: the terminal
///   observation by default, which reproduces the reference's boundary bug (docs/algorithm.md §8 B6), or the new
///   start when `fix_inner_boundary` is set (the fix; the stored transition at the boundary still has
///   the terminal observation as its next observation).
///
/// Randomness: `reset(rng)` takes exactly one draw from the caller's Rng to seed the wrapper's own Rng,
/// which then drives every inner reset of that meta-episode. No pointer to the caller's Rng is kept.
///
/// Warm-up note (docs/algorithm.md §8 B5): the reference's point-robot warm-up samples random actions from the inner
/// env's own box ([-0.1, 0.1]^2) and feeds them to this wrapper as policy-space actions, so they move
/// only +-0.01 per step and are stored as such. A trainer reproduces B5 by sampling uniformly in
/// [inner().action_low(), inner().action_high()] and passing that to `step`; the fix samples in
/// [action_low(), action_high()] = [-1, 1]^A instead. Nothing here is specific to either choice.
///
/// Env-specific post-processing of mapped actions (e.g. the PandaPush z remap) can be layered on top of
/// the public `map_action`.
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/env/environment.hpp>

#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

namespace simbelief {

/// Configuration of BamdpWrapper (shared by every inner environment type).
struct BamdpWrapperConfig {
  Index episodes_per_task = 2;      ///< N: inner episodes per meta-episode (`max_rollouts_per_task`)
  bool fix_inner_boundary = false;  ///< act on the new start after an inner done (false: terminal obs, §8 B6)
  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, BamdpWrapperConfig>
  friend void describe(V& v, Self& c) {
    v("episodes_per_task", c.episodes_per_task);
    v("fix_inner_boundary", c.fix_inner_boundary);
  }
};

/// N-episode BAMDP around an Environment. Itself an Environment with Task = Env::Task.
template <Environment Env>
class BamdpWrapper {
 public:
  using Config = BamdpWrapperConfig;
  using Task = typename Env::Task;
  using Inner = Env;

  /// Wraps `env` (its current task and state are irrelevant until `set_task` and `reset`).
  explicit BamdpWrapper(Env env, Config config = {}) : env_(std::move(env)), config_(validated(config)) {
    const Index a = env_.action_dim();
    low_ = Eigen::VectorXd::Constant(a, -1.0);
    high_ = Eigen::VectorXd::Constant(a, 1.0);
    obs_ = Eigen::VectorXd::Zero(env_.observation_dim() + 1);
    start_obs_ = obs_;
  }

  /// Inner observation dimension + 1 (the done flag).
  Index observation_dim() const { return env_.observation_dim() + 1; }
  Index action_dim() const { return env_.action_dim(); }
  /// T = N * H, the meta-episode length.
  Index episode_length() const { return config_.episodes_per_task * env_.episode_length(); }
  /// The policy-space box: -1 in every dimension.
  const Eigen::VectorXd& action_low() const { return low_; }
  /// The policy-space box: +1 in every dimension.
  const Eigen::VectorXd& action_high() const { return high_; }

  /// Starts a meta-episode: applies a pending task, seeds the own Rng with one draw of `rng`, resets
  /// the inner env and returns its observation with flag 0.
  const Eigen::VectorXd& reset(Rng& rng) {
    if (pending_task_) {
      env_.set_task(*pending_task_);
      pending_task_.reset();
    }
    rng_.seed(rng());
    total_steps_ = 0;
    episode_ = 0;
    step_in_episode_ = 0;
    inner_done_ = false;
    inner_reset_ = false;
    write_obs(obs_, env_.reset(rng_), 0.0);
    start_obs_ = obs_;
    return obs_;
  }

  /// One step with a policy-space action. Throws std::invalid_argument (nothing applied) for a wrong
  /// size or a non-finite entry, std::logic_error after the BAMDP is done.
  StepResult step(const Eigen::VectorXd& action) {
    if (total_steps_ >= episode_length()) {
      throw std::logic_error("BamdpWrapper::step: the meta-episode is over (step " + std::to_string(total_steps_) +
                             " of " + std::to_string(episode_length()) + "); call reset first");
    }
    const Eigen::VectorXd env_action = map_action(action);
    const StepResult inner = env_.step(env_action);  // may throw: no counter has changed yet
    if (inner_done_) {  // the previous step ended an inner episode: this one started the next
      ++episode_;
      step_in_episode_ = 0;
    }
    ++total_steps_;
    ++step_in_episode_;
    inner_done_ = inner.done || step_in_episode_ >= env_.episode_length();
    write_obs(obs_, env_.observation(), inner_done_ ? 1.0 : 0.0);
    StepResult result;
    result.reward = inner.reward;
    result.success = inner.success;
    result.done = total_steps_ >= episode_length();
    inner_reset_ = inner_done_ && !result.done;
    if (inner_reset_) write_obs(start_obs_, env_.reset(rng_), 0.0);
    return result;
  }

  /// Maps a policy-space action into the inner box: lb + (a + 1) / 2 * (ub - lb), clipped to [lb, ub].
  /// Throws std::invalid_argument for a wrong size or a non-finite entry.
  Eigen::VectorXd map_action(const Eigen::VectorXd& action) const {
    if (action.size() != env_.action_dim()) {
      throw std::invalid_argument("BamdpWrapper::step: action has size " + std::to_string(action.size()) +
                                  ", expected " + std::to_string(env_.action_dim()));
    }
    if (!action.allFinite()) {
      throw std::invalid_argument("BamdpWrapper::step: action contains a non-finite value (NaN or Inf)");
    }
    const Eigen::VectorXd& lb = env_.action_low();
    const Eigen::VectorXd& ub = env_.action_high();
    Eigen::VectorXd mapped = lb.array() + (action.array() + 1.0) * 0.5 * (ub - lb).array();
    return mapped.cwiseMax(lb).cwiseMin(ub);
  }

  /// The observation after the last step (flag 1 if it ended an inner episode), or after reset.
  const Eigen::VectorXd& observation() const { return obs_; }
  /// The start observation (flag 0) of the current inner episode: the one from `reset`, or the new
  /// start after the last inner reset.
  const Eigen::VectorXd& start_observation() const { return start_obs_; }
  /// What the agent acts on next: `start_observation()` if `fix_inner_boundary` is set and the last
  /// step triggered an inner reset, else `observation()`.
  const Eigen::VectorXd& acting_observation() const {
    return config_.fix_inner_boundary && inner_reset_ ? start_obs_ : obs_;
  }

  /// Stores the task; it is forwarded to the inner env at the next `reset` (inner resets inside a
  /// meta-episode keep the current task).
  void set_task(const Task& task) { pending_task_ = task; }

  /// The last step ended an inner episode.
  bool inner_done() const { return inner_done_; }
  /// The last step triggered an immediate inner reset (inner done and BAMDP not done).
  bool inner_reset() const { return inner_reset_; }
  /// 0-based inner episode the last step belonged to (0 after reset). Equals N - 1 at the BAMDP done for
  /// fixed-length inner envs; an inner env that ends early starts extra episodes (T stays N * H).
  Index episode_index() const { return episode_; }
  /// 1-based position of the last step in its inner episode (H on its last step; 0 after reset).
  Index step_in_episode() const { return step_in_episode_; }
  /// Steps taken in this meta-episode (T at the BAMDP done).
  Index total_steps() const { return total_steps_; }
  /// The BAMDP is over (T steps taken).
  bool done() const { return total_steps_ >= episode_length(); }

  Index episodes_per_task() const { return config_.episodes_per_task; }
  const Config& config() const { return config_; }
  /// The wrapped environment (e.g. its raw action box for the B5 warm-up, or `is_goal_state`).
  const Env& inner() const { return env_; }
  Env& inner() { return env_; }

 private:
  static Config validated(Config c) {
    detail::require(c.episodes_per_task >= 1, "BamdpWrapper::Config", "episodes_per_task", "must be >= 1",
                    c.episodes_per_task);
    return c;
  }

  static void write_obs(Eigen::VectorXd& out, const Eigen::VectorXd& inner, double flag) {
    out.head(inner.size()) = inner;
    out(inner.size()) = flag;
  }

  Env env_;
  Config config_;
  Rng rng_{};
  Eigen::VectorXd low_;
  Eigen::VectorXd high_;
  Eigen::VectorXd obs_;
  Eigen::VectorXd start_obs_;
  std::optional<Task> pending_task_;
  Index total_steps_ = 0;
  Index episode_ = 0;
  Index step_in_episode_ = 0;
  bool inner_done_ = false;
  bool inner_reset_ = false;
};

}  // namespace simbelief
