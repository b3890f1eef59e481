// SPDX-License-Identifier: MIT
/// @file
/// @brief The Bullet Panda backends: BulletPandaBackend (arm and table, for Reach) and
/// BulletPandaObjectBackend (plus the 4 cm cube, for Push and Pick-And-Place), a btMultiBody arm built
/// from arm_table.hpp under pybullet-style position motors (docs/environments.md §3, §5, §7, §8).
///
/// Needs the `simbelief::bullet` CMake target (-DSIMBELIEF_WITH_BULLET=ON; Debian `libbullet-dev`,
/// pkg-config `bullet-float64`, i.e. Bullet 3.24 in double precision as pybullet builds it). Not part of
/// <simbelief/simbelief.hpp>, which stays dependency-free.
///
/// The scene (docs/environments.md §3, the Bullet prototype, and §5, panda-gym v3):
/// - `btMultiBodyDynamicsWorld` with `btMultiBodyConstraintSolver`, gravity -9.81, one environment step =
///   `substeps` (20) calls of `stepSimulation(substep_dt = 1/500 s, 0)`, `solver_iterations` (50) solver
///   iterations.
/// - The arm: a fixed-base btMultiBody at (-0.6, 0, 0) with 7 revolute links (joint frames, limits and
///   masses of arm_table.hpp; URDF conventions: rotParentToThis = Rx(-roll), axis local z, each link's
///   centre of mass at its joint frame, inertia of a solid cylinder), a fixed hand link (0.107 along
///   joint 7's z, yawed by -pi/4; mass 0.73) and two prismatic fingers (0.0584 along the hand z, axes +y
///   and -y, [0, 0.04] each, 0.015 kg).
/// - Colliders: **every link has one** (the collider pitfall of docs/environments.md §3: a motor or limit on a link without a
///   collider gets island id -1 and is silently never solved). Arm links: a sphere at the joint frame;
///   hand: a box; fingers: the 2 x 1.6 x 5.35 cm pads, inner face on the finger frame's y = 0 plane (so
///   the gap equals the opening), friction 1.0 and spinning friction 0.001. Links of the arm never
///   collide with each other (no self-collision).
/// - Motors: one `btMultiBodyJointMotor` per controlled joint (7 arm joints, 2 fingers) with
///   `setPositionTarget(q*, position_gain = 0.1)`, `setVelocityTarget(0, velocity_gain = 1)` and
///   `setMaxAppliedImpulse(F dt)`, F = panda-gym's force limits [87, 87, 87, 87, 12, 120, 120, 170, 170]:
///   Bullet's law, velocity target = kp (q* - q) / dt + kd (0 - v) + v = 0.1 (q* - q) / dt capped by the
///   impulse, which is pybullet's POSITION_CONTROL. Limits: `btMultiBodyJointLimitConstraint` per joint.
/// - Table: a static box of half extents (0.55, 0.35, 0.2) at (-0.3, 0, -0.2) (top at z = 0), a static
///   plane at z = -0.4, both with `scene_friction` (pybullet's default 0.5).
/// - Cube (BulletPandaObjectBackend only): a `btRigidBody` box of 4 cm, 1 kg, friction 0.5. Bullet
///   multiplies frictions: cube-table 0.25, pad-cube 0.5.
///
/// **Determinism and copies.** A Bullet world holds history beyond the simulated state (contact
/// manifolds with warm-start impulses, broadphase trees and pair order) and cannot be copied. The
/// backend therefore keeps the simulated state itself (joint positions and velocities, finger positions
/// and velocities, targets, cube pose and twist) and holds the Bullet world behind a pointer as a cache
/// that is rebuilt from that state: after every `reset` (so every episode starts from a fresh world and
/// its trajectory depends only on the reset state and the actions, not on earlier episodes) and in
/// every copy (copying is cheap; the copy builds its world at its first `step`). A copy made right after
/// a reset therefore continues bit-identically to the original; a copy made mid-episode continues from
/// the same state but without the original's contact warm-start, so the two may drift apart by solver
/// round-off. A moved-from backend is valid (it rebuilds its world at its next step).
#pragma once
#include <simbelief/adapters/bullet/bullet_world.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/env/panda/backend.hpp>

#include <array>
#include <cmath>
#include <memory>

namespace simbelief::panda {

/// The Panda arm on Bullet (see the file comment for the scene, the motors and the copy semantics).
/// @tparam WithCube false: arm and table (Reach; models PandaBackend); true: plus the cube (Push,
/// Pick-And-Place; models PandaObjectBackend).
/// @throws ConfigError from the constructor for an invalid configuration
template <bool WithCube>
class BasicBulletPandaBackend {
 public:
  using Config = BulletBackendConfig;
  static constexpr bool with_cube = WithCube;

  explicit BasicBulletPandaBackend(Config config = {}) : config_(validated(config)) {}
  BasicBulletPandaBackend(const BasicBulletPandaBackend& o) : config_(o.config_), state_(o.state_) {}
  BasicBulletPandaBackend& operator=(const BasicBulletPandaBackend& o) {
    if (this != &o) {
      config_ = o.config_;
      state_ = o.state_;
      world_.reset();
    }
    return *this;
  }
  BasicBulletPandaBackend(BasicBulletPandaBackend&&) noexcept = default;
  BasicBulletPandaBackend& operator=(BasicBulletPandaBackend&&) noexcept = default;
  ~BasicBulletPandaBackend() = default;

  /// Teleports the arm to q (clamped to the limits) and the fingers (clamped to [0, 0.04]), zero
  /// velocities, targets = that pose; the next step runs in a fresh Bullet world.
  void reset(const ArmVector& q, const Eigen::Vector2d& fingers) {
    state_.q = clamp_to_limits(q);
    state_.qd.setZero();
    state_.fingers = fingers.cwiseMax(finger_lower).cwiseMin(finger_upper);
    state_.finger_velocities.setZero();
    state_.targets = {state_.q, state_.fingers};
    world_.reset();
  }
  void set_targets(const JointTargets& t) { state_.targets = t; }
  /// One environment step: `substeps` Bullet steps of `substep_dt` under the position motors.
  void step() {
    bullet_detail::World& w = world();
    w.set_targets(state_.targets);
    w.step();
    w.read(state_, WithCube);
  }
  const ArmVector& joint_positions() const { return state_.q; }
  const ArmVector& joint_velocities() const { return state_.qd; }
  const Eigen::Vector2d& finger_positions() const { return state_.fingers; }
  const Eigen::Vector2d& finger_velocities() const { return state_.finger_velocities; }
  double step_duration() const { return double(config_.substeps) * config_.substep_dt; }
  const Config& config() const { return config_; }

  /// Places the cube (identity orientation in the tasks) and zeroes its velocities.
  void reset_object(const Eigen::Vector3d& position, const Eigen::Quaterniond& orientation)
    requires WithCube
  {
    state_.cube = {.position = position, .orientation = orientation.normalized()};
    world_.reset();
  }
  const ObjectState& object_state() const
    requires WithCube
  {
    return state_.cube;
  }

  /// The Bullet world (built from the current state if there is none yet). For tests and diagnostics:
  /// changing it directly bypasses the backend's state and is lost at the next reset or copy.
  bullet_detail::World& world() {
    if (!world_) world_ = std::make_unique<bullet_detail::World>(config_, WithCube, state_);
    return *world_;
  }

 private:
  static Config validated(Config c) {
    const char* where = "BulletPandaBackend::Config";
    using simbelief::detail::finite_positive;
    using simbelief::detail::require;
    require(c.substeps >= 1, where, "substeps", "must be >= 1", c.substeps);
    require(finite_positive(c.substep_dt), where, "substep_dt", "must be > 0 and finite", c.substep_dt);
    require(c.solver_iterations >= 1, where, "solver_iterations", "must be >= 1", c.solver_iterations);
    require(std::isfinite(c.gravity), where, "gravity", "must be finite", c.gravity);
    require(finite_positive(c.position_gain), where, "position_gain", "must be > 0 and finite", c.position_gain);
    require(std::isfinite(c.velocity_gain) && c.velocity_gain >= 0.0, where, "velocity_gain", "must be >= 0 and finite",
            c.velocity_gain);
    require(finite_positive(c.link_collider_radius), where, "link_collider_radius", "must be > 0 and finite",
            c.link_collider_radius);
    require(finite_positive(c.link_inertia_radius), where, "link_inertia_radius", "must be > 0 and finite",
            c.link_inertia_radius);
    require(finite_positive(c.link_inertia_length), where, "link_inertia_length", "must be > 0 and finite",
            c.link_inertia_length);
    for (double h : c.hand_half_extents) {
      require(finite_positive(h), where, "hand_half_extents", "must be > 0 and finite", h);
    }
    require(std::isfinite(c.hand_box_offset), where, "hand_box_offset", "must be finite", c.hand_box_offset);
    for (double d : {c.link_linear_damping, c.link_angular_damping, c.cube_linear_damping, c.cube_angular_damping}) {
      require(std::isfinite(d) && d >= 0.0 && d < 1.0, where, "damping", "must be in [0, 1)", d);
    }
    require(std::isfinite(c.scene_friction) && c.scene_friction >= 0.0, where, "scene_friction",
            "must be >= 0 and finite", c.scene_friction);
    require(std::isfinite(c.link_friction) && c.link_friction >= 0.0, where, "link_friction",
            "must be >= 0 and finite", c.link_friction);
    require(std::isfinite(c.collision_margin) && c.collision_margin >= 0.0 && c.collision_margin < cube_size / 4, where,
            "collision_margin", "must be in [0, 0.01)", c.collision_margin);
    return c;
  }

  Config config_;
  bullet_detail::State state_{};
  std::unique_ptr<bullet_detail::World> world_;
};

/// Arm and table (Panda-Reach).
using BulletPandaBackend = BasicBulletPandaBackend<false>;
/// Arm, table and the 4 cm cube (Panda-Push, Panda-Pick-And-Place).
using BulletPandaObjectBackend = BasicBulletPandaBackend<true>;

static_assert(PandaBackend<BulletPandaBackend>);
static_assert(!PandaObjectBackend<BulletPandaBackend>);
static_assert(PandaObjectBackend<BulletPandaObjectBackend>);

}  // namespace simbelief::panda
