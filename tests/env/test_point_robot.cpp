// SPDX-License-Identifier: MIT
// PointRobot, PointRobotTasks and permutation_split (docs/algorithm.md §5.1, §6.2, §6.6, §9 item 11).
#include <doctest/doctest.h>
#include <simbelief/env/point_robot.hpp>
#include <simbelief/env/task_split.hpp>

#include "config_error_check.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <stdexcept>
#include <vector>

namespace sb = simbelief;
using sb::test::config_error_message;
using sb::test::contains;

namespace {
Eigen::VectorXd vec2(double x, double y) { return Eigen::Vector2d(x, y); }

// A robot whose goal is `goal`, reset once so the goal is active, placed at `state`.
sb::PointRobot robot_at(const Eigen::Vector2d& goal, const Eigen::Vector2d& state, sb::PointRobotConfig c = {}) {
  sb::PointRobot env(c);
  sb::Rng rng{1};
  env.set_task(goal);
  env.reset(rng);
  env.set_state(state);
  return env;
}

bool in_start_box(const Eigen::VectorXd& s, const sb::PointRobotConfig& c = {}) {
  return s(0) >= c.start_x_low && s(0) <= c.start_x_high && s(1) >= c.start_y_low && s(1) <= c.start_y_high;
}
}  // namespace

TEST_CASE("PointRobot: dimensions, action box and defaults") {
  const sb::PointRobot env;
  CHECK(env.observation_dim() == 2);
  CHECK(env.action_dim() == 2);
  CHECK(env.episode_length() == 60);
  CHECK(env.action_low() == vec2(-0.1, -0.1));
  CHECK(env.action_high() == vec2(0.1, 0.1));
  CHECK(env.config().sparse);
  CHECK(env.config().goal_radius == 0.3);
}

TEST_CASE("PointRobot: sparse reward boundary is inclusive (docs/algorithm.md §9 item 11)") {
  const Eigen::Vector2d goal(0.0, 0.0);
  SUBCASE("distance 0.3 exactly -> reward 1 and goal state") {
    sb::PointRobot env = robot_at(goal, {0.3, 0.0});
    const sb::StepResult r = env.step(vec2(0.0, 0.0));
    CHECK(env.distance_to_goal(env.state()) == 0.3);
    CHECK(r.reward == 1.0);
    CHECK(r.success);
    CHECK(env.is_goal_state());
  }
  SUBCASE("distance 0.3001 -> reward 0, not a goal state") {
    sb::PointRobot env = robot_at(goal, {0.0, -0.3001});
    const sb::StepResult r = env.step(vec2(0.0, 0.0));
    CHECK(r.reward == 0.0);
    CHECK_FALSE(r.success);
  }
  SUBCASE("reward is computed from the next state") {
    sb::PointRobot env = robot_at({1.0, 0.0}, {0.55, 0.0});  // 0.45 away
    CHECK(env.step(vec2(0.1, 0.0)).reward == 0.0);           // 0.35 away
    CHECK(env.step(vec2(0.1, 0.0)).reward == 1.0);           // 0.25 away
  }
}

TEST_CASE("PointRobot: dense reward is minus the distance; success keeps the radius test") {
  sb::PointRobotConfig c;
  c.sparse = false;
  sb::PointRobot env = robot_at({0.0, 0.0}, {0.3, 0.4}, c);
  sb::StepResult r = env.step(vec2(0.0, 0.0));
  CHECK(r.reward == doctest::Approx(-0.5).epsilon(1e-12));
  CHECK_FALSE(r.success);
  env.set_state({0.1, 0.1});
  r = env.step(vec2(0.1, -0.1));
  CHECK(r.reward == doctest::Approx(-0.2).epsilon(1e-12));
  CHECK(r.success);
}

TEST_CASE("PointRobot: actions are clipped to the box; dynamics s' = s + clip(a)") {
  sb::PointRobot env = robot_at({5.0, 5.0}, {0.25, -0.5});
  env.step(vec2(0.5, -3.0));
  CHECK(env.state().x() == doctest::Approx(0.35).epsilon(1e-12));
  CHECK(env.state().y() == doctest::Approx(-0.6).epsilon(1e-12));
  env.step(vec2(-0.04, 0.07));
  CHECK(env.state().x() == doctest::Approx(0.31).epsilon(1e-12));
  CHECK(env.state().y() == doctest::Approx(-0.53).epsilon(1e-12));
  CHECK(env.observation() == Eigen::VectorXd(env.state()));
}

TEST_CASE("PointRobot: done exactly on step episode_length, then stepping throws") {
  sb::PointRobotConfig c;
  c.episode_length = 5;
  sb::PointRobot env(c);
  sb::Rng rng{3};
  env.reset(rng);
  for (int t = 1; t <= 5; ++t) CHECK(env.step(vec2(0.01, 0.0)).done == (t == 5));
  CHECK(env.steps() == 5);
  CHECK_THROWS_AS(env.step(vec2(0.0, 0.0)), std::logic_error);
  env.reset(rng);
  CHECK(env.steps() == 0);
  CHECK_FALSE(env.step(vec2(0.0, 0.0)).done);
}

TEST_CASE("PointRobot: reset samples the start box; set_task takes effect at reset") {
  sb::PointRobot env;
  sb::Rng rng{11};
  std::set<double> xs;
  for (int i = 0; i < 200; ++i) {
    const Eigen::VectorXd& s = env.reset(rng);
    REQUIRE(s.size() == 2);
    CHECK(in_start_box(s));
    xs.insert(s(0));
  }
  CHECK(xs.size() == 200);
  env.set_task({1.0, 0.0});
  CHECK(env.goal() == Eigen::Vector2d(0.0, 0.0));
  env.reset(rng);
  CHECK(env.goal() == Eigen::Vector2d(1.0, 0.0));
}

TEST_CASE("PointRobot: invalid actions throw std::invalid_argument and are not applied") {
  sb::PointRobot env = robot_at({0.0, 0.0}, {0.2, 0.2});
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  CHECK_THROWS_AS(env.step(vec2(nan, 0.0)), std::invalid_argument);
  CHECK_THROWS_AS(env.step(vec2(0.0, inf)), std::invalid_argument);
  CHECK_THROWS_AS(env.step(Eigen::VectorXd::Zero(3)), std::invalid_argument);
  CHECK_THROWS_WITH(env.step(Eigen::VectorXd::Zero(1)), doctest::Contains("expected 2"));
  CHECK(env.state() == Eigen::Vector2d(0.2, 0.2));
  CHECK(env.steps() == 0);
}

TEST_CASE("PointRobot: invalid Configs throw ConfigError naming class, field and value") {
  auto make = [](sb::PointRobotConfig c) { return [c] { sb::PointRobot env(c); }; };
  sb::PointRobotConfig c;
  c.goal_radius = -1.0;
  const std::string m = config_error_message(make(c));
  CHECK(contains(m, "PointRobot::Config: goal_radius"));
  CHECK(contains(m, "got -1"));
  c = {};
  c.goal_radius = 0.0;
  CHECK(contains(config_error_message(make(c)), "goal_radius"));
  c = {};
  c.goal_radius = std::numeric_limits<double>::quiet_NaN();
  CHECK(contains(config_error_message(make(c)), "PointRobot::Config: goal_radius"));
  c = {};
  c.episode_length = 0;
  CHECK(contains(config_error_message(make(c)), "PointRobot::Config: episode_length"));
  c = {};
  c.action_bound = 0.0;
  CHECK(contains(config_error_message(make(c)), "PointRobot::Config: action_bound"));
  c = {};
  c.start_x_high = -2.0;
  CHECK(contains(config_error_message(make(c)), "PointRobot::Config: start_x_high"));
  c = {};
  c.start_y_low = std::numeric_limits<double>::infinity();
  CHECK(contains(config_error_message(make(c)), "PointRobot::Config: start_y_low"));
}

TEST_CASE("PointRobot: same seed -> same trajectory, different seed -> different") {
  auto rollout = [](std::uint64_t seed) {
    sb::PointRobot env;
    sb::Rng rng{seed};
    env.set_task({0.0, 1.0});
    std::vector<double> out;
    for (int ep = 0; ep < 3; ++ep) {
      env.reset(rng);
      for (int t = 0; t < 60; ++t) {
        const Eigen::Vector2d a(sb::uniform(rng, -0.1, 0.1), sb::uniform(rng, -0.1, 0.1));
        out.push_back(env.step(a).reward);
        out.push_back(env.state().x());
        out.push_back(env.state().y());
      }
    }
    return out;
  };
  CHECK(rollout(5) == rollout(5));
  CHECK(rollout(5) != rollout(6));
}

TEST_CASE("PointRobotTasks: goals lie on the upper semicircle of the configured radius") {
  for (const double radius : {1.0, 1.2}) {
    sb::Rng rng{73};
    sb::PointRobotTasksConfig c;
    c.goal_semicircle_radius = radius;
    const sb::PointRobotTasks tasks(c, rng);
    REQUIRE(tasks.num_tasks() == 100);
    std::set<double> distinct;
    for (sb::Index i = 0; i < tasks.num_tasks(); ++i) {
      const Eigen::Vector2d& g = tasks.task(i);
      CHECK(g.norm() == doctest::Approx(radius).epsilon(1e-12));
      CHECK(g.y() >= 0.0);
      CHECK(tasks.angle(i) >= 0.0);
      CHECK(tasks.angle(i) < std::acos(-1.0));
      distinct.insert(g.x());
    }
    CHECK(distinct.size() == 100);
  }
}

TEST_CASE("PointRobotTasks: train/eval split sizes, disjoint and exhaustive") {
  sb::Rng rng{73};
  const sb::PointRobotTasks tasks({}, rng);
  CHECK(tasks.train_tasks().size() == 80);
  CHECK(tasks.eval_tasks().size() == 20);
  std::vector<sb::Index> all = tasks.train_tasks();
  all.insert(all.end(), tasks.eval_tasks().begin(), tasks.eval_tasks().end());
  std::sort(all.begin(), all.end());
  std::vector<sb::Index> expected(100);
  for (sb::Index i = 0; i < 100; ++i) expected[static_cast<std::size_t>(i)] = i;
  CHECK(all == expected);  // disjoint and exhaustive
  std::vector<sb::Index> first_80(80);
  for (sb::Index i = 0; i < 80; ++i) first_80[static_cast<std::size_t>(i)] = i;
  CHECK(tasks.train_tasks() != first_80);  // a permutation, not the identity
  CHECK_THROWS_AS((void)tasks.task(100), std::out_of_range);
  CHECK_THROWS_AS((void)tasks.task(-1), std::out_of_range);
}

TEST_CASE("PointRobotTasks: same seed -> same tasks and split, different seed -> different") {
  sb::Rng a{7}, b{7}, c{8};
  const sb::PointRobotTasks ta({}, a), tb({}, b), tc({}, c);
  bool all_same = true, any_diff = false;
  for (sb::Index i = 0; i < 100; ++i) {
    all_same = all_same && ta.task(i) == tb.task(i);
    any_diff = any_diff || ta.task(i) != tc.task(i);
  }
  CHECK(all_same);
  CHECK(any_diff);
  CHECK(ta.train_tasks() == tb.train_tasks());
  CHECK(ta.eval_tasks() == tb.eval_tasks());
  CHECK(ta.train_tasks() != tc.train_tasks());
}

TEST_CASE("PointRobotTasks: make_environment uses the embedded env config; tasks drive the reward") {
  sb::Rng rng{2};
  sb::PointRobotTasksConfig c;
  c.num_tasks = 10;
  c.num_train = 8;
  c.num_eval = 2;
  c.env.sparse = false;
  c.env.episode_length = 7;
  const sb::PointRobotTasks tasks(c, rng);
  sb::PointRobot env = tasks.make_environment();
  CHECK(env.episode_length() == 7);
  env.set_task(tasks.task(3));
  env.reset(rng);
  env.set_state(tasks.task(3));
  CHECK(env.step(vec2(0.0, 0.0)).reward == 0.0);  // dense: -||s' - g|| = 0 at the goal
}

TEST_CASE("PointRobotTasks::with_radius keeps angles and split, moves the goals (OOD)") {
  sb::Rng rng{73};
  const sb::PointRobotTasks base({}, rng);
  const sb::PointRobotTasks ood = base.with_radius(1.2);
  CHECK(ood.config().goal_semicircle_radius == 1.2);
  CHECK(ood.train_tasks() == base.train_tasks());
  CHECK(ood.eval_tasks() == base.eval_tasks());
  for (sb::Index i = 0; i < base.num_tasks(); ++i) {
    CHECK(ood.angle(i) == base.angle(i));
    CHECK(ood.task(i).norm() == doctest::Approx(1.2).epsilon(1e-12));
    CHECK(ood.task(i).x() == doctest::Approx(1.2 * base.task(i).x()).epsilon(1e-12));
  }
  CHECK(contains(config_error_message([&] { (void)base.with_radius(-1.0); }),
                 "PointRobotTasks::Config: goal_semicircle_radius"));
}

TEST_CASE("PointRobotTasks: invalid Configs throw ConfigError naming class and field") {
  auto message = [](sb::PointRobotTasksConfig c) {
    return config_error_message([c] {
      sb::Rng rng{1};
      sb::PointRobotTasks tasks(c, rng);
    });
  };
  sb::PointRobotTasksConfig c;
  c.num_train = 90;  // 90 + 20 > 100
  std::string m = message(c);
  CHECK(contains(m, "PointRobotTasks::Config: num_train + num_eval"));
  CHECK(contains(m, "got 110"));
  c = {};
  c.num_tasks = 0;
  c.num_train = 0;
  c.num_eval = 0;
  CHECK(contains(message(c), "PointRobotTasks::Config: num_tasks"));
  c = {};
  c.num_eval = -1;
  CHECK(contains(message(c), "PointRobotTasks::Config: num_eval"));
  c = {};
  c.goal_semicircle_radius = std::numeric_limits<double>::quiet_NaN();
  CHECK(contains(message(c), "PointRobotTasks::Config: goal_semicircle_radius"));
  c = {};
  c.env.goal_radius = -1.0;
  m = message(c);
  CHECK(contains(m, "PointRobot::Config: goal_radius"));
  CHECK(contains(m, "got -1"));
}

TEST_CASE("permutation_split: reference split semantics and argument checks") {
  sb::Rng rng{4};
  const sb::TaskSplit s = sb::permutation_split(10, 6, 3, rng);  // one id in neither list
  CHECK(s.train.size() == 6);
  CHECK(s.eval.size() == 3);
  std::set<sb::Index> seen(s.train.begin(), s.train.end());
  seen.insert(s.eval.begin(), s.eval.end());
  CHECK(seen.size() == 9);
  CHECK(*seen.begin() >= 0);
  CHECK(*seen.rbegin() <= 9);
  // train = first num_train and eval = last num_eval of the same permutation.
  sb::Rng r1{9}, r2{9};
  const std::vector<sb::Index> perm = sb::random_permutation(10, r1);
  const sb::TaskSplit s2 = sb::permutation_split(10, 6, 3, r2);
  CHECK(s2.train == std::vector<sb::Index>(perm.begin(), perm.begin() + 6));
  CHECK(s2.eval == std::vector<sb::Index>(perm.end() - 3, perm.end()));
  CHECK_THROWS_AS(sb::permutation_split(10, 8, 3, rng), std::invalid_argument);
  CHECK_THROWS_AS(sb::permutation_split(0, 0, 0, rng), std::invalid_argument);
  CHECK_THROWS_AS(sb::permutation_split(5, -1, 2, rng), std::invalid_argument);
}
