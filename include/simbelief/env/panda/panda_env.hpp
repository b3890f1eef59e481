// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicPandaEnv<Backend, Definition> and BasicPandaTasks<Backend, Definition>: the Panda tasks
/// (Reach, Push, Pick-And-Place) as Environment and TaskDistribution models over any PandaBackend;
/// aliases PandaReach, PandaPush, PandaPickAndPlace and their *Tasks.
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/env/environment.hpp>
#include <simbelief/env/panda/action_law.hpp>
#include <simbelief/env/panda/backend.hpp>
#include <simbelief/env/panda/kinematics.hpp>
#include <simbelief/env/panda/task_definitions.hpp>
#include <simbelief/env/task_split.hpp>

#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace simbelief {

/// One Panda task (panda-gym v3 as the SimBelief reference wraps it; docs/environments.md §5, §6).
///
/// - `reset(rng)` applies the pending task, teleports the arm to panda-gym's neutral pose with the
///   fingers closed and (tasks with a cube) places the cube at the task's start with identity
///   orientation and zero velocity. It is deterministic: it consumes no draw from `rng`.
/// - `step(a)` clips a to [-1, 1] (Push with `z_remap`: then a_z -> [-0.4, -0.35]), turns it into joint
///   targets by panda-gym's action law (end-effector target + IK; fingers), lets the backend run one
///   environment step, and computes the reward (-1 if d > threshold else 0) and success (d < threshold)
///   from the new state; d = ||achieved - goal|| with achieved = grasp point (Reach) or cube position.
///   `done` is reported on step H (the reference env never ends an episode itself; its TimeLimit does).
/// - Observation: ee position 3, ee velocity 3 (J(q) q-dot), [finger width 1 (Pick-And-Place)],
///   [cube position 3, Euler (pybullet convention) 3, linear velocity 3, angular velocity 3], [goal 3
///   if `goal_in_obs`]; positions (ee, cube, goal) multiplied by `obs_position_scale` (1 = the
///   reference). The action box is [-1, 1]^A.
/// Steps allocate nothing.
/// @tparam Backend models panda::PandaBackend (panda::PandaObjectBackend for tasks with a cube)
/// @tparam Definition panda::ReachDefinition, panda::PushDefinition or panda::PickAndPlaceDefinition
/// @throws ConfigError from the constructor for an invalid configuration
template <panda::PandaBackend Backend, class Definition>
  requires(!Definition::has_object || panda::PandaObjectBackend<Backend>)
class BasicPandaEnv {
 public:
  using Config = typename Definition::Config;
  using BackendConfig = typename Backend::Config;
  using Task = typename Definition::Task;

  explicit BasicPandaEnv(Config config = {}, BackendConfig backend = {})
      : config_(validated(config)), backend_(std::move(backend)) {
    low_ = Eigen::VectorXd::Constant(Definition::action_dim, -1.0);
    high_ = Eigen::VectorXd::Constant(Definition::action_dim, 1.0);
    obs_ = Eigen::VectorXd::Zero(observation_dim());
    backend_.reset(panda::neutral_arm(), Eigen::Vector2d::Zero());
    update_observation();
  }

  Index observation_dim() const { return panda::observation_dim<Definition>(config_); }
  Index action_dim() const { return Definition::action_dim; }
  Index episode_length() const { return config_.episode_length; }
  const Eigen::VectorXd& action_low() const { return low_; }
  const Eigen::VectorXd& action_high() const { return high_; }

  /// Applies the pending task and resets the scene (deterministic: no draw from `rng`).
  const Eigen::VectorXd& reset(Rng& /*rng*/) {
    task_ = pending_task_;
    backend_.reset(panda::neutral_arm(), Eigen::Vector2d::Zero());
    if constexpr (Definition::has_object) {
      backend_.reset_object(task_.object_start, Eigen::Quaterniond::Identity());
    }
    steps_ = 0;
    update_observation();
    return obs_;
  }

  /// One step. Throws std::invalid_argument (nothing changed) for a wrong size or a non-finite entry and
  /// std::logic_error after the episode's last step.
  StepResult step(const Eigen::VectorXd& action) {
    if (action.size() != Definition::action_dim) {
      throw std::invalid_argument(std::string(Definition::name) + "::step: action has size " +
                                  std::to_string(action.size()) + ", expected " + std::to_string(Definition::action_dim));
    }
    if (!action.allFinite()) {
      throw std::invalid_argument(std::string(Definition::name) + "::step: action contains a non-finite value (NaN or Inf)");
    }
    if (steps_ >= config_.episode_length) {
      throw std::logic_error(std::string(Definition::name) + "::step: the episode is over (step " + std::to_string(steps_) +
                             " of " + std::to_string(config_.episode_length) + "); call reset first");
    }
    Eigen::Matrix<double, Definition::action_dim, 1> a = action.cwiseMax(-1.0).cwiseMin(1.0);
    if constexpr (requires(const Config& c) { c.z_remap; }) {
      if (config_.z_remap) a(2) = panda::push_z_remap(a(2));
    }
    const panda::JointTargets targets =
        panda::action_to_targets(backend_.joint_positions(), ee_position_, finger_width(), a, Definition::block_gripper,
                                 config_.action);
    backend_.set_targets(targets);
    backend_.step();
    ++steps_;
    update_observation();
    const double d = distance_to_goal();
    StepResult result;
    result.reward = panda::sparse_reward(d, config_.distance_threshold);
    result.success = panda::is_success(d, config_.distance_threshold);
    result.done = steps_ >= config_.episode_length;
    return result;
  }

  const Eigen::VectorXd& observation() const { return obs_; }
  /// Stores the task; it becomes active at the next reset.
  void set_task(const Task& task) { pending_task_ = task; }

  /// The achieved goal: the grasp point (Reach) or the cube position (Push, Pick-And-Place).
  Eigen::Vector3d achieved_goal() const {
    if constexpr (Definition::has_object) {
      return Eigen::Vector3d(backend_.object_state().position);
    } else {
      return ee_position_;
    }
  }
  /// d = ||achieved - goal|| for the active task.
  double distance_to_goal() const { return (achieved_goal() - goal()).norm(); }
  /// The success test of the current state: d < distance_threshold.
  bool is_goal_state() const { return panda::is_success(distance_to_goal(), config_.distance_threshold); }

  /// The active goal.
  const Eigen::Vector3d& goal() const { return Definition::goal(task_); }
  /// The active task (set before the last reset).
  const Task& task() const { return task_; }
  /// Grasp point and its world linear velocity, from the backend's q and q-dot.
  const Eigen::Vector3d& ee_position() const { return ee_position_; }
  const Eigen::Vector3d& ee_velocity() const { return ee_velocity_; }
  /// Finger opening q_left + q_right.
  double finger_width() const { return backend_.finger_positions().sum(); }
  Index steps() const { return steps_; }
  const Config& config() const { return config_; }
  const Backend& backend() const { return backend_; }
  Backend& backend() { return backend_; }

 private:
  static Config validated(Config c) {
    const std::string where = std::string(Definition::name) + "::Config";
    panda::validate_task_config(c, where.c_str());
    return c;
  }

  void update_observation() {
    const panda::ArmFrames frames = panda::forward_kinematics(backend_.joint_positions());
    ee_position_ = frames.grasp_point;
    ee_velocity_ = panda::jacobian(frames).template topRows<3>() * backend_.joint_velocities();
    const double scale = config_.obs_position_scale;  // positions only; velocities, angles, width unscaled
    Index i = 0;
    obs_.segment<3>(i) = scale * ee_position_;
    obs_.segment<3>(i + 3) = ee_velocity_;
    i += 6;
    if constexpr (Definition::robot_obs_dim == 7) obs_(i++) = finger_width();
    if constexpr (Definition::has_object) {
      const panda::ObjectState& s = backend_.object_state();
      obs_.segment<3>(i) = scale * s.position;
      obs_.segment<3>(i + 3) = panda::euler_from_quaternion(s.orientation);
      obs_.segment<3>(i + 6) = s.linear_velocity;
      obs_.segment<3>(i + 9) = s.angular_velocity;
      i += 12;
    }
    if (config_.goal_in_obs) obs_.segment<3>(i) = scale * goal();
  }

  Config config_;
  Backend backend_;
  Eigen::VectorXd low_;
  Eigen::VectorXd high_;
  Eigen::VectorXd obs_;
  Eigen::Vector3d ee_position_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d ee_velocity_ = Eigen::Vector3d::Zero();
  Task task_{};
  Task pending_task_{};
  Index steps_ = 0;
};

/// The fixed, seeded task set of a Panda task: `num_tasks` tasks drawn in order by Definition::sample
/// (fixing the reference's draw from the global numpy stream), then the train/eval split by
/// permutation_split. Everything is a function of the Rng state at construction.
template <panda::PandaBackend Backend, class Definition>
  requires(!Definition::has_object || panda::PandaObjectBackend<Backend>)
class BasicPandaTasks {
 public:
  using Environment = BasicPandaEnv<Backend, Definition>;
  using Task = typename Definition::Task;
  /// Defaults are the reference's task counts (Reach 100 = 80/20; Push, Pick-And-Place 60 = 50/10).
  struct Config {
    Index num_tasks = Definition::default_num_tasks;  ///< size of the fixed task set
    Index num_train = Definition::default_num_train;  ///< training tasks (the first ids of the split permutation)
    Index num_eval = Definition::default_num_eval;    ///< evaluation tasks (the last ids); train + eval <= num_tasks
    typename Definition::Config env{};                ///< configuration of every environment
    typename Backend::Config backend{};               ///< configuration of every environment's backend
    /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("num_tasks", c.num_tasks);
      v("num_train", c.num_train);
      v("num_eval", c.num_eval);
      v("env", c.env);
      v("backend", c.backend);
    }
  };

  BasicPandaTasks(Config config, Rng& rng) : config_(validated(config)) {
    tasks_.reserve(std::size_t(config_.num_tasks));
    for (Index i = 0; i < config_.num_tasks; ++i) tasks_.push_back(Definition::sample(rng));
    split_ = permutation_split(config_.num_tasks, config_.num_train, config_.num_eval, rng);
  }

  Index num_tasks() const { return config_.num_tasks; }
  /// Task i, 0 <= i < num_tasks(); throws std::out_of_range otherwise.
  const Task& task(Index i) const {
    if (i < 0 || i >= config_.num_tasks) {
      throw std::out_of_range(std::string(Definition::name) + "Tasks::task: index " + std::to_string(i) + " not in [0, " +
                              std::to_string(config_.num_tasks) + ")");
    }
    return tasks_[std::size_t(i)];
  }
  const std::vector<Index>& train_tasks() const { return split_.train; }
  const std::vector<Index>& eval_tasks() const { return split_.eval; }
  /// A fresh environment with `config().env` and `config().backend` (task not yet set).
  Environment make_environment() const { return Environment(config_.env, config_.backend); }
  const Config& config() const { return config_; }

 private:
  static Config validated(Config c) {
    const std::string where = std::string(Definition::name) + "Tasks::Config";
    detail::require(c.num_tasks >= 1, where.c_str(), "num_tasks", "must be >= 1", c.num_tasks);
    detail::require(c.num_train >= 0, where.c_str(), "num_train", "must be >= 0", c.num_train);
    detail::require(c.num_eval >= 0, where.c_str(), "num_eval", "must be >= 0", c.num_eval);
    const std::string at_most = "must be <= num_tasks = " + std::to_string(c.num_tasks);
    detail::require(c.num_train + c.num_eval <= c.num_tasks, where.c_str(), "num_train + num_eval", at_most.c_str(),
                    c.num_train + c.num_eval);
    (void)Environment(c.env, c.backend);  // validates the environment and backend configs
    return c;
  }

  Config config_;
  std::vector<Task> tasks_;
  TaskSplit split_;
};

/// Panda-Reach on a backend (obs 9 with the goal, action 3).
template <panda::PandaBackend Backend>
using PandaReach = BasicPandaEnv<Backend, panda::ReachDefinition>;
template <panda::PandaBackend Backend>
using PandaReachTasks = BasicPandaTasks<Backend, panda::ReachDefinition>;
/// Panda-Push on a backend with a cube (obs 21 with the goal, action 3).
template <panda::PandaObjectBackend Backend>
using PandaPush = BasicPandaEnv<Backend, panda::PushDefinition>;
template <panda::PandaObjectBackend Backend>
using PandaPushTasks = BasicPandaTasks<Backend, panda::PushDefinition>;
/// Panda-Pick-And-Place on a backend with a cube (obs 22 with the goal, action 4).
template <panda::PandaObjectBackend Backend>
using PandaPickAndPlace = BasicPandaEnv<Backend, panda::PickAndPlaceDefinition>;
template <panda::PandaObjectBackend Backend>
using PandaPickAndPlaceTasks = BasicPandaTasks<Backend, panda::PickAndPlaceDefinition>;

}  // namespace simbelief
