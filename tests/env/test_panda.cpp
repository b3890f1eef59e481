// SPDX-License-Identifier: MIT
// The Panda layer (env/panda/): arm table, FK, Jacobian, DLS IK, panda-gym's action law, the three task
// definitions, the kinematic backend and KinematicPandaReach (docs/environments.md §3-§7, docs/algorithm.md §6.5).
#include <doctest/doctest.h>
#include <simbelief/env/bamdp_wrapper.hpp>
#include <simbelief/env/panda/kinematic_reach.hpp>
#include <simbelief/env/panda/panda_env.hpp>
#include <simbelief/training/meta_trainer.hpp>

#include "config_error_check.hpp"
#include "support/allocation_counter.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <set>
#include <stdexcept>
#include <vector>

namespace sb = simbelief;
namespace pa = simbelief::panda;
using sb::test::config_error_message;
using sb::test::contains;

namespace panda_test {
// A test-only object backend: the kinematic arm plus a cube that stays where it is put. It exists to
// check the Push and Pick-And-Place observation layouts, the z remap, reward and success; it is not
// a physics model.
class StaticCubeBackend {
 public:
  using Config = pa::KinematicBackendConfig;
  explicit StaticCubeBackend(Config c = {}) : arm_(c) {}
  void reset(const pa::ArmVector& q, const Eigen::Vector2d& f) { arm_.reset(q, f); }
  void set_targets(const pa::JointTargets& t) { arm_.set_targets(t); }
  void step() { arm_.step(); }
  const pa::ArmVector& joint_positions() const { return arm_.joint_positions(); }
  const pa::ArmVector& joint_velocities() const { return arm_.joint_velocities(); }
  const Eigen::Vector2d& finger_positions() const { return arm_.finger_positions(); }
  double step_duration() const { return arm_.step_duration(); }
  void reset_object(const Eigen::Vector3d& p, const Eigen::Quaterniond& o) {
    cube_ = {};
    cube_.position = p;
    cube_.orientation = o;
  }
  const pa::ObjectState& object_state() const { return cube_; }
  pa::ObjectState& cube() { return cube_; }

 private:
  pa::KinematicPandaBackend arm_;
  pa::ObjectState cube_;
};
static_assert(pa::PandaObjectBackend<StaticCubeBackend>);

using Reach = sb::KinematicPandaReach;
using Push = sb::PandaPush<StaticCubeBackend>;
using PickAndPlace = sb::PandaPickAndPlace<StaticCubeBackend>;

Eigen::VectorXd vec(std::initializer_list<double> v) {
  Eigen::VectorXd out(static_cast<sb::Index>(v.size()));
  sb::Index i = 0;
  for (double x : v) out(i++) = x;
  return out;
}

pa::ArmVector random_arm(sb::Rng& rng, double margin = 0.2) {
  pa::ArmVector q;
  for (int i = 0; i < pa::arm_dof; ++i) {
    q(i) = sb::uniform(rng, pa::joints[std::size_t(i)].lower + margin, pa::joints[std::size_t(i)].upper - margin);
  }
  return q;
}

// Runs the scripted Reach policy for one episode; returns whether the last step was a success.
bool scripted_reach_episode(Reach& env, const Eigen::Vector3d& goal, sb::Rng& rng) {
  env.set_task(goal);
  env.reset(rng);
  sb::StepResult r;
  Eigen::VectorXd a(3);
  for (sb::Index t = 0; t < env.episode_length(); ++t) {
    a = pa::scripted_reach_action(env.ee_position(), env.goal());
    r = env.step(a);
  }
  return r.success && r.done;
}
}  // namespace panda_test
using namespace panda_test;

TEST_CASE("Panda table: seven joints, limits ordered, neutral inside, forces match the joint entries") {
  CHECK(pa::joints.size() == 7);
  const pa::ArmVector q = pa::neutral_arm();
  for (int i = 0; i < pa::arm_dof; ++i) {
    const pa::JointSpec& j = pa::joints[std::size_t(i)];
    CHECK(j.lower < j.upper);
    CHECK(q(i) >= j.lower);
    CHECK(q(i) <= j.upper);
    CHECK(pa::max_forces[std::size_t(i)] == j.max_force);
  }
  CHECK(pa::max_forces[7] == pa::finger_max_force);
  CHECK(pa::max_forces[8] == pa::finger_max_force);
  CHECK(pa::joints[3].upper == -0.0698);  // joint 4 never straightens fully
  CHECK(pa::substeps_per_step * pa::substep_dt == doctest::Approx(0.04).epsilon(1e-15));
  CHECK(pa::table_center[2] + pa::table_half_extents[2] == 0.0);  // the table top is z = 0
}

TEST_CASE("Panda FK: the neutral grasp point is (0.0384, 0, 0.1974) with the hand pointing down") {
  const pa::ArmFrames f = pa::forward_kinematics(pa::neutral_arm());
  CHECK(std::abs(f.grasp_point.x() - 0.0384) < 1e-4);
  CHECK(std::abs(f.grasp_point.y() - 0.0) < 1e-4);
  CHECK(std::abs(f.grasp_point.z() - 0.1974) < 1e-4);
  CHECK((f.hand_rotation.col(2) - Eigen::Vector3d(0, 0, -1)).norm() < 1e-12);
  CHECK((f.hand_rotation * f.hand_rotation.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-12);
}

TEST_CASE("Panda FK: hand-checked zero pose") {
  // q = 0: the chain rises 0.333 + 0.316 + 0.384 = 1.033, then points down by 0.107 (flange) + 0.105
  // (grasp) = 0.212; x = -0.6 + 0.0825 - 0.0825 + 0.088 = -0.512. Joint 7's frame is Rx(pi), so the
  // hand is Rx(pi) Rz(-pi/4).
  const pa::ArmFrames f = pa::forward_kinematics(pa::ArmVector::Zero());
  CHECK((f.grasp_point - Eigen::Vector3d(-0.512, 0.0, 0.821)).norm() < 1e-12);
  CHECK((f.hand_position - Eigen::Vector3d(-0.512, 0.0, 0.926)).norm() < 1e-12);
  CHECK((f.joint_origin[1] - Eigen::Vector3d(-0.6, 0.0, 0.333)).norm() < 1e-12);
  CHECK((f.joint_origin[3] - Eigen::Vector3d(-0.5175, 0.0, 0.649)).norm() < 1e-12);
  CHECK((f.joint_axis[1] - Eigen::Vector3d(0, 1, 0)).norm() < 1e-12);  // Rx(-pi/2) z = (0, -sin, cos) = +y
  const double c = std::cos(std::numbers::pi / 4);
  Eigen::Matrix3d hand;
  hand << c, c, 0, c, -c, 0, 0, 0, -1;  // Rx(pi) Rz(-pi/4)
  CHECK((f.hand_rotation - hand).norm() < 1e-12);
}

TEST_CASE("Panda Jacobian: hand-checked columns at q = 0 and central differences at random q (double)") {
  const pa::ArmJacobian j0 = pa::jacobian(pa::ArmVector::Zero());
  // Joint 1: axis z through (-0.6, 0, 0.333); z x (0.088, 0, 0.488) = (0, 0.088, 0).
  CHECK((j0.col(0) - (Eigen::Matrix<double, 6, 1>() << 0, 0.088, 0, 0, 0, 1).finished()).norm() < 1e-12);
  // Joint 2: axis +y through (-0.6, 0, 0.333); y x (0.088, 0, 0.488) = (0.488, 0, -0.088).
  CHECK((j0.col(1) - (Eigen::Matrix<double, 6, 1>() << 0.488, 0, -0.088, 0, 1, 0).finished()).norm() < 1e-12);
  // Joint 7 turns about the grasp axis itself: no linear velocity.
  CHECK(j0.col(6).head<3>().norm() < 1e-12);

  sb::Rng rng{11};
  const double h = 1e-6;
  for (int trial = 0; trial < 5; ++trial) {
    const pa::ArmVector q = random_arm(rng);
    const pa::ArmJacobian jac = pa::jacobian(q);
    for (int i = 0; i < pa::arm_dof; ++i) {
      pa::ArmVector qp = q, qm = q;
      qp(i) += h;
      qm(i) -= h;
      const pa::ArmFrames fp = pa::forward_kinematics(qp), fm = pa::forward_kinematics(qm);
      const Eigen::Vector3d dp = (fp.grasp_point - fm.grasp_point) / (2 * h);
      // Angular velocity from dR/dq R^T = [w]x.
      const Eigen::Matrix3d w = (fp.hand_rotation - fm.hand_rotation) / (2 * h) * pa::forward_kinematics(q).hand_rotation.transpose();
      const Eigen::Vector3d dw(0.5 * (w(2, 1) - w(1, 2)), 0.5 * (w(0, 2) - w(2, 0)), 0.5 * (w(1, 0) - w(0, 1)));
      CHECK((dp - jac.block<3, 1>(0, i)).norm() < 1e-8);
      CHECK((dw - jac.block<3, 1>(3, i)).norm() < 1e-8);
    }
  }
}

TEST_CASE("Panda IK: converges from several seeds, stays in the limits, reports failure when unreachable") {
  const Eigen::Vector3d neutral_ee = pa::grasp_point(pa::neutral_arm());
  SUBCASE("targets around the workspace, from neutral and from perturbed starts") {
    sb::Rng rng{3};
    for (int trial = 0; trial < 40; ++trial) {
      const Eigen::Vector3d target(sb::uniform(rng, -0.15, 0.15), sb::uniform(rng, -0.15, 0.15), sb::uniform(rng, 0.0, 0.3));
      pa::ArmVector q0 = pa::neutral_arm();
      if (trial % 2 == 1) {
        for (int i = 0; i < pa::arm_dof; ++i) q0(i) += sb::uniform(rng, -0.1, 0.1);
      }
      const pa::IkResult r = pa::solve_ik(target, pa::gripper_down(), q0, {.max_iterations = 200});
      CHECK(r.converged);
      CHECK(r.position_error < 1e-4);
      CHECK((pa::grasp_point(r.q) - target).norm() == doctest::Approx(r.position_error).epsilon(1e-9));
      CHECK(r.q == pa::clamp_to_limits(r.q));
    }
  }
  SUBCASE("a panda-gym step (5 cm) converges within the default 20 iterations") {
    sb::Rng rng{4};
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::Vector3d d(sb::uniform(rng, -1, 1), sb::uniform(rng, -1, 1), sb::uniform(rng, -1, 1));
      const pa::IkResult r = pa::solve_ik(neutral_ee + 0.05 * d.normalized(), pa::gripper_down(), pa::neutral_arm());
      CHECK(r.converged);
      CHECK(r.iterations <= 20);
    }
  }
  SUBCASE("the solution of an already-met target is the start (0 iterations)") {
    const pa::ArmVector q = pa::neutral_arm();
    const pa::ArmFrames f = pa::forward_kinematics(q);
    const pa::IkResult r = pa::solve_ik(f.grasp_point, f.hand_rotation, q);
    CHECK(r.iterations == 0);
    CHECK(r.converged);
    CHECK(r.q == q);
  }
  SUBCASE("unreachable target: not converged after max_iterations, still inside the limits") {
    const pa::IkResult r = pa::solve_ik(Eigen::Vector3d(2.0, 0.0, 0.5), pa::gripper_down(), pa::neutral_arm());
    CHECK_FALSE(r.converged);
    CHECK(r.iterations == 20);
    CHECK(r.position_error > 0.5);
    CHECK(r.q == pa::clamp_to_limits(r.q));
  }
}

TEST_CASE("Panda action law: hand-checked ee target, finger targets and the Push z remap") {
  const pa::ActionLawConfig c;
  // ee + 0.05 * clip(a): (0.1 + 0.05, 0.2 - 0.025, 0.01 - 0.05 -> clipped to 0); a_x = 3 clips to 1.
  const Eigen::Vector3d t = pa::ee_target({0.1, 0.2, 0.01}, vec({3.0, -0.5, -1.0}), c);
  CHECK((t - Eigen::Vector3d(0.15, 0.175, 0.0)).norm() < 1e-15);
  CHECK(pa::ee_target({0.1, 0.2, 0.3}, vec({0, 0, 0.4}), c).z() == doctest::Approx(0.32).epsilon(1e-15));
  // width 0.02 + 0.2 * 0.5 = 0.12 -> clipped to 0.08 -> 0.04 each; 0.02 - 0.2 * 0.05 = 0.01 -> 0.005 each.
  CHECK((pa::finger_targets(0.02, 0.5, c) - Eigen::Vector2d(0.04, 0.04)).norm() < 1e-15);
  CHECK((pa::finger_targets(0.02, -0.05, c) - Eigen::Vector2d(0.005, 0.005)).norm() < 1e-15);
  CHECK(pa::finger_targets(0.01, -1.0, c) == Eigen::Vector2d(0.0, 0.0));
  // -0.4 + (a + 1) / 2 * 0.05.
  CHECK(pa::push_z_remap(-1.0) == doctest::Approx(-0.4).epsilon(1e-15));
  CHECK(pa::push_z_remap(1.0) == doctest::Approx(-0.35).epsilon(1e-15));
  CHECK(pa::push_z_remap(0.0) == doctest::Approx(-0.375).epsilon(1e-15));
  CHECK(pa::push_z_remap(5.0) == -0.35);
  const pa::ArmVector q = pa::neutral_arm();
  const Eigen::Vector3d ee = pa::grasp_point(q);
  const pa::JointTargets blocked = pa::action_to_targets(q, ee, 0.03, vec({0.2, 0, 0, 1.0}), true, c);
  CHECK(blocked.fingers == Eigen::Vector2d::Zero());
  CHECK((pa::grasp_point(blocked.arm) - Eigen::Vector3d(ee.x() + 0.01, ee.y(), ee.z())).norm() < 1e-4);
  const pa::JointTargets open = pa::action_to_targets(q, ee, 0.03, vec({0.2, 0, 0, 0.1}), false, c);
  CHECK((open.fingers - Eigen::Vector2d(0.025, 0.025)).norm() < 1e-15);
}

TEST_CASE("Panda Euler angles follow pybullet's getEulerFromQuaternion (R = Rz(yaw) Ry(pitch) Rx(roll))") {
  const Eigen::Quaterniond qz(Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitZ()));
  CHECK((pa::euler_from_quaternion(qz) - Eigen::Vector3d(0, 0, std::numbers::pi / 2)).norm() < 1e-12);
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()));
  CHECK((pa::euler_from_quaternion(q) - Eigen::Vector3d(0.1, 0.2, 0.5)).norm() < 1e-12);
  CHECK(pa::euler_from_quaternion(Eigen::Quaterniond::Identity()) == Eigen::Vector3d::Zero());
}

TEST_CASE("Panda reward and success: -1 iff d > 0.05, success iff d < 0.05 (d = 0.05 is not a success)") {
  CHECK(pa::sparse_reward(0.05, 0.05) == 0.0);
  CHECK_FALSE(pa::is_success(0.05, 0.05));
  CHECK(pa::sparse_reward(std::nextafter(0.05, 1.0), 0.05) == -1.0);
  CHECK(pa::is_success(std::nextafter(0.05, 0.0), 0.05));
  CHECK(pa::sparse_reward(0.0, 0.05) == 0.0);
  CHECK(pa::is_success(0.0, 0.05));

  SUBCASE("on an environment, with the cube exactly 0.05 from the goal") {
    Push env;
    sb::Rng rng{1};
    const pa::ObjectTask task{.goal = {0.0, 0.0, 0.02}, .object_start = {0.05, 0.0, 0.02}};
    env.set_task(task);
    env.reset(rng);
    CHECK(env.distance_to_goal() == 0.05);  // (0.05, 0, 0) exactly: sqrt(x * x) == x
    const sb::StepResult r = env.step(vec({0, 0, 0}));
    CHECK(r.reward == 0.0);
    CHECK_FALSE(r.success);
    CHECK_FALSE(env.is_goal_state());
    env.backend().cube().position.x() = 0.0501;
    CHECK(env.step(vec({0, 0, 0})).reward == -1.0);
    env.backend().cube().position.x() = 0.0499;
    const sb::StepResult inside = env.step(vec({0, 0, 0}));
    CHECK(inside.reward == 0.0);
    CHECK(inside.success);
  }
  SUBCASE("Reach measures the grasp point") {
    Reach env;
    sb::Rng rng{1};
    const Eigen::Vector3d ee = pa::grasp_point(pa::neutral_arm());
    env.set_task(ee);
    env.reset(rng);
    CHECK(env.distance_to_goal() == 0.0);
    CHECK(env.is_goal_state());
    env.set_task(ee + Eigen::Vector3d(0.0, 0.0, 0.3));
    env.reset(rng);
    CHECK(env.distance_to_goal() == doctest::Approx(0.3).epsilon(1e-12));
    const sb::StepResult r = env.step(vec({0, 0, 0}));
    CHECK(r.reward == -1.0);
    CHECK_FALSE(r.success);
  }
}

TEST_CASE("KinematicPandaBackend: one step closes 1 - 0.9^20 of the joint error; velocities of the last substep") {
  pa::KinematicPandaBackend b;
  const pa::ArmVector q = pa::neutral_arm();
  b.reset(q, Eigen::Vector2d::Zero());
  CHECK(b.joint_velocities() == pa::ArmVector::Zero());
  pa::ArmVector delta;
  delta << 0.1, -0.05, 0.02, 0.03, -0.1, 0.04, 0.2;
  b.set_targets({q + delta, Eigen::Vector2d(0.04, 0.02)});
  b.step();
  const double closed = 1.0 - std::pow(0.9, 20);  // 0.87842...
  CHECK(closed == doctest::Approx(0.8784233454094308).epsilon(1e-14));
  CHECK((b.joint_positions() - (q + closed * delta)).norm() < 1e-12);
  // last substep: 0.1 * 0.9^19 * delta / 0.002
  CHECK((b.joint_velocities() - 0.1 * std::pow(0.9, 19) * delta / 0.002).norm() < 1e-9);
  CHECK((b.finger_positions() - closed * Eigen::Vector2d(0.04, 0.02)).norm() < 1e-12);
  CHECK(b.step_duration() == doctest::Approx(0.04).epsilon(1e-15));
  // targets beyond a limit end at the limit
  b.set_targets({q + pa::ArmVector::Constant(10.0), Eigen::Vector2d(1.0, 1.0)});
  for (int k = 0; k < 20; ++k) b.step();
  CHECK((b.joint_positions() - pa::upper_limits()).norm() < 1e-9);
  CHECK(b.finger_positions().maxCoeff() <= pa::finger_upper);
}

TEST_CASE("KinematicPandaReach: dimensions, observation layout and goal_in_obs") {
  Reach env;
  CHECK(env.observation_dim() == 9);
  CHECK(env.action_dim() == 3);
  CHECK(env.episode_length() == 50);
  CHECK(env.action_low() == vec({-1, -1, -1}));
  CHECK(env.action_high() == vec({1, 1, 1}));
  sb::Rng rng{2};
  const Eigen::Vector3d goal(0.1, -0.05, 0.2);
  env.set_task(goal);
  const Eigen::VectorXd& o = env.reset(rng);
  CHECK(o.head<3>() == pa::grasp_point(pa::neutral_arm()));
  CHECK(o.segment<3>(3) == Eigen::Vector3d::Zero());  // a teleport leaves the arm at rest
  CHECK(o.tail<3>() == goal);
  env.step(vec({1, 0, 0}));
  CHECK(env.observation().head<3>() == env.ee_position());
  CHECK(env.observation().segment<3>(3) == env.ee_velocity());
  CHECK(env.ee_velocity().x() > 0.1);  // moving toward +x
  // the ee moves about 88 % of the commanded 5 cm
  CHECK(env.ee_position().x() - pa::grasp_point(pa::neutral_arm()).x() == doctest::Approx(0.044).epsilon(0.05));

  Reach scaled({.obs_position_scale = 10.0});
  scaled.set_task(goal);
  const Eigen::VectorXd& os = scaled.reset(rng);
  CHECK((os.head<3>() - 10.0 * pa::grasp_point(pa::neutral_arm())).norm() < 1e-15);
  CHECK((os.tail<3>() - 10.0 * goal).norm() < 1e-15);
  scaled.step(vec({1, 0, 0}));
  CHECK(scaled.observation().segment<3>(3) == scaled.ee_velocity());  // velocities are not scaled
  CHECK(scaled.distance_to_goal() == doctest::Approx(env.distance_to_goal()).epsilon(1e-12));  // nor is d

  Reach hidden({.goal_in_obs = false});
  CHECK(hidden.observation_dim() == 6);
  hidden.set_task(goal);
  CHECK(hidden.reset(rng).size() == 6);
  sb::BamdpWrapper<Reach> wrapped(env);
  CHECK(wrapped.observation_dim() == 10);
  CHECK(wrapped.episode_length() == 100);
}

TEST_CASE("PandaPush and PandaPickAndPlace: observation layouts (goal last), z remap, fingers") {
  sb::Rng rng{5};
  const pa::ObjectTask task{.goal = {0.05, -0.06, 0.02}, .object_start = {-0.03, 0.04, 0.02}};
  SUBCASE("Push: ee 6, cube 12, goal 3") {
    Push env;
    CHECK(env.observation_dim() == 21);
    CHECK(env.action_dim() == 3);
    CHECK(Push({.goal_in_obs = false}).observation_dim() == 18);
    env.set_task(task);
    env.reset(rng);
    const Eigen::Quaterniond rot(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
    env.backend().cube() = {.position = {0.01, 0.02, 0.03}, .orientation = rot, .linear_velocity = {1, 2, 3},
                            .angular_velocity = {4, 5, 6}};
    env.step(vec({0, 0, 0}));
    const Eigen::VectorXd& o = env.observation();
    CHECK(o.head<3>() == env.ee_position());
    CHECK(o.segment<3>(6) == Eigen::Vector3d(0.01, 0.02, 0.03));
    CHECK((o.segment<3>(9) - Eigen::Vector3d(0, 0, 0.3)).norm() < 1e-12);
    CHECK(o.segment<3>(12) == Eigen::Vector3d(1, 2, 3));
    CHECK(o.segment<3>(15) == Eigen::Vector3d(4, 5, 6));
    CHECK(o.tail<3>() == task.goal);
    CHECK(env.finger_width() == 0.0);  // blocked gripper
  }
  SUBCASE("Push z remap: a_z = +1 still moves down (by 1.75 cm commanded); off, it moves up") {
    Push remapped;
    remapped.set_task(task);
    remapped.reset(rng);
    const double z0 = remapped.ee_position().z();
    remapped.step(vec({0, 0, 1}));
    CHECK(remapped.ee_position().z() < z0 - 0.01);
    Push plain({.z_remap = false});
    plain.set_task(task);
    plain.reset(rng);
    plain.step(vec({0, 0, 1}));
    CHECK(plain.ee_position().z() > z0 + 0.03);
  }
  SUBCASE("Pick-And-Place: ee 6, width 1, cube 12, goal 3; the 4th action opens the fingers") {
    PickAndPlace env;
    CHECK(env.observation_dim() == 22);
    CHECK(env.action_dim() == 4);
    CHECK(PickAndPlace({.goal_in_obs = false}).observation_dim() == 19);
    env.set_task(task);
    const Eigen::VectorXd& o = env.reset(rng);
    CHECK(o(6) == 0.0);
    CHECK(o.segment<3>(7) == task.object_start);
    CHECK(o.segment<3>(10) == Eigen::Vector3d::Zero());
    CHECK(o.tail<3>() == task.goal);
    env.step(vec({0, 0, 0, 1}));
    // width target 0 + 0.2 -> clipped to 0.08; 87.8 % of it after one step
    CHECK(env.observation()(6) == doctest::Approx(0.08 * (1 - std::pow(0.9, 20))).epsilon(1e-12));
    CHECK(env.observation()(6) == env.finger_width());
  }
}

TEST_CASE("Panda task sampling: ranges, distances, the on-table coin, splits") {
  sb::Rng rng{73};
  const sb::KinematicPandaReachTasks reach({}, rng);
  CHECK(reach.num_tasks() == 100);
  CHECK(reach.train_tasks().size() == 80);
  CHECK(reach.eval_tasks().size() == 20);
  std::set<sb::Index> ids(reach.train_tasks().begin(), reach.train_tasks().end());
  ids.insert(reach.eval_tasks().begin(), reach.eval_tasks().end());
  CHECK(ids.size() == 100);
  double max_x = 0, max_z = 0, min_z = 1;
  for (sb::Index i = 0; i < reach.num_tasks(); ++i) {
    const Eigen::Vector3d& g = reach.task(i);
    CHECK(std::abs(g.x()) <= 0.15);
    CHECK(std::abs(g.y()) <= 0.15);
    CHECK(g.z() >= 0.0);
    CHECK(g.z() < 0.3);
    max_x = std::max(max_x, std::abs(g.x()));
    max_z = std::max(max_z, g.z());
    min_z = std::min(min_z, g.z());
  }
  CHECK(max_x > 0.12);  // the whole range is used
  CHECK(max_z > 0.25);
  CHECK(min_z < 0.05);
  CHECK_THROWS_AS(reach.task(100), std::out_of_range);

  const sb::PandaPushTasks<StaticCubeBackend> push({}, rng);
  CHECK(push.num_tasks() == 60);
  CHECK(push.train_tasks().size() == 50);
  CHECK(push.eval_tasks().size() == 10);
  for (sb::Index i = 0; i < push.num_tasks(); ++i) {
    const pa::ObjectTask& t = push.task(i);
    CHECK((t.goal - t.object_start).norm() >= 0.15);
    CHECK(t.goal.z() == 0.02);
    CHECK(t.object_start.z() == 0.02);
    CHECK(t.goal.head<2>().cwiseAbs().maxCoeff() <= 0.1);
  }
  const sb::PandaPickAndPlaceTasks<StaticCubeBackend> pick({.num_tasks = 1000, .num_train = 900, .num_eval = 100}, rng);
  int on_table = 0;
  for (sb::Index i = 0; i < pick.num_tasks(); ++i) {
    const pa::ObjectTask& t = pick.task(i);
    CHECK((t.goal - t.object_start).norm() >= 0.05);
    CHECK(t.goal.z() >= 0.02);
    CHECK(t.goal.z() < 0.12);
    on_table += t.goal.z() == 0.02 ? 1 : 0;
  }
  CHECK(on_table > 240);  // about 30 % (slightly fewer survive the distance test)
  CHECK(on_table < 360);
}

TEST_CASE("KinematicPandaReach: the scripted policy succeeds on 50 of 50 tasks") {
  sb::Rng rng{73};
  const sb::KinematicPandaReachTasks tasks({}, rng);
  Reach env = tasks.make_environment();
  int successes = 0;
  for (sb::Index i = 0; i < 50; ++i) successes += scripted_reach_episode(env, tasks.task(i), rng) ? 1 : 0;
  CHECK(successes == 50);
  // a policy that does nothing succeeds only where the goal happens to be within 5 cm of the start
  int idle = 0;
  for (sb::Index i = 0; i < 50; ++i) {
    env.set_task(tasks.task(i));
    env.reset(rng);
    sb::StepResult r;
    for (sb::Index t = 0; t < 50; ++t) r = env.step(vec({0, 0, 0}));
    idle += r.success ? 1 : 0;
  }
  CHECK(idle < 10);
}

TEST_CASE("KinematicPandaReach: equal seeds give identical trajectories; different seeds differ") {
  auto run = [](std::uint64_t seed) {
    sb::Rng rng{seed};
    const sb::KinematicPandaReachTasks tasks({.num_tasks = 10, .num_train = 8, .num_eval = 2}, rng);
    sb::BamdpWrapper<Reach> env(tasks.make_environment());
    std::vector<double> trace;
    for (int episode = 0; episode < 2; ++episode) {
      env.set_task(tasks.task(tasks.train_tasks()[std::size_t(episode)]));
      env.reset(rng);
      Eigen::VectorXd a(3);
      while (!env.done()) {
        for (int d = 0; d < 3; ++d) a(d) = sb::uniform(rng, -1.0, 1.0);
        const sb::StepResult r = env.step(a);
        trace.insert(trace.end(), env.observation().begin(), env.observation().end());
        trace.push_back(r.reward);
      }
    }
    return trace;
  };
  const std::vector<double> a = run(21), b = run(21), c = run(22);
  CHECK(a.size() == 2 * 100 * 11);
  CHECK(a == b);
  CHECK(a != c);
}

TEST_CASE("KinematicPandaReach: a step allocates nothing after warm-up") {
  Reach env;
  sb::Rng rng{1};
  env.set_task(Eigen::Vector3d(0.1, 0.1, 0.1));
  env.reset(rng);
  const Eigen::VectorXd a = vec({0.3, -0.2, 0.5});
  env.step(a);
  sb::test::AllocationScope scope;
  for (int t = 0; t < 20; ++t) env.step(a);
  CHECK(scope.count() == 0);
}

TEST_CASE("KinematicPandaReach: invalid actions throw and change nothing; stepping after done throws") {
  Reach env;
  sb::Rng rng{1};
  env.set_task(Eigen::Vector3d(0.1, 0.1, 0.1));
  env.reset(rng);
  const Eigen::VectorXd before = env.observation();
  CHECK_THROWS_AS(env.step(vec({0, 0})), std::invalid_argument);
  CHECK_THROWS_AS(env.step(vec({0, std::numeric_limits<double>::quiet_NaN(), 0})), std::invalid_argument);
  CHECK(env.observation() == before);
  CHECK(env.steps() == 0);
  for (int t = 0; t < 49; ++t) CHECK_FALSE(env.step(vec({0, 0, 0})).done);
  CHECK(env.step(vec({0, 0, 0})).done);
  CHECK_THROWS_AS(env.step(vec({0, 0, 0})), std::logic_error);
}

TEST_CASE("Panda: invalid configurations throw ConfigError naming the class, field and value") {
  const auto reach_error = [](pa::ReachConfig c) { return config_error_message([&] { Reach env(c); }); };
  CHECK(reach_error({.distance_threshold = 0.0}) == "PandaReach::Config: distance_threshold must be > 0 and finite, got 0");
  CHECK(reach_error({.episode_length = 0}) == "PandaReach::Config: episode_length must be >= 1, got 0");
  CHECK(reach_error({.obs_position_scale = 0.0}) == "PandaReach::Config: obs_position_scale must be > 0 and finite, got 0");
  CHECK(reach_error({.action = {.ee_step = -0.05}}) == "PandaReach::Config.action: ee_step must be > 0 and finite, got -0.05");
  CHECK(reach_error({.action = {.ik = {.max_iterations = 0}}}) ==
        "PandaReach::Config.action.ik: max_iterations must be >= 1, got 0");
  CHECK(reach_error({.action = {.ik = {.damping = -1.0}}}) ==
        "PandaReach::Config.action.ik: damping must be >= 0 and finite, got -1");
  CHECK(config_error_message([] { pa::KinematicPandaBackend b({.position_gain = 1.5}); }) ==
        "KinematicPandaBackend::Config: position_gain must be in (0, 1], got 1.5");
  CHECK(config_error_message([] { pa::KinematicPandaBackend b({.substeps = 0}); }) ==
        "KinematicPandaBackend::Config: substeps must be >= 1, got 0");
  sb::Rng rng{1};
  const std::string split = config_error_message([&] {
    sb::KinematicPandaReachTasks t({.num_tasks = 10, .num_train = 8, .num_eval = 3}, rng);
  });
  CHECK(contains(split, "PandaReachTasks::Config: num_train + num_eval must be <= num_tasks = 10, got 11"));
  CHECK(contains(config_error_message([&] { sb::KinematicPandaReachTasks t({.env = {.episode_length = -1}}, rng); }),
                 "PandaReach::Config: episode_length"));
  CHECK(contains(config_error_message([&] { sb::KinematicPandaReachTasks t({.backend = {.substep_dt = 0.0}}, rng); }),
                 "KinematicPandaBackend::Config: substep_dt"));
  CHECK(config_error_message([] { Push env({.distance_threshold = -1.0}); }) ==
        "PandaPush::Config: distance_threshold must be > 0 and finite, got -1");
}

TEST_CASE("MetaTrainer runs on KinematicPandaReachTasks unchanged") {
  using Trainer = sb::MetaTrainer<sb::KinematicPandaReachTasks>;
  Trainer::Config c;
  c.learner.vae.encoder = {.hidden_dim = 16, .latent_dim = 3, .action_embedding = 4, .state_embedding = 8, .reward_embedding = 4};
  c.learner.vae.decoder = {.state_embedding = 8, .hidden = {16}};
  c.learner.dynamics.reward = {.hidden = {16}};
  c.learner.dynamics.transition = {.hidden = {16}, .output_activation = sb::Activation::relu};
  c.learner.dynamics.inverse = {.hidden = {16}};
  c.learner.dynamics.latent_state_dim = 8;
  c.learner.dynamics.transition_width = 16;
  c.learner.latent_belief_hidden = {16};
  c.learner.belief.offset_hidden = {16};
  c.agent.policy.net = {.hidden = {16}};
  c.agent.critic.net = {.hidden = {16}};
  c.iterations = 2;
  c.initial_rollouts = 1;
  c.tasks_per_iteration = 2;
  c.rollouts_per_task = 1;
  c.rl_updates_per_iteration = 2;
  c.vae_updates_per_iteration = 1;
  c.meta_batch = 2;
  c.batch_per_task = 8;
  sb::Rng rng{7};
  Trainer trainer(sb::KinematicPandaReachTasks({.num_tasks = 6, .num_train = 4, .num_eval = 2}, rng), c, rng);
  while (!trainer.step(rng)) {
  }
  CHECK(trainer.iteration() == 2);
  CHECK(trainer.env_steps() > 0);
  const sb::EvaluationResult eval = trainer.evaluate(trainer.task_list(trainer.tasks(), trainer.tasks().eval_tasks()), rng);
  CHECK(eval.tasks == 2);
  CHECK(eval.episode_returns.size() == 2);
  CHECK(eval.return_mean <= 0.0);  // rewards are -1 or 0
  CHECK(eval.return_mean >= -100.0);
}
