// SPDX-License-Identifier: MIT
/// @file
/// @brief The three Panda task definitions as the reference implements them (docs/environments.md §6,
/// docs/algorithm.md §6.5): Reach, Push and Pick-And-Place. Task types, configurations, seeded sampling,
/// observation sizes, the sparse reward and the success test; engine-independent.
#pragma once
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/env/panda/action_law.hpp>
#include <simbelief/env/panda/arm_table.hpp>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <string>

namespace simbelief::panda {

/// The reference's sparse reward: -1 if d > threshold, else 0 (so d == threshold gives 0).
inline double sparse_reward(double distance, double threshold) { return distance > threshold ? -1.0 : 0.0; }
/// The reference's `is_success`: d < threshold, strict (so d == threshold is not a success).
inline bool is_success(double distance, double threshold) { return distance < threshold; }

/// pybullet's `getEulerFromQuaternion`: (roll, pitch, yaw) with R = Rz(yaw) Ry(pitch) Rx(roll).
inline Eigen::Vector3d euler_from_quaternion(const Eigen::Quaterniond& q) {
  const double x = q.x(), y = q.y(), z = q.z(), w = q.w();
  const double roll = std::atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y));
  const double pitch = std::asin(std::clamp(2.0 * (w * y - z * x), -1.0, 1.0));
  const double yaw = std::atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
  return Eigen::Vector3d(roll, pitch, yaw);
}

/// A task with a cube: the goal (target position) and the cube's start position (identity orientation).
struct ObjectTask {
  Eigen::Vector3d goal = Eigen::Vector3d::Zero();
  Eigen::Vector3d object_start = Eigen::Vector3d::Zero();
};

/// Panda-Reach: move the grasp point to a goal. Defaults are the reference's. (The three task configs
/// repeat their common fields rather than inherit them, so designated initializers work.)
struct ReachConfig {
  bool goal_in_obs = true;           ///< append the goal to the observation (the reference; false hides the task)
  double distance_threshold = 0.05;  ///< reward -1 if d > this else 0; success if d < this (m)
  Index episode_length = 50;         ///< H (the reference's TimeLimit); `done` is reported on step H
  ActionLawConfig action{};          ///< panda-gym's action law and its IK
  double obs_position_scale = 1.0;   ///< multiplies the positions (ee, cube, goal) in the observation; 1: the reference
  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, ReachConfig>
  friend void describe(V& v, Self& c) {
    v("goal_in_obs", c.goal_in_obs);
    v("distance_threshold", c.distance_threshold);
    v("episode_length", c.episode_length);
    v("action", c.action);
    v("obs_position_scale", c.obs_position_scale);
  }
};
/// Panda-Push: push the cube to a goal on the table, gripper closed. Defaults are the reference's.
struct PushConfig {
  bool goal_in_obs = true;           ///< append the goal to the observation (the reference)
  double distance_threshold = 0.05;  ///< reward -1 if d > this else 0; success if d < this (m)
  Index episode_length = 50;         ///< H; `done` is reported on step H
  ActionLawConfig action{};          ///< panda-gym's action law and its IK
  double obs_position_scale = 1.0;   ///< multiplies the positions (ee, cube, goal) in the observation; 1: the reference
  bool z_remap = true;  ///< the reference wrapper's a_z -> -0.4 + (a_z + 1) / 2 * 0.05 (always down); false: plain a_z
  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, PushConfig>
  friend void describe(V& v, Self& c) {
    v("goal_in_obs", c.goal_in_obs);
    v("distance_threshold", c.distance_threshold);
    v("episode_length", c.episode_length);
    v("action", c.action);
    v("obs_position_scale", c.obs_position_scale);
    v("z_remap", c.z_remap);
  }
};
/// Panda-Pick-And-Place: bring the cube to a goal that may be in the air; the 4th action moves the
/// fingers. Defaults are the reference's.
struct PickAndPlaceConfig {
  bool goal_in_obs = true;           ///< append the goal to the observation (the reference)
  double distance_threshold = 0.05;  ///< reward -1 if d > this else 0; success if d < this (m)
  Index episode_length = 50;         ///< H; `done` is reported on step H
  ActionLawConfig action{};          ///< panda-gym's action law and its IK
  double obs_position_scale = 1.0;   ///< multiplies the positions (ee, cube, goal) in the observation; 1: the reference
  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, PickAndPlaceConfig>
  friend void describe(V& v, Self& c) {
    v("goal_in_obs", c.goal_in_obs);
    v("distance_threshold", c.distance_threshold);
    v("episode_length", c.episode_length);
    v("action", c.action);
    v("obs_position_scale", c.obs_position_scale);
  }
};

/// Throws ConfigError naming the field unless the fields all task configs share are usable.
template <class Config>
void validate_task_config(const Config& c, const char* where) {
  simbelief::detail::require(simbelief::detail::finite_positive(c.distance_threshold), where, "distance_threshold",
                             "must be > 0 and finite", c.distance_threshold);
  simbelief::detail::require(c.episode_length >= 1, where, "episode_length", "must be >= 1", c.episode_length);
  simbelief::detail::require(simbelief::detail::finite_positive(c.obs_position_scale), where, "obs_position_scale",
                             "must be > 0 and finite", c.obs_position_scale);
  validate(c.action, (std::string(where) + ".action").c_str());
}

/// Panda-Reach (panda_reach.py): goal ~ U([-0.15, 0.15]^2 x [0, 0.3]); obs = ee pos 3, ee vel 3, goal 3.
struct ReachDefinition {
  using Task = Eigen::Vector3d;  ///< the goal
  using Config = ReachConfig;
  static constexpr const char* name = "PandaReach";
  static constexpr bool has_object = false;
  static constexpr bool block_gripper = true;
  static constexpr Index action_dim = 3;
  static constexpr Index robot_obs_dim = 6;   ///< ee position, ee velocity
  static constexpr Index object_obs_dim = 0;
  static constexpr Index default_num_tasks = 100, default_num_train = 80, default_num_eval = 20;
  static constexpr double goal_range_xy = 0.15;  ///< goal x, y ~ U(-0.15, 0.15)
  static constexpr double goal_range_z = 0.3;    ///< goal z ~ U(0, 0.3)

  static const Eigen::Vector3d& goal(const Task& t) { return t; }
  /// Three uniform draws: x, y, z.
  static Task sample(Rng& rng) {
    const double x = uniform(rng, -goal_range_xy, goal_range_xy);
    const double y = uniform(rng, -goal_range_xy, goal_range_xy);
    const double z = uniform(rng, 0.0, goal_range_z);
    return Task(x, y, z);
  }
};

/// Panda-Push (panda_push.py): goal and cube start = (0, 0, 0.02) + U([-0.1, 0.1]^2 x {0}), both redrawn
/// until ||goal - cube|| >= 0.15. obs = ee 6, cube pos 3, Euler 3, lin vel 3, ang vel 3, goal 3.
struct PushDefinition {
  using Task = ObjectTask;
  using Config = PushConfig;
  static constexpr const char* name = "PandaPush";
  static constexpr bool has_object = true;
  static constexpr bool block_gripper = true;
  static constexpr Index action_dim = 3;
  static constexpr Index robot_obs_dim = 6;
  static constexpr Index object_obs_dim = 12;
  static constexpr Index default_num_tasks = 60, default_num_train = 50, default_num_eval = 10;
  static constexpr double range_xy = 0.1;        ///< goal and cube x, y ~ U(-0.1, 0.1)
  static constexpr double min_distance = 0.15;   ///< redraw both until they are at least this far apart

  static const Eigen::Vector3d& goal(const Task& t) { return t.goal; }
  /// Per attempt four uniform draws (goal x, y, cube x, y); attempts repeat until the distance holds.
  static Task sample(Rng& rng) {
    for (;;) {
      Task t;
      t.goal = Eigen::Vector3d(uniform(rng, -range_xy, range_xy), uniform(rng, -range_xy, range_xy), cube_size / 2);
      t.object_start = Eigen::Vector3d(uniform(rng, -range_xy, range_xy), uniform(rng, -range_xy, range_xy), cube_size / 2);
      if ((t.goal - t.object_start).norm() >= min_distance) return t;
    }
  }
};

/// Panda-Pick-And-Place (panda_pick_and_place.py): goal = (0, 0, 0.02) + U([-0.1, 0.1]^2 x [0, 0.1]) with
/// the z noise zeroed with probability 0.3; cube start as in Push; redrawn until the distance is >= 0.05.
/// obs = ee 6, finger width 1, cube 12, goal 3. Action 4 (the 4th changes the finger width).
struct PickAndPlaceDefinition {
  using Task = ObjectTask;
  using Config = PickAndPlaceConfig;
  static constexpr const char* name = "PandaPickAndPlace";
  static constexpr bool has_object = true;
  static constexpr bool block_gripper = false;
  static constexpr Index action_dim = 4;
  static constexpr Index robot_obs_dim = 7;   ///< ee position, ee velocity, finger width
  static constexpr Index object_obs_dim = 12;
  static constexpr Index default_num_tasks = 60, default_num_train = 50, default_num_eval = 10;
  static constexpr double range_xy = 0.1;
  static constexpr double goal_range_z = 0.1;      ///< goal z noise ~ U(0, 0.1) ...
  static constexpr double on_table_probability = 0.3;  ///< ... set to 0 with this probability
  static constexpr double min_distance = 0.05;

  static const Eigen::Vector3d& goal(const Task& t) { return t.goal; }
  /// Per attempt six draws: goal x, y, z noise, the on-table coin, cube x, y.
  static Task sample(Rng& rng) {
    for (;;) {
      Task t;
      const double gx = uniform(rng, -range_xy, range_xy);
      const double gy = uniform(rng, -range_xy, range_xy);
      double gz = uniform(rng, 0.0, goal_range_z);
      if (uniform01(rng) < on_table_probability) gz = 0.0;
      t.goal = Eigen::Vector3d(gx, gy, cube_size / 2 + gz);
      t.object_start = Eigen::Vector3d(uniform(rng, -range_xy, range_xy), uniform(rng, -range_xy, range_xy), cube_size / 2);
      if ((t.goal - t.object_start).norm() >= min_distance) return t;
    }
  }
};

/// Observation size of a task: robot part, object part, and the goal if `goal_in_obs`.
template <class Definition>
Index observation_dim(const typename Definition::Config& c) {
  return Definition::robot_obs_dim + Definition::object_obs_dim + (c.goal_in_obs ? 3 : 0);
}

/// The scripted Reach policy used by the tests, benchmark and example: a = clip((goal - ee) / ee_step, -1, 1),
/// i.e. command the whole remaining displacement, at most one full step per axis.
inline Eigen::Vector3d scripted_reach_action(const Eigen::Vector3d& ee, const Eigen::Vector3d& goal, double ee_step = 0.05) {
  return ((goal - ee) / ee_step).cwiseMax(-1.0).cwiseMin(1.0);
}

}  // namespace simbelief::panda
