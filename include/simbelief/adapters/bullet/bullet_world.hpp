// SPDX-License-Identifier: MIT
/// @file
/// @brief The Bullet side of the Panda backends (adapters/bullet/panda_backend.hpp): BulletBackendConfig
/// and bullet_detail::World, the btMultiBody arm, the table and the cube of one Bullet world, built from
/// a simulated state (see panda_backend.hpp's file comment for the scene, the motors and the copy semantics).
#pragma once
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/env/panda/arm_table.hpp>
#include <simbelief/env/panda/backend.hpp>
#include <simbelief/env/panda/kinematics.hpp>

#include <BulletCollision/BroadphaseCollision/btDbvtBroadphase.h>
#include <BulletCollision/CollisionDispatch/btCollisionDispatcher.h>
#include <BulletCollision/CollisionDispatch/btDefaultCollisionConfiguration.h>
#include <BulletCollision/CollisionShapes/btBoxShape.h>
#include <BulletCollision/CollisionShapes/btCompoundShape.h>
#include <BulletCollision/CollisionShapes/btSphereShape.h>
#include <BulletCollision/CollisionShapes/btStaticPlaneShape.h>
#include <BulletDynamics/Dynamics/btRigidBody.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointMotor.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>

#include <array>
#include <cmath>
#include <memory>
#include <vector>

#ifndef BT_USE_DOUBLE_PRECISION
#error "simbelief's Bullet backend needs Bullet's double-precision build: link simbelief::bullet (pkg-config bullet-float64)"
#endif

namespace simbelief::panda {

/// Configuration of the Bullet Panda backends. Defaults are the Bullet prototype's (docs/environments.md §3):
/// panda-gym's step, pybullet's motor gains and its believed 50 solver iterations. The arm's and the
/// cube's physical facts (frames, limits, masses, forces, frictions, sizes) are those of arm_table.hpp.
struct BulletBackendConfig {
  Index substeps = substeps_per_step;     ///< stepSimulation calls per environment step (20)
  double substep_dt = panda::substep_dt;  ///< seconds per substep (1/500)
  Index solver_iterations = 50;           ///< constraint solver iterations (20 is the measured minimum for a stable grasp)
  double gravity = panda::gravity_z;      ///< world z gravity (m/s^2)
  double position_gain = 0.1;             ///< motor kp (pybullet POSITION_CONTROL's positionGain)
  double velocity_gain = 1.0;             ///< motor kd (pybullet's velocityGain)
  bool joint_limits = true;               ///< a btMultiBodyJointLimitConstraint on every joint
  double link_collider_radius = 0.04;     ///< the sphere collider of each arm link (m), at its joint frame
  double link_inertia_radius = 0.06;      ///< link inertias: solid cylinders of this radius (m) ...
  double link_inertia_length = 0.15;      ///< ... and this length along the joint axis (m)
  std::array<double, 3> hand_half_extents{0.03, 0.1, 0.028};  ///< hand box collider, hand frame (m)
  double hand_box_offset = 0.028;         ///< hand box centre along the hand z axis (m); its bottom stays above the finger frames
  double link_linear_damping = 0.04;      ///< btMultiBody's (and pybullet's) default link damping
  double link_angular_damping = 0.04;
  double cube_linear_damping = 0.04;      ///< the cube's velocity damping (pybullet's default for bodies)
  double cube_angular_damping = 0.04;
  double scene_friction = 0.5;            ///< lateral friction of the table and the plane (pybullet's default)
  double link_friction = 0.5;             ///< lateral friction of the arm links and the hand (the pads: finger_lateral_friction, 1.0)
  double collision_margin = 0.001;        ///< margin of the box shapes (pybullet's URDF default; Bullet's own 0.04 exceeds half the cube)
};

namespace bullet_detail {
// Collision groups: the arm, the static scene (table, plane), the cube.
inline constexpr int arm_group = 1 << 6;
inline constexpr int scene_group = 1 << 7;
inline constexpr int cube_group = 1 << 8;
// Link indices of the multibody: 0..6 arm joints, 7 the hand (fixed), 8 and 9 the fingers.
inline constexpr int hand_link = arm_dof;
inline constexpr int left_finger_link = arm_dof + 1;
inline constexpr int right_finger_link = arm_dof + 2;
inline constexpr int num_links = arm_dof + 3;
inline constexpr int num_motors = arm_dof + 2;

inline btVector3 bt(const std::array<double, 3>& v) { return btVector3(v[0], v[1], v[2]); }
inline btVector3 bt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }
inline Eigen::Vector3d eig(const btVector3& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }
// Diagonal inertia of a solid box with these full sizes.
inline btVector3 box_inertia(double m, double x, double y, double z) {
  return btVector3(m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12);
}

// The simulated state the backend owns; the Bullet world is rebuilt from it.
struct State {
  ArmVector q = neutral_arm();
  ArmVector qd = ArmVector::Zero();
  Eigen::Vector2d fingers = Eigen::Vector2d::Zero();
  Eigen::Vector2d finger_velocities = Eigen::Vector2d::Zero();
  JointTargets targets{neutral_arm(), Eigen::Vector2d::Zero()};
  ObjectState cube{.position = {0.0, 0.0, cube_size / 2}};
};

// One Bullet world: the scene, the arm, its motors and limits and (optionally) the cube. Owns every
// Bullet object; not copyable (see the file comment).
class World {
 public:
  World(const BulletBackendConfig& c, bool with_cube, const State& s) : config_(c) {
    world_.setGravity(btVector3(0, 0, c.gravity));
    world_.getSolverInfo().m_numIterations = int(c.solver_iterations);
    add_scene();
    add_arm(s);
    if (with_cube) add_cube(s.cube);
  }
  World(const World&) = delete;
  World& operator=(const World&) = delete;
  ~World() {
    for (auto& m : motors_) world_.removeMultiBodyConstraint(m.get());
    for (auto& l : limits_) world_.removeMultiBodyConstraint(l.get());
    if (cube_) world_.removeRigidBody(cube_.get());
    for (auto& col : colliders_) world_.removeCollisionObject(col.get());
    world_.removeMultiBody(arm_.get());
    for (auto& b : statics_) world_.removeRigidBody(b.get());
  }

  void set_targets(const JointTargets& t) {
    for (int i = 0; i < num_motors; ++i) {
      const double target = i < arm_dof ? t.arm(i) : t.fingers(i - arm_dof);
      motors_[std::size_t(i)]->setPositionTarget(target, config_.position_gain);
      motors_[std::size_t(i)]->setVelocityTarget(0.0, config_.velocity_gain);
    }
  }
  void step() {
    for (Index k = 0; k < config_.substeps; ++k) world_.stepSimulation(config_.substep_dt, 0, config_.substep_dt);
  }
  void read(State& s, bool with_cube) const {
    for (int i = 0; i < arm_dof; ++i) {
      s.q(i) = arm_->getJointPos(i);
      s.qd(i) = arm_->getJointVel(i);
    }
    s.fingers = Eigen::Vector2d(arm_->getJointPos(left_finger_link), arm_->getJointPos(right_finger_link));
    s.finger_velocities = Eigen::Vector2d(arm_->getJointVel(left_finger_link), arm_->getJointVel(right_finger_link));
    if (with_cube) {
      const btTransform& tr = cube_->getCenterOfMassTransform();
      s.cube.position = eig(tr.getOrigin());
      const btQuaternion r = tr.getRotation();
      s.cube.orientation = Eigen::Quaterniond(r.w(), r.x(), r.y(), r.z());
      s.cube.linear_velocity = eig(cube_->getLinearVelocity());
      s.cube.angular_velocity = eig(cube_->getAngularVelocity());
    }
  }
  /// World position of a point given in a link's frame (link = -1: the base).
  Eigen::Vector3d link_point(int link, const Eigen::Vector3d& local) const {
    return eig(arm_->localPosToWorld(link, bt(local)));
  }
  /// The motor's impulse in the last substep (N s or N m s).
  double motor_impulse(int i) const { return motors_[std::size_t(i)]->getAppliedImpulse(0); }
  const btMultiBody& arm() const { return *arm_; }
  const btMultiBodyDynamicsWorld& world() const { return world_; }

 private:
  btRigidBody& add_static(btCollisionShape* shape, const btVector3& position) {
    btRigidBody::btRigidBodyConstructionInfo info(0.0, nullptr, shape);
    info.m_startWorldTransform.setIdentity();
    info.m_startWorldTransform.setOrigin(position);
    info.m_friction = config_.scene_friction;
    statics_.push_back(std::make_unique<btRigidBody>(info));
    world_.addRigidBody(statics_.back().get(), scene_group, arm_group | cube_group);
    return *statics_.back();
  }
  btBoxShape* box(const btVector3& half_extents) {
    auto shape = std::make_unique<btBoxShape>(half_extents);
    shape->setMargin(config_.collision_margin);
    btBoxShape* raw = shape.get();
    shapes_.push_back(std::move(shape));
    return raw;
  }
  btCollisionShape* keep(std::unique_ptr<btCollisionShape> shape) {
    shapes_.push_back(std::move(shape));
    return shapes_.back().get();
  }
  // A compound shape holding one box at `offset` (in the link frame).
  btCollisionShape* offset_box(const btVector3& half_extents, const btVector3& offset) {
    btBoxShape* child = box(half_extents);
    auto compound = std::make_unique<btCompoundShape>(false, 1);
    btTransform local;
    local.setIdentity();
    local.setOrigin(offset);
    compound->addChildShape(local, child);
    return keep(std::move(compound));
  }

  void add_scene() {
    add_static(box(bt(table_half_extents)), bt(table_center));
    add_static(keep(std::make_unique<btStaticPlaneShape>(btVector3(0, 0, 1), plane_z)), btVector3(0, 0, 0));
  }

  void add_arm(const State& s) {
    const BulletBackendConfig& c = config_;
    arm_ = std::make_unique<btMultiBody>(num_links, 0.0, btVector3(0, 0, 0), true, false);
    btTransform base;
    base.setIdentity();
    base.setOrigin(bt(base_position));
    arm_->setBaseWorldTransform(base);
    const double r = c.link_inertia_radius, len = c.link_inertia_length;
    for (int i = 0; i < arm_dof; ++i) {
      const JointSpec& j = joints[std::size_t(i)];
      const double m = j.link_mass;
      const btVector3 inertia(m * (3 * r * r + len * len) / 12, m * (3 * r * r + len * len) / 12, m * r * r / 2);
      arm_->setupRevolute(i, m, inertia, i - 1, btQuaternion(btVector3(1, 0, 0), -j.roll), btVector3(0, 0, 1),
                          bt(j.origin), btVector3(0, 0, 0), false);
    }
    const btVector3 hand_full(2 * c.hand_half_extents[0], 2 * c.hand_half_extents[1], 2 * c.hand_half_extents[2]);
    arm_->setupFixed(hand_link, hand_mass, box_inertia(hand_mass, hand_full.x(), hand_full.y(), hand_full.z()),
                     arm_dof - 1, btQuaternion(btVector3(0, 0, 1), -hand_yaw), btVector3(0, 0, flange_offset),
                     btVector3(0, 0, 0));
    const btVector3 pad_inertia = box_inertia(finger_mass, pad_size[0], pad_size[1], pad_size[2]);
    arm_->setupPrismatic(left_finger_link, finger_mass, pad_inertia, hand_link, btQuaternion::getIdentity(),
                         bt(left_finger_axis), btVector3(0, 0, finger_offset), btVector3(0, 0, 0), false);
    arm_->setupPrismatic(right_finger_link, finger_mass, pad_inertia, hand_link, btQuaternion::getIdentity(),
                         bt(right_finger_axis), btVector3(0, 0, finger_offset), btVector3(0, 0, 0), false);
    arm_->finalizeMultiDof();
    arm_->setCanSleep(false);
    arm_->setHasSelfCollision(false);
    arm_->setLinearDamping(c.link_linear_damping);
    arm_->setAngularDamping(c.link_angular_damping);
    for (int i = 0; i < arm_dof; ++i) {
      arm_->setJointPos(i, s.q(i));
      arm_->setJointVel(i, s.qd(i));
    }
    for (int f = 0; f < 2; ++f) {
      arm_->setJointPos(left_finger_link + f, s.fingers(f));
      arm_->setJointVel(left_finger_link + f, s.finger_velocities(f));
    }
    world_.addMultiBody(arm_.get());

    // Colliders: a sphere per arm link, the hand box, the pads (inner face on the finger frame's y = 0).
    btCollisionShape* sphere = keep(std::make_unique<btSphereShape>(c.link_collider_radius));
    btCollisionShape* hand = offset_box(bt(c.hand_half_extents), btVector3(0, 0, c.hand_box_offset));
    const btVector3 pad_half(pad_size[0] / 2, pad_size[1] / 2, pad_size[2] / 2);
    btCollisionShape* left_pad = offset_box(pad_half, btVector3(0, pad_size[1] / 2, pad_center_offset));
    btCollisionShape* right_pad = offset_box(pad_half, btVector3(0, -pad_size[1] / 2, pad_center_offset));
    for (int i = 0; i < num_links; ++i) {
      auto col = std::make_unique<btMultiBodyLinkCollider>(arm_.get(), i);
      col->setCollisionShape(i < arm_dof ? sphere : i == hand_link ? hand : i == left_finger_link ? left_pad : right_pad);
      if (i == left_finger_link || i == right_finger_link) {
        col->setFriction(finger_lateral_friction);
        col->setSpinningFriction(finger_spinning_friction);
      } else {
        col->setFriction(c.link_friction);
      }
      world_.addCollisionObject(col.get(), arm_group, scene_group | cube_group);
      arm_->getLink(i).m_collider = col.get();
      colliders_.push_back(std::move(col));
    }
    btAlignedObjectArray<btQuaternion> scratch_q;
    btAlignedObjectArray<btVector3> scratch_m;
    arm_->forwardKinematics(scratch_q, scratch_m);
    arm_->updateCollisionObjectWorldTransforms(scratch_q, scratch_m);

    // Motors (pybullet POSITION_CONTROL) and limits on the 7 arm joints and the 2 fingers.
    for (int i = 0; i < num_motors; ++i) {
      const int link = i < arm_dof ? i : left_finger_link + (i - arm_dof);
      const double impulse = max_forces[std::size_t(i)] * c.substep_dt;
      auto motor = std::make_unique<btMultiBodyJointMotor>(arm_.get(), link, 0.0, impulse);
      const double target = i < arm_dof ? s.targets.arm(i) : s.targets.fingers(i - arm_dof);
      motor->setPositionTarget(target, c.position_gain);
      motor->setVelocityTarget(0.0, c.velocity_gain);
      motor->setMaxAppliedImpulse(impulse);
      world_.addMultiBodyConstraint(motor.get());
      motors_.push_back(std::move(motor));
      if (c.joint_limits) {
        const double lo = i < arm_dof ? joints[std::size_t(i)].lower : finger_lower;
        const double hi = i < arm_dof ? joints[std::size_t(i)].upper : finger_upper;
        auto limit = std::make_unique<btMultiBodyJointLimitConstraint>(arm_.get(), link, lo, hi);
        world_.addMultiBodyConstraint(limit.get());
        limits_.push_back(std::move(limit));
      }
    }
  }

  void add_cube(const ObjectState& s) {
    btBoxShape* shape = box(btVector3(cube_size / 2, cube_size / 2, cube_size / 2));
    btVector3 inertia(0, 0, 0);
    shape->calculateLocalInertia(cube_mass, inertia);
    btRigidBody::btRigidBodyConstructionInfo info(cube_mass, nullptr, shape, inertia);
    info.m_startWorldTransform.setOrigin(bt(s.position));
    info.m_startWorldTransform.setRotation(
        btQuaternion(s.orientation.x(), s.orientation.y(), s.orientation.z(), s.orientation.w()));
    info.m_friction = cube_friction;
    info.m_linearDamping = config_.cube_linear_damping;
    info.m_angularDamping = config_.cube_angular_damping;
    cube_ = std::make_unique<btRigidBody>(info);
    cube_->setLinearVelocity(bt(s.linear_velocity));
    cube_->setAngularVelocity(bt(s.angular_velocity));
    cube_->setActivationState(DISABLE_DEACTIVATION);
    world_.addRigidBody(cube_.get(), cube_group, arm_group | scene_group | cube_group);
  }

  BulletBackendConfig config_;
  btDefaultCollisionConfiguration collision_config_;
  btCollisionDispatcher dispatcher_{&collision_config_};
  btDbvtBroadphase broadphase_;
  btMultiBodyConstraintSolver solver_;
  btMultiBodyDynamicsWorld world_{&dispatcher_, &broadphase_, &solver_, &collision_config_};
  std::vector<std::unique_ptr<btCollisionShape>> shapes_;
  std::vector<std::unique_ptr<btRigidBody>> statics_;
  std::unique_ptr<btMultiBody> arm_;
  std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders_;
  std::vector<std::unique_ptr<btMultiBodyJointMotor>> motors_;
  std::vector<std::unique_ptr<btMultiBodyJointLimitConstraint>> limits_;
  std::unique_ptr<btRigidBody> cube_;
};
}  // namespace bullet_detail

}  // namespace simbelief::panda
