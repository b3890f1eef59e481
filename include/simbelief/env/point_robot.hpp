// SPDX-License-Identifier: MIT
/// @file
/// @brief PointRobot (Point-Robot-Sparse, docs/algorithm.md §6.2) and its fixed task set PointRobotTasks (§5.1, §6.6).
///
/// A point in the plane moves by a clipped action toward a goal on the upper semicircle. The task is
/// the goal. Rewards are the reference's: 1 if the next state is within `goal_radius` of the goal
/// (inclusive), else 0; the dense variant gives -||s' - g||. Raw observations have dimension 2; the
/// BamdpWrapper appends the inner done flag.
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/env/environment.hpp>
#include <simbelief/env/task_split.hpp>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

namespace simbelief {

/// Configuration of PointRobot. Defaults are the reference's PointRobotSparse-v0.
struct PointRobotConfig {
  bool sparse = true;           ///< true: reward 1 inside the goal radius else 0; false: reward -||s' - g||
  double goal_radius = 0.3;     ///< goal region radius (inclusive); also the success / is_goal_state test
  Index episode_length = 60;    ///< H: `done` is reported on step H
  double action_bound = 0.1;    ///< the action box is [-action_bound, action_bound]^2
  double start_x_low = -1.5;    ///< start states: x ~ U[start_x_low, start_x_high)
  double start_x_high = 1.5;    ///< upper end of the start x range
  double start_y_low = -0.5;    ///< start states: y ~ U[start_y_low, start_y_high)
  double start_y_high = 1.5;    ///< upper end of the start y range
  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, PointRobotConfig>
  friend void describe(V& v, Self& c) {
    v("sparse", c.sparse);
    v("goal_radius", c.goal_radius);
    v("episode_length", c.episode_length);
    v("action_bound", c.action_bound);
    v("start_x_low", c.start_x_low);
    v("start_x_high", c.start_x_high);
    v("start_y_low", c.start_y_low);
    v("start_y_high", c.start_y_high);
  }
};

/// The 2-D point robot: s' = s + clip(a, -action_bound, action_bound), s unbounded.
///
/// `set_task(goal)` takes effect at the next `reset` (the Environment contract). Stepping before the
/// first reset starts from s = 0 with goal 0; stepping after `done` throws std::logic_error.
class PointRobot {
 public:
  using Config = PointRobotConfig;
  using Task = Eigen::Vector2d;  ///< the goal position

  explicit PointRobot(Config config = {}) : config_(validated(config)) {
    action_low_ = Eigen::VectorXd::Constant(2, -config_.action_bound);
    action_high_ = Eigen::VectorXd::Constant(2, config_.action_bound);
  }

  Index observation_dim() const { return 2; }
  Index action_dim() const { return 2; }
  Index episode_length() const { return config_.episode_length; }
  const Eigen::VectorXd& action_low() const { return action_low_; }
  const Eigen::VectorXd& action_high() const { return action_high_; }

  /// Applies the pending task, samples the start state uniformly in the start box (x first, then y:
  /// two `uniform` draws) and returns the observation.
  const Eigen::VectorXd& reset(Rng& rng) {
    goal_ = pending_goal_;
    state_(0) = uniform(rng, config_.start_x_low, config_.start_x_high);
    state_(1) = uniform(rng, config_.start_y_low, config_.start_y_high);
    steps_ = 0;
    return state_;
  }

  /// One step. Throws std::invalid_argument (state unchanged) if the action does not have size 2 or
  /// is not finite, and std::logic_error after the episode's last step.
  StepResult step(const Eigen::VectorXd& action) {
    if (action.size() != 2) {
      throw std::invalid_argument("PointRobot::step: action has size " + std::to_string(action.size()) +
                                  ", expected 2");
    }
    if (!action.allFinite()) {
      throw std::invalid_argument("PointRobot::step: action contains a non-finite value (NaN or Inf)");
    }
    if (steps_ >= config_.episode_length) {
      throw std::logic_error("PointRobot::step: the episode is over (step " + std::to_string(steps_) +
                             " of " + std::to_string(config_.episode_length) + "); call reset first");
    }
    state_ += action.cwiseMax(action_low_).cwiseMin(action_high_);
    ++steps_;
    StepResult result;
    result.reward = reward(state());
    result.success = is_goal_state();
    result.done = steps_ >= config_.episode_length;
    return result;
  }

  /// The observation: the current state s (dimension 2).
  const Eigen::VectorXd& observation() const { return state_; }

  /// Stores the goal; it becomes active at the next reset.
  void set_task(const Task& goal) { pending_goal_ = goal; }

  /// The reward the configured variant gives for arriving at `next_state` under the active goal.
  double reward(const Eigen::Vector2d& next_state) const {
    const double dist = distance_to_goal(next_state);
    if (config_.sparse) return dist <= config_.goal_radius ? 1.0 : 0.0;
    return -dist;
  }
  /// ||s - g|| for the active goal.
  double distance_to_goal(const Eigen::Vector2d& s) const { return (s - goal_).norm(); }
  /// The reference's `is_goal_state`: ||s - g|| <= goal_radius (inclusive).
  bool is_goal_state(const Eigen::Vector2d& s) const { return distance_to_goal(s) <= config_.goal_radius; }
  /// `is_goal_state` of the current state.
  bool is_goal_state() const { return is_goal_state(state()); }

  /// The current state.
  Eigen::Vector2d state() const { return Eigen::Vector2d(state_(0), state_(1)); }
  /// Overrides the current state (tests, custom starts); the step counter is unchanged.
  void set_state(const Eigen::Vector2d& s) { state_ = s; }
  /// The active goal (the one set before the last reset).
  const Task& goal() const { return goal_; }
  /// Steps taken in the current episode.
  Index steps() const { return steps_; }
  const Config& config() const { return config_; }

 private:
  static Config validated(Config c) {
    const char* where = "PointRobot::Config";
    detail::require(detail::finite_positive(c.goal_radius), where, "goal_radius", "must be > 0 and finite",
                    c.goal_radius);
    detail::require(c.episode_length >= 1, where, "episode_length", "must be >= 1", c.episode_length);
    detail::require(detail::finite_positive(c.action_bound), where, "action_bound", "must be > 0 and finite",
                    c.action_bound);
    detail::require(std::isfinite(c.start_x_low), where, "start_x_low", "must be finite", c.start_x_low);
    detail::require(std::isfinite(c.start_x_high) && c.start_x_high >= c.start_x_low, where, "start_x_high",
                    "must be finite and >= start_x_low", c.start_x_high);
    detail::require(std::isfinite(c.start_y_low), where, "start_y_low", "must be finite", c.start_y_low);
    detail::require(std::isfinite(c.start_y_high) && c.start_y_high >= c.start_y_low, where, "start_y_high",
                    "must be finite and >= start_y_low", c.start_y_high);
    return c;
  }

  Config config_;
  Eigen::VectorXd action_low_;
  Eigen::VectorXd action_high_;
  Eigen::VectorXd state_ = Eigen::VectorXd::Zero(2);
  Task goal_ = Task::Zero();
  Task pending_goal_ = Task::Zero();
  Index steps_ = 0;
};

static_assert(Environment<PointRobot>);

/// Configuration of PointRobotTasks. Defaults are the reference's (100 tasks, 80 train / 20 eval).
struct PointRobotTasksConfig {
  Index num_tasks = 100;               ///< size of the fixed task set
  Index num_train = 80;                ///< training tasks: the first num_train ids of the split permutation
  Index num_eval = 20;                 ///< evaluation tasks: the last num_eval ids (train + eval <= num_tasks)
  double goal_semicircle_radius = 1.0; ///< goals are radius * (cos t, sin t); the paper's OOD uses 1.1, 1.2
  PointRobotConfig env{};              ///< configuration of every environment make_environment() returns
  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, PointRobotTasksConfig>
  friend void describe(V& v, Self& c) {
    v("num_tasks", c.num_tasks);
    v("num_train", c.num_train);
    v("num_eval", c.num_eval);
    v("goal_semicircle_radius", c.goal_semicircle_radius);
    v("env", c.env);
  }
};

/// The fixed, seeded Point-Robot task set: angles t_i ~ U(0, pi) drawn in order, shuffled by
/// Fisher-Yates, goal_i = radius * (cos t_i, sin t_i); then the train/eval split by permutation_split.
/// (The reference also draws 2 * num_tasks unused uniforms first; that only shifts numpy's stream and is
/// not reproduced.) Everything is a function of the Rng state at construction.
class PointRobotTasks {
 public:
  using Config = PointRobotTasksConfig;
  using Environment = PointRobot;
  using Task = PointRobot::Task;

  PointRobotTasks(Config config, Rng& rng) : config_(validated(config)) {
    const Index n = config_.num_tasks;
    angles_.resize(static_cast<std::size_t>(n));
    for (double& t : angles_) t = uniform(rng, 0.0, std::numbers::pi);
    fisher_yates_shuffle(angles_, rng);
    rebuild_goals();
    split_ = permutation_split(n, config_.num_train, config_.num_eval, rng);
  }

  Index num_tasks() const { return config_.num_tasks; }
  /// Goal of task i, 0 <= i < num_tasks(); throws std::out_of_range otherwise.
  const Task& task(Index i) const { return goals_[checked(i)]; }
  /// Angle t_i of task i (goal_i = radius * (cos t_i, sin t_i)).
  double angle(Index i) const { return angles_[checked(i)]; }
  const std::vector<Index>& train_tasks() const { return split_.train; }
  const std::vector<Index>& eval_tasks() const { return split_.eval; }
  /// A fresh PointRobot with `config().env` (task not yet set).
  PointRobot make_environment() const { return PointRobot(config_.env); }
  const Config& config() const { return config_; }

  /// The same task set (angles, split, env config) with goals on a semicircle of another radius, for
  /// out-of-distribution evaluation (docs/algorithm.md §6.6). Throws ConfigError unless radius is finite and > 0.
  PointRobotTasks with_radius(double radius) const {
    PointRobotTasks copy = *this;
    copy.config_.goal_semicircle_radius = radius;
    validated(copy.config_);
    copy.rebuild_goals();
    return copy;
  }

 private:
  static Config validated(Config c) {
    const char* where = "PointRobotTasks::Config";
    detail::require(c.num_tasks >= 1, where, "num_tasks", "must be >= 1", c.num_tasks);
    detail::require(c.num_train >= 0, where, "num_train", "must be >= 0", c.num_train);
    detail::require(c.num_eval >= 0, where, "num_eval", "must be >= 0", c.num_eval);
    const std::string at_most = "must be <= num_tasks = " + std::to_string(c.num_tasks);
    detail::require(c.num_train + c.num_eval <= c.num_tasks, where, "num_train + num_eval", at_most.c_str(),
                    c.num_train + c.num_eval);
    detail::require(detail::finite_positive(c.goal_semicircle_radius), where, "goal_semicircle_radius",
                    "must be > 0 and finite", c.goal_semicircle_radius);
    (void)PointRobot(c.env);  // validates the embedded environment config (throws PointRobot::Config errors)
    return c;
  }

  std::size_t checked(Index i) const {
    if (i < 0 || i >= config_.num_tasks) {
      throw std::out_of_range("PointRobotTasks::task: index " + std::to_string(i) + " not in [0, " +
                              std::to_string(config_.num_tasks) + ")");
    }
    return static_cast<std::size_t>(i);
  }

  void rebuild_goals() {
    const double r = config_.goal_semicircle_radius;
    goals_.clear();
    goals_.reserve(angles_.size());
    for (double t : angles_) goals_.emplace_back(r * std::cos(t), r * std::sin(t));
  }

  Config config_;
  std::vector<double> angles_;
  std::vector<Task> goals_;
  TaskSplit split_;
};

static_assert(TaskDistribution<PointRobotTasks>);

}  // namespace simbelief
