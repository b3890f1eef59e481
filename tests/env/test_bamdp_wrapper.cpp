// SPDX-License-Identifier: MIT
// BamdpWrapper<PointRobot> (docs/algorithm.md §6.1, §5.3, §8 B6, §9 item 12).
#include <doctest/doctest.h>
#include <simbelief/env/bamdp_wrapper.hpp>
#include <simbelief/env/point_robot.hpp>

#include "config_error_check.hpp"

#include <limits>
#include <stdexcept>
#include <vector>

namespace sb = simbelief;
using sb::test::config_error_message;
using sb::test::contains;
using Wrapped = sb::BamdpWrapper<sb::PointRobot>;

static_assert(sb::Environment<Wrapped>);
static_assert(std::same_as<Wrapped::Task, Eigen::Vector2d>);

namespace {
Eigen::VectorXd vec2(double x, double y) { return Eigen::Vector2d(x, y); }

Wrapped make_wrapper(sb::Index horizon, sb::Index episodes, bool fix = false) {
  sb::PointRobotConfig env;
  env.episode_length = horizon;
  return Wrapped(sb::PointRobot(env), {.episodes_per_task = episodes, .fix_inner_boundary = fix});
}

bool in_start_box(const Eigen::VectorXd& o, const sb::PointRobotConfig& c = {}) {
  return o(0) >= c.start_x_low && o(0) <= c.start_x_high && o(1) >= c.start_y_low && o(1) <= c.start_y_high;
}
}  // namespace

TEST_CASE("BamdpWrapper: dimensions, policy-space box and meta-episode length") {
  const Wrapped w(sb::PointRobot{});
  CHECK(w.observation_dim() == 3);
  CHECK(w.action_dim() == 2);
  CHECK(w.episodes_per_task() == 2);
  CHECK(w.episode_length() == 120);
  CHECK(w.action_low() == vec2(-1.0, -1.0));
  CHECK(w.action_high() == vec2(1.0, 1.0));
  CHECK_FALSE(w.config().fix_inner_boundary);
  CHECK(w.inner().action_high() == vec2(0.1, 0.1));
}

TEST_CASE("BamdpWrapper: action mapping (docs/algorithm.md §9 item 12)") {
  Wrapped w(sb::PointRobot{});
  const Eigen::VectorXd m = w.map_action(vec2(1.0, -0.5));
  CHECK(m(0) == doctest::Approx(0.1).epsilon(1e-12));
  CHECK(m(1) == doctest::Approx(-0.05).epsilon(1e-12));
  CHECK(w.map_action(vec2(-1.0, 0.0)).isApprox(vec2(-0.1, 0.0), 1e-12));
  CHECK(w.map_action(vec2(3.0, -7.0)) == vec2(0.1, -0.1));  // clipped to [lb, ub]

  sb::Rng rng{21};
  w.reset(rng);
  const Eigen::Vector2d before = w.inner().state();
  w.step(vec2(1.0, -0.5));
  const Eigen::Vector2d moved = w.inner().state() - before;
  CHECK(moved.x() == doctest::Approx(0.1).epsilon(1e-12));
  CHECK(moved.y() == doctest::Approx(-0.05).epsilon(1e-12));
  CHECK(w.observation().head(2) == Eigen::VectorXd(w.inner().state()));
}

TEST_CASE("BamdpWrapper: done flag exactly on steps H, 2H, ...; BAMDP done only at N*H") {
  for (const sb::Index episodes : {2, 3}) {
    const sb::Index horizon = 60;
    Wrapped w = make_wrapper(horizon, episodes);
    sb::Rng rng{static_cast<std::uint64_t>(episodes)};
    const Eigen::VectorXd& first = w.reset(rng);
    CHECK(first(2) == 0.0);
    CHECK(w.episode_index() == 0);
    CHECK(w.step_in_episode() == 0);
    int flags = 0, dones = 0;
    for (sb::Index t = 1; t <= episodes * horizon; ++t) {
      const Eigen::VectorXd a = vec2(sb::uniform(rng, -1.0, 1.0), sb::uniform(rng, -1.0, 1.0));
      const sb::StepResult r = w.step(a);
      const bool boundary = t % horizon == 0;
      CHECK(w.observation()(2) == (boundary ? 1.0 : 0.0));
      CHECK(w.inner_done() == boundary);
      CHECK(r.done == (t == episodes * horizon));
      CHECK(w.episode_index() == (t - 1) / horizon);
      CHECK(w.step_in_episode() == (t - 1) % horizon + 1);
      CHECK(w.total_steps() == t);
      flags += boundary ? 1 : 0;
      dones += r.done ? 1 : 0;
    }
    CHECK(flags == episodes);
    CHECK(dones == 1);
    CHECK(w.done());
    CHECK(w.episode_index() == episodes - 1);
    CHECK_FALSE(w.inner_reset());  // no inner reset once the BAMDP is over
    CHECK_THROWS_AS(w.step(vec2(0.0, 0.0)), std::logic_error);
    w.reset(rng);  // a new meta-episode starts cleanly
    CHECK_FALSE(w.done());
    CHECK(w.total_steps() == 0);
  }
}

TEST_CASE("BamdpWrapper: inner reset keeps the task and gives a start obs with flag 0 in the start box") {
  Wrapped w = make_wrapper(4, 3);
  sb::Rng rng{5};
  w.set_task({0.5, 0.5});
  w.reset(rng);
  for (int t = 0; t < 4; ++t) w.step(vec2(1.0, 1.0));
  for (int k = 0; k < 2; ++k) {  // the two inner boundaries before the BAMDP done (t = 4, 8)
    REQUIRE(w.inner_done());
    REQUIRE(w.inner_reset());
    const Eigen::VectorXd terminal = w.observation();
    const Eigen::VectorXd start = w.start_observation();
    CHECK(terminal(2) == 1.0);
    CHECK(start(2) == 0.0);
    CHECK(in_start_box(start));
    CHECK(start.head(2) == Eigen::VectorXd(w.inner().state()));  // the simulator is already reset
    CHECK(start.head(2) != terminal.head(2));
    CHECK(w.inner().goal() == Eigen::Vector2d(0.5, 0.5));        // same task
    CHECK(w.inner().steps() == 0);
    // The first step of the next episode moves from the new start (zero action: stays there).
    w.step(vec2(0.0, 0.0));
    CHECK(w.observation().head(2) == start.head(2));
    CHECK(w.observation()(2) == 0.0);
    CHECK(w.episode_index() == k + 1);
    CHECK_FALSE(w.inner_reset());
    for (int t = 1; t < 4; ++t) w.step(vec2(0.0, 0.0));
    CHECK(w.inner_done());
  }
  CHECK(w.done());
  CHECK_FALSE(w.inner_reset());
}

TEST_CASE("BamdpWrapper: acting_observation follows fix_inner_boundary (docs/algorithm.md §8 B6)") {
  for (const bool fix : {false, true}) {
    Wrapped w = make_wrapper(3, 2, fix);
    sb::Rng rng{17};
    w.reset(rng);
    CHECK(&w.acting_observation() == &w.observation());
    w.step(vec2(0.2, 0.2));
    CHECK(w.acting_observation() == w.observation());
    w.step(vec2(0.2, 0.2));
    w.step(vec2(0.2, 0.2));  // inner boundary
    REQUIRE(w.inner_reset());
    if (fix) {
      CHECK(w.acting_observation() == w.start_observation());
      CHECK(w.acting_observation()(2) == 0.0);
    } else {
      CHECK(w.acting_observation() == w.observation());
      CHECK(w.acting_observation()(2) == 1.0);
    }
    for (int t = 0; t < 3; ++t) w.step(vec2(0.2, 0.2));
    CHECK(w.done());
    CHECK(w.acting_observation() == w.observation());  // BAMDP done: no reset, terminal obs either way
    CHECK(w.observation()(2) == 1.0);
  }
}

TEST_CASE("BamdpWrapper: reward and success come from the inner step") {
  Wrapped w = make_wrapper(10, 2);
  sb::Rng rng{8};
  w.set_task({0.0, 0.0});
  w.reset(rng);
  w.inner().set_state({0.3, 0.0});
  sb::StepResult r = w.step(vec2(0.0, 0.0));  // policy 0 -> env move 0; distance 0.3 exactly
  CHECK(r.reward == 1.0);
  CHECK(r.success);
  w.inner().set_state({2.0, 0.0});
  r = w.step(vec2(0.0, 0.0));
  CHECK(r.reward == 0.0);
  CHECK_FALSE(r.success);
}

TEST_CASE("BamdpWrapper: set_task takes effect at the next reset, not at an inner reset") {
  Wrapped w = make_wrapper(2, 2);
  sb::Rng rng{1};
  w.set_task({1.0, 0.0});
  w.reset(rng);
  CHECK(w.inner().goal() == Eigen::Vector2d(1.0, 0.0));
  w.set_task({0.0, 1.0});
  w.step(vec2(0.0, 0.0));
  w.step(vec2(0.0, 0.0));  // inner reset
  CHECK(w.inner().goal() == Eigen::Vector2d(1.0, 0.0));
  w.reset(rng);
  CHECK(w.inner().goal() == Eigen::Vector2d(0.0, 1.0));
}

TEST_CASE("BamdpWrapper: reset takes exactly one draw of the caller's Rng") {
  Wrapped w(sb::PointRobot{});
  sb::Rng rng{99}, expected{99};
  w.reset(rng);
  expected.discard(1);
  CHECK(rng == expected);
}

TEST_CASE("BamdpWrapper: same seed -> same trajectory, different seed -> different; copies continue alike") {
  auto rollout = [](std::uint64_t seed) {
    sb::Rng rng{seed};
    const sb::PointRobotTasks tasks({}, rng);
    Wrapped w(tasks.make_environment());
    std::vector<double> out;
    for (int m = 0; m < 2; ++m) {
      w.set_task(tasks.task(tasks.train_tasks()[static_cast<std::size_t>(m)]));
      w.reset(rng);
      for (sb::Index t = 0; t < w.episode_length(); ++t) {
        const sb::StepResult r = w.step(vec2(sb::uniform(rng, -1.0, 1.0), sb::uniform(rng, -1.0, 1.0)));
        out.push_back(r.reward);
        for (sb::Index i = 0; i < 3; ++i) out.push_back(w.observation()(i));
        out.push_back(w.start_observation()(0));
      }
    }
    return out;
  };
  CHECK(rollout(73) == rollout(73));
  CHECK(rollout(73) != rollout(74));

  Wrapped a = make_wrapper(5, 3);
  sb::Rng rng{3};
  a.reset(rng);
  for (int t = 0; t < 4; ++t) a.step(vec2(0.5, 0.5));
  Wrapped b = a;  // deep copy including the wrapper's own Rng
  for (int t = 0; t < 8; ++t) {
    a.step(vec2(-0.5, 0.25));
    b.step(vec2(-0.5, 0.25));
    CHECK(a.observation() == b.observation());
    CHECK(a.start_observation() == b.start_observation());
  }
}

TEST_CASE("BamdpWrapper: invalid actions throw std::invalid_argument and change nothing") {
  Wrapped w = make_wrapper(5, 2);
  sb::Rng rng{6};
  w.reset(rng);
  w.step(vec2(0.1, 0.1));
  const Eigen::VectorXd obs = w.observation();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(w.step(vec2(nan, 0.0)), std::invalid_argument);
  CHECK_THROWS_AS(w.step(vec2(0.0, -std::numeric_limits<double>::infinity())), std::invalid_argument);
  CHECK_THROWS_AS(w.step(Eigen::VectorXd::Zero(3)), std::invalid_argument);
  CHECK_THROWS_WITH(w.step(Eigen::VectorXd::Zero(1)), doctest::Contains("expected 2"));
  CHECK(w.total_steps() == 1);
  CHECK(w.step_in_episode() == 1);
  CHECK(w.observation() == obs);
  CHECK(w.inner().steps() == 1);
}

TEST_CASE("BamdpWrapper: invalid Config throws ConfigError naming class and field") {
  for (const sb::Index n : {0, -2}) {
    const std::string m = config_error_message([n] { Wrapped w(sb::PointRobot{}, {.episodes_per_task = n}); });
    CHECK(contains(m, "BamdpWrapper::Config: episodes_per_task"));
    CHECK(contains(m, "got " + std::to_string(n)));
  }
}
