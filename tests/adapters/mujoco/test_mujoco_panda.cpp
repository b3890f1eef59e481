// SPDX-License-Identifier: MIT
// The MuJoCo Panda backends and the three tasks on them (docs/environments.md §4, §5, §6, §7; issue: Panda
// task suites): the generated MJCF against our FK, joint tracking under the servos with gravity
// compensation, scripted policies (Reach 50/50, Push >= 14/20, Pick-And-Place >= 18/20), determinism
// and copies, observation layouts, reward and success, configuration errors.
#include <doctest/doctest.h>
#include <simbelief/adapters/mujoco/panda.hpp>
#include <simbelief/env/bamdp_wrapper.hpp>

#include "adapters/panda_backend_checks.hpp"
#include "env/config_error_check.hpp"
#include "support/allocation_counter.hpp"

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace sb = simbelief;
namespace pa = simbelief::panda;
using sb::test::config_error_message;
using sb::test::contains;

namespace mujoco_panda_test {
using namespace sb::test::panda_checks;
Eigen::Vector3d vec(const mjtNum* p) { return Eigen::Vector3d(p[0], p[1], p[2]); }
}  // namespace mujoco_panda_test
using namespace mujoco_panda_test;

TEST_CASE("MuJoCo Panda: the generated MJCF has our FK's frames, the table's masses and limits") {
  pa::MujocoPandaObjectBackend b;
  const mjModel* m = b.sim().model();
  mjData* d = b.sim().data();
  CHECK(m->nq == 9 + 7);
  CHECK(m->nv == 9 + 6);
  CHECK(m->nu == 9);
  CHECK(m->opt.timestep == pa::substep_dt);
  CHECK(m->opt.integrator == mjINT_IMPLICIT);
  CHECK(m->opt.cone == mjCONE_ELLIPTIC);
  CHECK(m->opt.impratio == 10.0);
  CHECK(pa::MujocoPandaBackend().sim().model()->nq == 9);  // Reach: no cube
  for (int i = 0; i < pa::arm_dof; ++i) {
    const std::string link = "link" + std::to_string(i + 1);
    const int body = b.sim().body_id(link.c_str());
    CHECK(m->body_mass[body] == pa::joints[std::size_t(i)].link_mass);
    CHECK(m->jnt_range[2 * i] == pa::joints[std::size_t(i)].lower);
    CHECK(m->jnt_range[2 * i + 1] == pa::joints[std::size_t(i)].upper);
    CHECK(m->actuator_forcerange[2 * i + 1] == pa::max_forces[std::size_t(i)]);
  }
  CHECK(m->body_mass[b.sim().body_id("hand")] == pa::hand_mass);
  CHECK(m->body_mass[b.sim().body_id("cube")] == doctest::Approx(pa::cube_mass).epsilon(1e-12));
  CHECK(m->actuator_forcerange[2 * 8 + 1] == pa::finger_max_force);

  // The neutral grasp point (panda-gym's initial end-effector observation).
  b.reset(pa::neutral_arm(), Eigen::Vector2d::Zero());
  const Eigen::Vector3d grasp = vec(d->site_xpos + 3 * b.grasp_site());
  CHECK((grasp - Eigen::Vector3d(0.0384, 0.0, 0.1974)).norm() < 1e-4);
  CHECK((grasp - pa::grasp_point(pa::neutral_arm())).norm() < 1e-12);

  sb::Rng rng{3};
  const int left = b.sim().body_id("left_finger"), right = b.sim().body_id("right_finger");
  for (int k = 0; k < 5; ++k) {
    const pa::ArmVector q = random_arm(rng);
    const Eigen::Vector2d fingers(sb::uniform(rng, 0.0, 0.04), sb::uniform(rng, 0.0, 0.04));
    b.reset(q, fingers);  // ends with mj_forward
    const pa::ArmFrames f = pa::forward_kinematics(q);
    for (int i = 0; i < pa::arm_dof; ++i) {
      const std::string link = "link" + std::to_string(i + 1);
      const int body = b.sim().body_id(link.c_str());
      CHECK((vec(d->xpos + 3 * body) - f.joint_origin[std::size_t(i)]).norm() < 1e-12);
      CHECK((vec(d->xaxis + 3 * i) - f.joint_axis[std::size_t(i)]).norm() < 1e-12);
    }
    CHECK((vec(d->site_xpos + 3 * b.grasp_site()) - f.grasp_point).norm() < 1e-12);
    const Eigen::Vector3d finger_base = f.hand_position + pa::finger_offset * f.hand_rotation.col(2);
    CHECK((vec(d->xpos + 3 * left) - (finger_base + fingers(0) * f.hand_rotation.col(1))).norm() < 1e-12);
    CHECK((vec(d->xpos + 3 * right) - (finger_base - fingers(1) * f.hand_rotation.col(1))).norm() < 1e-12);
    CHECK(b.joint_positions() == q);
    CHECK(b.finger_positions() == fingers);
  }
  // The text is generated from the table and the config.
  const std::string xml = pa::panda_mjcf({}, true);
  CHECK(contains(xml, "integrator=\"implicit\""));
  CHECK(contains(xml, "solref=\"0.004 1\" solimp=\"0.95 0.99 0.001\""));
  CHECK(contains(xml, "<freejoint name=\"cube\"/>"));
  CHECK_FALSE(contains(pa::panda_mjcf({}, false), "cube"));
  CHECK(contains(pa::panda_mjcf({.implicit_integrator = false}, false), "integrator=\"Euler\""));
}

TEST_CASE("MuJoCo Panda: joint tracking under the servos with gravity compensation") {
  SUBCASE("holding the neutral pose: no drift with compensation, the arm sinks without it") {
    pa::MujocoPandaBackend b;
    b.reset(pa::neutral_arm(), Eigen::Vector2d::Zero());
    for (int t = 0; t < 25; ++t) b.step();
    CHECK((b.joint_positions() - pa::neutral_arm()).cwiseAbs().maxCoeff() < 1e-5);
    CHECK(b.joint_velocities().cwiseAbs().maxCoeff() < 1e-4);
    CHECK(b.step_duration() == doctest::Approx(0.04).epsilon(1e-15));
    // Without compensation and retargeted from the current pose every step (as the action law does
    // with a zero action), the servo's steady-state error accumulates: the grasp point sinks.
    sb::MujocoPandaReach env({}, {.gravity_compensation = false});
    sb::Rng rng{1};
    env.set_task(Eigen::Vector3d(0.0, 0.0, 0.2));
    env.reset(rng);
    for (int t = 0; t < 25; ++t) env.step(Eigen::Vector3d::Zero());
    CHECK(env.ee_position().z() < pa::grasp_point(pa::neutral_arm()).z() - 0.002);
    sb::MujocoPandaReach compensated;
    compensated.set_task(Eigen::Vector3d(0.0, 0.0, 0.2));
    compensated.reset(rng);
    for (int t = 0; t < 25; ++t) compensated.step(Eigen::Vector3d::Zero());
    CHECK(std::abs(compensated.ee_position().z() - pa::grasp_point(pa::neutral_arm()).z()) < 1e-4);
  }
  SUBCASE("a small joint step: one env step closes most of the error") {
    pa::MujocoPandaBackend b;
    b.reset(pa::neutral_arm(), Eigen::Vector2d::Zero());
    const pa::ArmVector target = pa::neutral_arm() + pa::ArmVector::Constant(0.02);
    b.set_targets({target, Eigen::Vector2d(0.01, 0.01)});
    b.step();
    for (int i = 0; i < pa::arm_dof; ++i) {
      const double closed = (b.joint_positions()(i) - pa::neutral_arm()(i)) / 0.02;
      CHECK(closed > 0.4);  // from rest: joint 5's 12 N m limit bounds its acceleration
      CHECK(closed < 1.05);
    }
    CHECK(b.finger_positions()(0) > 0.005);
    CHECK(b.finger_positions()(0) <= 0.0101);
    CHECK(std::abs(b.finger_positions()(0) - b.finger_positions()(1)) < 1e-4);  // independent servos, as panda-gym's
    for (int t = 0; t < 10; ++t) b.step();
    CHECK((b.joint_positions() - target).cwiseAbs().maxCoeff() < 1e-4);
    CHECK((b.finger_positions() - Eigen::Vector2d(0.01, 0.01)).cwiseAbs().maxCoeff() < 1e-4);
  }
  SUBCASE("panda-gym's action a = (1, 0, 0) moves the grasp point by 3.3-4.0 cm per step after the first") {
    sb::MujocoPandaReach env;
    sb::Rng rng{1};
    env.set_task(Eigen::Vector3d(0.1, 0.0, 0.1));
    env.reset(rng);
    Eigen::VectorXd a(3);
    a << 1, 0, 0;
    for (int t = 0; t < 4; ++t) {
      const Eigen::Vector3d before = env.ee_position();
      env.step(a);
      const double dx = env.ee_position().x() - before.x();
      if (t == 0) {
        CHECK(dx > 0.002);  // from rest: the force limits bound the first step's acceleration
      } else {
        CHECK(dx > 0.033);
        CHECK(dx < 0.040);
      }
    }
  }
  SUBCASE("the joint limits hold: joint 4 stays inside its range against a target beyond it") {
    pa::MujocoPandaBackend b;
    b.reset(pa::neutral_arm(), Eigen::Vector2d::Zero());
    pa::ArmVector target = pa::neutral_arm();
    target(3) = 0.5;  // beyond joint 4's upper limit -0.0698
    b.set_targets({target, Eigen::Vector2d::Zero()});
    for (int t = 0; t < 30; ++t) b.step();
    // MuJoCo's limits are soft (solreflimit "0.02 1" by default): the saturated 87 N m servo pushes
    // joint 4 about 6 mrad past its limit.
    CHECK(b.joint_positions()(3) < pa::joints[3].upper + 1e-2);
    CHECK(b.joint_positions()(3) > -0.2);
  }
}

TEST_CASE("MuJoCo Panda: scripted Reach succeeds on 50 of 50 tasks") {
  const auto s = scripted_successes<sb::MujocoPandaReachTasks>({}, 50, ReachPolicy{}, "MuJoCo scripted Reach");
  CHECK(s.any == 50);
  CHECK(s.last == 50);
}

TEST_CASE("MuJoCo Panda: scripted Push succeeds on at least 14 of 20 tasks, with and without the z remap") {
  for (const bool z_remap : {false, true}) {
    const char* label = z_remap ? "MuJoCo scripted Push (z remap on)" : "MuJoCo scripted Push (z remap off)";
    const auto s = scripted_successes<sb::MujocoPandaPushTasks>({.env = {.z_remap = z_remap}}, 20, PushPolicy{}, label);
    CHECK(s.any >= 14);
  }
}

TEST_CASE("MuJoCo Panda: scripted Pick-And-Place succeeds on at least 18 of 20 tasks") {
  const char* label = "MuJoCo scripted Pick-And-Place";
  const auto s = scripted_successes<sb::MujocoPandaPickAndPlaceTasks>({}, 20, PickAndPlacePolicy{}, label);
  CHECK(s.any >= 18);
}

TEST_CASE("MuJoCo Panda: equal seeds give identical trajectories; episodes do not depend on earlier ones") {
  check_determinism<sb::MujocoPandaPickAndPlaceTasks, sb::MujocoPandaPush>();
}

TEST_CASE("MuJoCo Panda: copies (model and data, warm start included) continue bit-identically; moves") {
  const pa::ObjectTask task{.goal = {0.05, -0.06, 0.02}, .object_start = {0.0, 0.0, 0.02}};
  sb::MujocoPandaPickAndPlace env;
  env.set_task(task);
  sb::Rng rng{9};
  env.reset(rng);
  sb::MujocoPandaPickAndPlace copy = env;
  sb::Rng ra{4}, rb{4};
  for (int t = 0; t < 20; ++t) {
    env.step(random_action(ra, 4));
    copy.step(random_action(rb, 4));
  }
  CHECK(env.observation() == copy.observation());
  sb::MujocoPandaPickAndPlace mid = env;  // mid-episode: bit-identical too (unlike the Bullet backend)
  for (int t = 0; t < 5; ++t) {
    const Eigen::VectorXd a = random_action(ra, 4);
    env.step(a);
    mid.step(a);
  }
  CHECK(mid.observation() == env.observation());
  // Copy assignment and a move.
  pa::MujocoPandaObjectBackend b1, b2;
  b1.reset(pa::neutral_arm(), Eigen::Vector2d::Zero());
  b1.reset_object(Eigen::Vector3d(0, 0, 0.02), Eigen::Quaterniond::Identity());
  b2 = b1;
  pa::MujocoPandaObjectBackend b3 = std::move(b1);
  b2.step();
  b3.step();
  CHECK(b3.joint_positions() == b2.joint_positions());
  CHECK(b3.object_state().position == b2.object_state().position);
}

TEST_CASE("MuJoCo Panda: step and reset allocate nothing after warm-up") {
  sb::MujocoPandaPickAndPlace env;
  env.set_task({.goal = {0.05, -0.06, 0.08}, .object_start = {0.0, 0.0, 0.02}});
  sb::Rng rng{2};
  env.reset(rng);
  Eigen::VectorXd a(4);
  a << 0.3, -0.2, -0.5, 1.0;
  env.step(a);
  sb::test::AllocationScope scope;
  for (int t = 0; t < 20; ++t) env.step(a);
  env.reset(rng);
  env.step(a);
  CHECK(scope.count() == 0);
}

TEST_CASE("MuJoCo Panda: observation layouts of the three tasks") {
  sb::Rng rng{5};
  const pa::ObjectTask task{.goal = {0.05, -0.06, 0.02}, .object_start = {-0.03, 0.04, 0.02}};
  SUBCASE("Reach: ee 3, ee velocity 3 (J q-dot), goal 3") {
    sb::MujocoPandaReach env;
    CHECK(env.observation_dim() == 9);
    CHECK(sb::MujocoPandaReach({.goal_in_obs = false}).observation_dim() == 6);
    env.set_task(Eigen::Vector3d(0.1, -0.1, 0.2));
    const Eigen::VectorXd o0 = env.reset(rng);
    CHECK((o0.head<3>() - Eigen::Vector3d(0.0384, 0.0, 0.1974)).norm() < 1e-4);
    CHECK(o0.segment<3>(3) == Eigen::Vector3d::Zero());
    env.step(Eigen::Vector3d(1, 0, 0));
    env.step(Eigen::Vector3d(1, 0, 0));
    const Eigen::VectorXd& o = env.observation();
    const pa::ArmVector& q = env.backend().joint_positions();
    CHECK(o.head<3>() == pa::grasp_point(q));
    CHECK((o.segment<3>(3) - pa::jacobian(q).topRows<3>() * env.backend().joint_velocities()).norm() < 1e-12);
    CHECK(o.segment<3>(3).x() > 0.1);  // moving along +x
    CHECK(o.tail<3>() == Eigen::Vector3d(0.1, -0.1, 0.2));
  }
  SUBCASE("Push: ee 6, cube position 3, Euler 3, linear and angular velocity 3 + 3, goal 3") {
    sb::MujocoPandaPush env({.z_remap = false});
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
    CHECK(std::abs(env.finger_width()) < 1e-6);  // blocked gripper, held at 0 by its servos
  }
  SUBCASE("Pick-And-Place: ee 6, width 1, cube 12, goal 3; the 4th action opens the fingers") {
    sb::MujocoPandaPickAndPlace env;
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
  SUBCASE("the cube's twist is in the world frame (MuJoCo's free joint has its angular velocity in the body frame)") {
    pa::MujocoPandaObjectBackend b;
    b.reset(pa::neutral_arm(), Eigen::Vector2d::Zero());
    const Eigen::Quaterniond tilted(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
    b.reset_object(Eigen::Vector3d(0.1, 0.1, 0.1), tilted);  // dropped from 10 cm on a corner, turned
    for (int t = 0; t < 4; ++t) b.step();                   // it lands, tumbles
    const pa::ObjectState s = b.object_state();
    CHECK(s.angular_velocity.norm() > 0.1);
    const mjModel* m = b.sim().model();
    mjData* d = b.sim().data();
    mj_forward(m, d);  // derived quantities of the current state (qpos, qvel unchanged)
    mjtNum v[6];
    mj_objectVelocity(m, d, mjOBJ_BODY, b.sim().body_id("cube"), v, 0);  // [angular, linear], world frame
    CHECK((Eigen::Vector3d(v[0], v[1], v[2]) - s.angular_velocity).norm() < 1e-9);
    CHECK((Eigen::Vector3d(v[3], v[4], v[5]) - s.linear_velocity).norm() < 1e-9);
    const Eigen::Quaterniond q(d->xquat[4 * b.sim().body_id("cube")], d->xquat[4 * b.sim().body_id("cube") + 1],
                               d->xquat[4 * b.sim().body_id("cube") + 2], d->xquat[4 * b.sim().body_id("cube") + 3]);
    CHECK(q.angularDistance(s.orientation) < 1e-9);
  }
}

TEST_CASE("MuJoCo Panda: reward and success come from the cube (Push, Pick-And-Place) after the step") {
  sb::Rng rng{5};
  SUBCASE("goal at the cube's start: reward 0 and success with zero actions") {
    sb::MujocoPandaPush env({.z_remap = false});
    env.set_task({.goal = {0.02, 0.03, 0.02}, .object_start = {0.02, 0.03, 0.02}});
    env.reset(rng);
    for (int t = 0; t < 5; ++t) {
      const sb::StepResult r = env.step(Eigen::Vector3d(0, 0, 0));
      CHECK(r.reward == 0.0);
      CHECK(r.success);
    }
  }
  SUBCASE("goal 0.15 away: reward -1, no success; moving the hand alone changes nothing") {
    sb::MujocoPandaPickAndPlace env;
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
    // zero step; the second run puts the goal exactly 0.05 beside that point (along x, where the cube's
    // coordinate is tiny, so that some double difference rounds to 0.05 exactly).
    const Eigen::Vector3d start(0.0, 0.0, 0.02);
    sb::MujocoPandaPush probe({.z_remap = false});
    probe.set_task({.goal = {0.1, 0.1, 0.02}, .object_start = start});
    probe.reset(rng);
    probe.step(Eigen::Vector3d(0, 0, 0));
    const Eigen::Vector3d p = probe.backend().object_state().position;
    Eigen::Vector3d goal = p;
    goal.x() = p.x() + 0.05;
    for (int k = 0; k < 64 && (goal - p).norm() != 0.05; ++k) {
      goal.x() = std::nextafter(goal.x(), (goal - p).norm() < 0.05 ? 1.0 : -1.0);
    }
    REQUIRE((goal - p).norm() == 0.05);
    sb::MujocoPandaPush env({.z_remap = false});
    env.set_task({.goal = goal, .object_start = start});
    env.reset(rng);
    const sb::StepResult r = env.step(Eigen::Vector3d(0, 0, 0));
    CHECK(env.backend().object_state().position == p);
    CHECK(env.distance_to_goal() == 0.05);
    CHECK(r.reward == 0.0);
    CHECK_FALSE(r.success);
  }
}

TEST_CASE("MuJoCo Panda: invalid backend configurations throw ConfigError naming the field and value") {
  CHECK(config_error_message([] { pa::MujocoPandaBackend b({.substeps = 0}); }) ==
        "MujocoPandaBackend::Config: substeps must be >= 1, got 0");
  CHECK(config_error_message([] { pa::MujocoPandaObjectBackend b({.substep_dt = 0.0}); }) ==
        "MujocoPandaBackend::Config: substep_dt must be > 0 and finite, got 0");
  CHECK(config_error_message([] { pa::MujocoPandaBackend b({.contact_condim = 5}); }) ==
        "MujocoPandaBackend::Config: contact_condim must be 3, 4 or 6, got 5");
  CHECK(config_error_message([] { pa::MujocoPandaBackend b({.contact_solimp = {0.95, 1.5, 0.001}}); }) ==
        "MujocoPandaBackend::Config: contact_solimp[1] must be in (0, 1), got 1.5");
  CHECK(config_error_message([] { pa::MujocoPandaBackend b({.finger_damping = -1.0}); }) ==
        "MujocoPandaBackend::Config: finger_damping must be >= 0 and finite, got -1");
  sb::Rng rng{1};
  CHECK(contains(config_error_message([&] { sb::MujocoPandaPushTasks t({.backend = {.arm_kp = -1.0}}, rng); }),
                 "MujocoPandaBackend::Config: arm_kp must be > 0 and finite, got -1"));
}
