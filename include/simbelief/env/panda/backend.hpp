// SPDX-License-Identifier: MIT
/// @file
/// @brief The plug-in point under the Panda tasks: the PandaBackend and PandaObjectBackend concepts
/// (what a physics engine must provide), and ObjectState.
///
/// The task layer (panda_reach.hpp, panda_push.hpp, panda_pick_and_place.hpp) owns everything
/// engine-independent: kinematics, IK, the action law, sampling, observations, reward and success.
/// A backend only simulates: it teleports the robot (and the cube) on reset, tracks joint position
/// targets for one environment step (panda-gym: 20 substeps of 1/500 s), and reports joint positions,
/// joint velocities and the cube's state. These concepts sit here rather than in core/concepts.hpp
/// because they are specific to the Panda family and use its fixed-size types.
#pragma once
#include <simbelief/env/panda/kinematics.hpp>

#include <Eigen/Geometry>
#include <concepts>

namespace simbelief::panda {

/// Joint position targets for one environment step: 7 arm joints and the two fingers (each in
/// [finger_lower, finger_upper]).
struct JointTargets {
  ArmVector arm = ArmVector::Zero();
  Eigen::Vector2d fingers = Eigen::Vector2d::Zero();
};

/// The cube's state in world coordinates.
struct ObjectState {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d linear_velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();
};

/// A simulated Panda arm with two fingers.
///
/// Syntactic: `Config`, constructor from `Config`, copyable (an environment is copied by value), and
/// - `reset(q, fingers)`: teleport the arm to q and the fingers to (left, right), velocities zero;
/// - `set_targets(targets)`: joint position targets for the next `step`;
/// - `step()`: advance one environment step (panda-gym: 20 substeps of 1/500 s under position motors);
/// - `joint_positions()`, `joint_velocities()` (arm, rad and rad/s), `finger_positions()` (m);
/// - `step_duration()`: simulated seconds per `step` (0.04 for panda-gym).
/// Semantic: deterministic (equal calls give equal results, no hidden randomness); joint positions stay
/// within the table's limits; the end-effector position and velocity are derived by the task layer
/// from q and q-dot with this folder's kinematics, so a backend must build its arm from arm_table.hpp.
/// Models: KinematicPandaBackend.
template <class B>
concept PandaBackend = std::copyable<B> && requires { typename B::Config; } &&
    std::constructible_from<B, typename B::Config> &&
    requires(B b, const B cb, const ArmVector& q, const Eigen::Vector2d& fingers, const JointTargets& t) {
      b.reset(q, fingers);
      b.set_targets(t);
      b.step();
      { cb.joint_positions() } -> std::convertible_to<const ArmVector&>;
      { cb.joint_velocities() } -> std::convertible_to<const ArmVector&>;
      { cb.finger_positions() } -> std::convertible_to<const Eigen::Vector2d&>;
      { cb.step_duration() } -> std::convertible_to<double>;
    };

/// A PandaBackend with the 4 cm cube of Push and Pick-And-Place (and its table).
///
/// - `reset_object(position, orientation)`: place the cube, zero its velocities (the reference's
///   `set_base_pose`; whether pybullet zeroes the velocity is unverified, so it is explicit here);
/// - `object_state()`: position, orientation and linear and angular velocity, world frame.
/// Models: none in the core (the Bullet and MuJoCo backends, when built).
template <class B>
concept PandaObjectBackend = PandaBackend<B> &&
    requires(B b, const B cb, const Eigen::Vector3d& p, const Eigen::Quaterniond& o) {
      b.reset_object(p, o);
      { cb.object_state() } -> std::convertible_to<const ObjectState&>;
    };

}  // namespace simbelief::panda
