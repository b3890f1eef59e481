// SPDX-License-Identifier: MIT
// The Bullet Panda backends and the three tasks on them (docs/environments.md §3, §5, §6, §7; issue: Panda
// task suites on Bullet): the arm against our FK, joint tracking under the motors, scripted policies
// (Reach 50/50, Push >= 14/20, Pick-And-Place >= 18/20), determinism and copies, observation layouts,
// reward and success, configuration errors.
#include <doctest/doctest.h>
#include <simbelief/adapters/bullet/bullet.hpp>
#include <simbelief/env/bamdp_wrapper.hpp>

#include "adapters/panda_backend_checks.hpp"
#include "env/config_error_check.hpp"

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace sb = simbelief;
namespace pa = simbelief::panda;
namespace bd = simbelief::panda::bullet_detail;
using sb::test::config_error_message;
using sb::test::contains;

namespace bullet_test {
using namespace sb::test::panda_checks;
}  // namespace bullet_test
using namespace bullet_test;

TEST_CASE("Bullet Panda: the btMultiBody arm has our FK's frames (neutral grasp point, random poses, fingers)") {
  pa::BulletPandaBackend b;
  b.reset(pa::neutral_arm(), Eigen::Vector2d::Zero());
  const Eigen::Vector3d grasp = b.world().link_point(bd::hand_link, Eigen::Vector3d(0, 0, pa::grasp_offset));
  CHECK((grasp - Eigen::Vector3d(0.0384, 0.0, 0.1974)).norm() < 1e-4);
  CHECK((grasp - pa::grasp_point(pa::neutral_arm())).norm() < 1e-12);
  sb::Rng rng{3};
  for (int k = 0; k < 5; ++k) {
    const pa::ArmVector q = random_arm(rng);
    const Eigen::Vector2d fingers(sb::uniform(rng, 0.0, 0.04), sb::uniform(rng, 0.0, 0.04));
    b.reset(q, fingers);
    const pa::ArmFrames f = pa::forward_kinematics(q);
    bd::World& w = b.world();
    for (int i = 0; i < pa::arm_dof; ++i) {
      CHECK((w.link_point(i, Eigen::Vector3d::Zero()) - f.joint_origin[std::size_t(i)]).norm() < 1e-12);
      // the joint axis: a point one metre along local z
      CHECK((w.link_point(i, Eigen::Vector3d::UnitZ()) - f.joint_origin[std::size_t(i)] - f.joint_axis[std::size_t(i)]).norm() <
            1e-12);
    }
    CHECK((w.link_point(bd::hand_link, Eigen::Vector3d(0, 0, pa::grasp_offset)) - f.grasp_point).norm() < 1e-12);
    // fingers: 0.0584 along the hand z, the left one q_l along +y of the hand, the right one q_r along -y
    const Eigen::Vector3d finger_base = f.hand_position + pa::finger_offset * f.hand_rotation.col(2);
    CHECK((w.link_point(bd::left_finger_link, Eigen::Vector3d::Zero()) -
           (finger_base + fingers(0) * f.hand_rotation.col(1)))
              .norm() < 1e-12);
    CHECK((w.link_point(bd::right_finger_link, Eigen::Vector3d::Zero()) -
           (finger_base - fingers(1) * f.hand_rotation.col(1)))
              .norm() < 1e-12);
    CHECK(w.arm().getNumLinks() == bd::num_links);
    for (int i = 0; i < bd::num_links; ++i) CHECK(w.arm().getLinkCollider(i) != nullptr);  // the collider pitfall (docs/environments.md §3)
  }
}

TEST_CASE("Bullet Panda: joint tracking under the position motors") {
  SUBCASE("holding the neutral pose against gravity: no drift") {
    pa::BulletPandaBackend b;
    b.reset(pa::neutral_arm(), Eigen::Vector2d::Zero());
    for (int t = 0; t < 25; ++t) b.step();
    CHECK((b.joint_positions() - pa::neutral_arm()).cwiseAbs().maxCoeff() < 1e-5);
    CHECK(b.joint_velocities().cwiseAbs().maxCoeff() < 1e-4);
    CHECK(b.step_duration() == doctest::Approx(0.04).epsilon(1e-15));
  }
  SUBCASE("a small joint step: one env step closes most of the error (the law's 87.8 % minus the limits)") {
    pa::BulletPandaBackend b;
    b.reset(pa::neutral_arm(), Eigen::Vector2d::Zero());
    const pa::ArmVector target = pa::neutral_arm() + pa::ArmVector::Constant(0.02);
    b.set_targets({target, Eigen::Vector2d(0.01, 0.01)});
    b.step();
    for (int i = 0; i < pa::arm_dof; ++i) {
      const double closed = (b.joint_positions()(i) - pa::neutral_arm()(i)) / 0.02;
      CHECK(closed > 0.6);
      CHECK(closed < 1.0);
    }
    CHECK(b.finger_positions()(0) > 0.006);
    CHECK(b.finger_positions()(0) <= 0.01);
    CHECK(std::abs(b.finger_positions()(0) - b.finger_positions()(1)) < 1e-4);  // independent servos, as panda-gym's
    for (int t = 0; t < 10; ++t) b.step();
    CHECK((b.joint_positions() - target).cwiseAbs().maxCoeff() < 1e-4);
  }
  SUBCASE("panda-gym's action a = (1, 0, 0) moves the grasp point by 3.4-4.0 cm per step (prototype: 3.6-3.9)") {
    sb::BulletPandaReach env;
    sb::Rng rng{1};
    env.set_task(Eigen::Vector3d(0.1, 0.0, 0.1));
    env.reset(rng);
    Eigen::VectorXd a(3);
    a << 1, 0, 0;
    for (int t = 0; t < 3; ++t) {
      const Eigen::Vector3d before = env.ee_position();
      env.step(a);
      const double dx = env.ee_position().x() - before.x();
      CHECK(dx > 0.034);
      CHECK(dx < 0.040);
    }
  }
  SUBCASE("the force limits hold: the joint limit constraint keeps joint 4 inside its range") {
    pa::BulletPandaBackend b;
    b.reset(pa::neutral_arm(), Eigen::Vector2d::Zero());
    pa::ArmVector target = pa::neutral_arm();
    target(3) = 0.5;  // beyond joint 4's upper limit -0.0698
    b.set_targets({target, Eigen::Vector2d::Zero()});
    for (int t = 0; t < 30; ++t) b.step();
    CHECK(b.joint_positions()(3) < pa::joints[3].upper + 2e-3);
    CHECK(b.joint_positions()(3) > -0.2);
  }
}

TEST_CASE("Bullet Panda: scripted Reach succeeds on 50 of 50 tasks") {
  const auto s = scripted_successes<sb::BulletPandaReachTasks>({}, 50, ReachPolicy{}, "Bullet scripted Reach");
  CHECK(s.any == 50);
  CHECK(s.last == 50);
}

TEST_CASE("Bullet Panda: scripted Push succeeds on at least 14 of 20 tasks, with and without the z remap") {
  // The pusher is written for the plain z action (it lifts its hand over the cube). Under the reference
  // wrapper's z remap (always down, the default) it cannot lift, the pads slide on the table, and it
  // pushes from table height instead; the prototype measured 8/20 there (docs/environments.md §3).
  for (const bool z_remap : {false, true}) {
    const char* label = z_remap ? "Bullet scripted Push (z remap on)" : "Bullet scripted Push (z remap off)";
    const auto s = scripted_successes<sb::BulletPandaPushTasks>({.env = {.z_remap = z_remap}}, 20, PushPolicy{}, label);
    CHECK(s.any >= 14);
  }
}

TEST_CASE("Bullet Panda: scripted Pick-And-Place succeeds on at least 18 of 20 tasks") {
  const char* label = "Bullet scripted Pick-And-Place";
  const auto s = scripted_successes<sb::BulletPandaPickAndPlaceTasks>({}, 20, PickAndPlacePolicy{}, label);
  CHECK(s.any >= 18);
}

TEST_CASE("Bullet Panda: equal seeds give identical trajectories; episodes do not depend on earlier ones") {
  check_determinism<sb::BulletPandaPickAndPlaceTasks, sb::BulletPandaPush>();
}

TEST_CASE("Bullet Panda: copies (cheap: the world is rebuilt from the state) and moves") {
  const pa::ObjectTask task{.goal = {0.05, -0.06, 0.02}, .object_start = {0.0, 0.0, 0.02}};
  sb::BulletPandaPickAndPlace env;
  env.set_task(task);
  sb::Rng rng{9};
  env.reset(rng);
  sb::BulletPandaPickAndPlace copy = env;  // after a reset: continues bit-identically
  sb::Rng ra{4}, rb{4};
  for (int t = 0; t < 20; ++t) {
    env.step(random_action(ra, 4));
    copy.step(random_action(rb, 4));
  }
  CHECK(env.observation() == copy.observation());
  // A mid-episode copy starts from the same state (only the contact warm-start is not copied).
  sb::BulletPandaPickAndPlace mid = env;
  CHECK(mid.observation() == env.observation());
  CHECK(mid.backend().object_state().position == env.backend().object_state().position);
  const Eigen::VectorXd a = random_action(ra, 4);
  env.step(a);
  mid.step(a);
  CHECK((mid.observation() - env.observation()).cwiseAbs().maxCoeff() < 1e-3);
  // Copy assignment and a moved-from backend (it rebuilds its world at its next step).
  pa::BulletPandaObjectBackend b1, b2;
  b1.reset(pa::neutral_arm(), Eigen::Vector2d::Zero());
  b1.reset_object(Eigen::Vector3d(0, 0, 0.02), Eigen::Quaterniond::Identity());
  b2 = b1;
  pa::BulletPandaObjectBackend b3 = std::move(b1);
  b1 = b2;
  b1.step();
  b2.step();
  b3.step();
  CHECK(b1.joint_positions() == b2.joint_positions());
  CHECK(b3.object_state().position == b2.object_state().position);
}

TEST_CASE("Bullet Panda: observation layouts of the three tasks") {
  sb::Rng rng{5};
  const pa::ObjectTask task{.goal = {0.05, -0.06, 0.02}, .object_start = {-0.03, 0.04, 0.02}};
  SUBCASE("Reach: ee 3, ee velocity 3 (J q-dot), goal 3") {
    sb::BulletPandaReach env;
    CHECK(env.observation_dim() == 9);
    CHECK(sb::BulletPandaReach({.goal_in_obs = false}).observation_dim() == 6);
    env.set_task(Eigen::Vector3d(0.1, -0.1, 0.2));
    const Eigen::VectorXd o0 = env.reset(rng);
    CHECK((o0.head<3>() - Eigen::Vector3d(0.0384, 0.0, 0.1974)).norm() < 1e-4);
    CHECK(o0.segment<3>(3) == Eigen::Vector3d::Zero());
    env.step(Eigen::Vector3d(1, 0, 0));
    const Eigen::VectorXd& o = env.observation();
    const pa::ArmVector& q = env.backend().joint_positions();
    CHECK(o.head<3>() == pa::grasp_point(q));
    CHECK((o.segment<3>(3) - pa::jacobian(q).topRows<3>() * env.backend().joint_velocities()).norm() < 1e-12);
    CHECK(o.segment<3>(3).x() > 0.1);  // moving along +x
    CHECK(o.tail<3>() == Eigen::Vector3d(0.1, -0.1, 0.2));
  }
  SUBCASE("Push: ee 6, cube position 3, Euler 3, linear and angular velocity 3 + 3, goal 3") {
    sb::BulletPandaPush env({.z_remap = false});
    CHECK(env.observation_dim() == 21);
    CHECK(env.action_dim() == 3);
    env.set_task(task);
    const Eigen::VectorXd o0 = env.reset(rng);
    CHECK(o0.segment<3>(6) == task.object_start);
    CHECK(o0.segment<9>(9) == Eigen::Matrix<double, 9, 1>::Zero());
    env.step(Eigen::Vector3d(0, 0, 0));
    const Eigen::VectorXd& o = env.observation();
    const pa::ObjectState& s = env.backend().object_state();
    CHECK(o.segment<3>(6) == s.position);
    CHECK((s.position - task.object_start).norm() < 1e-3);  // the cube rests on the table
    CHECK(o.segment<3>(9) == pa::euler_from_quaternion(s.orientation));
    CHECK(o.segment<3>(12) == s.linear_velocity);
    CHECK(o.segment<3>(15) == s.angular_velocity);
    CHECK(o.tail<3>() == task.goal);
    CHECK(std::abs(env.finger_width()) < 1e-6);  // blocked gripper, held at 0 by its motors
  }
  SUBCASE("Pick-And-Place: ee 6, width 1, cube 12, goal 3; the 4th action opens the fingers") {
    sb::BulletPandaPickAndPlace env;
    CHECK(env.observation_dim() == 22);
    CHECK(env.action_dim() == 4);
    env.set_task(task);
    const Eigen::VectorXd o0 = env.reset(rng);
    CHECK(o0(6) == 0.0);
    CHECK(o0.segment<3>(7) == task.object_start);
    env.step(Eigen::Vector4d(0, 0, 0, 1));
    CHECK(env.observation()(6) == env.finger_width());
    CHECK(env.finger_width() > 0.05);  // target 0.08 (clipped), most of it after one step
    CHECK(env.finger_width() <= 0.08 + 1e-6);
    CHECK(env.observation().segment<3>(7) == env.backend().object_state().position);
    CHECK(env.observation().tail<3>() == task.goal);
  }
}

TEST_CASE("Bullet Panda: reward and success come from the cube (Push, Pick-And-Place) after the step") {
  sb::Rng rng{5};
  SUBCASE("goal at the cube's start: reward 0 and success with zero actions") {
    sb::BulletPandaPush env({.z_remap = false});
    env.set_task({.goal = {0.02, 0.03, 0.02}, .object_start = {0.02, 0.03, 0.02}});
    env.reset(rng);
    for (int t = 0; t < 5; ++t) {
      const sb::StepResult r = env.step(Eigen::Vector3d(0, 0, 0));
      CHECK(r.reward == 0.0);
      CHECK(r.success);
    }
  }
  SUBCASE("goal 0.15 away: reward -1, no success; moving the hand alone changes nothing") {
    sb::BulletPandaPickAndPlace env;
    env.set_task({.goal = {0.1, 0.0, 0.02}, .object_start = {-0.05, 0.0, 0.02}});
    env.reset(rng);
    for (int t = 0; t < 5; ++t) {
      const sb::StepResult r = env.step(Eigen::Vector4d(0, 0, 1, 0));  // the hand moves up, away from the cube
      CHECK(r.reward == -1.0);
      CHECK_FALSE(r.success);
    }
    CHECK(env.distance_to_goal() == doctest::Approx(0.15).epsilon(1e-3));
  }
  SUBCASE("d = 0.05 exactly: reward 0 but no success") {
    // The physics does not depend on the goal, so a first run finds where the cube settles after one
    // zero step; the second run puts the goal exactly 0.05 above that point.
    const Eigen::Vector3d start(0.0, 0.0, 0.02);
    sb::BulletPandaPush probe({.z_remap = false});
    probe.set_task({.goal = {0.1, 0.1, 0.02}, .object_start = start});
    probe.reset(rng);
    probe.step(Eigen::Vector3d(0, 0, 0));
    const Eigen::Vector3d p = probe.backend().object_state().position;
    Eigen::Vector3d goal = p;
    goal.z() = p.z() + 0.05;
    for (int k = 0; k < 20 && goal.z() - p.z() != 0.05; ++k) {
      goal.z() = std::nextafter(goal.z(), goal.z() - p.z() < 0.05 ? 1.0 : -1.0);
    }
    REQUIRE((goal - p).norm() == 0.05);
    sb::BulletPandaPush env({.z_remap = false});
    env.set_task({.goal = goal, .object_start = start});
    env.reset(rng);
    const sb::StepResult r = env.step(Eigen::Vector3d(0, 0, 0));
    CHECK(env.backend().object_state().position == p);
    CHECK(env.distance_to_goal() == 0.05);
    CHECK(r.reward == 0.0);
    CHECK_FALSE(r.success);
  }
}

TEST_CASE("Bullet Panda: invalid backend configurations throw ConfigError naming the field and value") {
  CHECK(config_error_message([] { pa::BulletPandaBackend b({.solver_iterations = 0}); }) ==
        "BulletPandaBackend::Config: solver_iterations must be >= 1, got 0");
  CHECK(config_error_message([] { pa::BulletPandaObjectBackend b({.substep_dt = 0.0}); }) ==
        "BulletPandaBackend::Config: substep_dt must be > 0 and finite, got 0");
  CHECK(config_error_message([] { pa::BulletPandaBackend b({.collision_margin = 0.02}); }) ==
        "BulletPandaBackend::Config: collision_margin must be in [0, 0.01), got 0.02");
  sb::Rng rng{1};
  CHECK(contains(config_error_message([&] { sb::BulletPandaPushTasks t({.backend = {.position_gain = -1.0}}, rng); }),
                 "BulletPandaBackend::Config: position_gain must be > 0 and finite, got -1"));
}
