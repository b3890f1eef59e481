// SPDX-License-Identifier: MIT
// CheetahVelSparse and CheetahVelSparseTasks (docs/environments.md §2, §6; docs/algorithm.md §6.3, §9 item 11),
// MujocoSim loading and copying.
#include <doctest/doctest.h>
#include <simbelief/adapters/mujoco/cheetah_vel_sparse.hpp>
#include <simbelief/env/bamdp_wrapper.hpp>

#include "env/config_error_check.hpp"
#include "support/allocation_counter.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

namespace sb = simbelief;
using sb::test::config_error_message;
using sb::test::contains;

namespace {
Eigen::VectorXd random_action(sb::Rng& rng, sb::Index n = 6) {
  Eigen::VectorXd a(n);
  for (sb::Index i = 0; i < n; ++i) a[i] = sb::uniform(rng, -1.0, 1.0);
  return a;
}

// Observations, rewards and done flags of `steps` random-action steps after one reset.
struct Trajectory {
  std::vector<Eigen::VectorXd> obs;
  std::vector<double> rewards;
  bool operator==(const Trajectory&) const = default;
};
template <class Env>
Trajectory rollout(Env& env, std::uint64_t seed, int steps) {
  sb::Rng rng(seed);
  Trajectory t;
  t.obs.push_back(env.reset(rng));
  for (int s = 0; s < steps; ++s) {
    const auto r = env.step(random_action(rng));
    t.obs.push_back(env.observation());
    t.rewards.push_back(r.reward);
  }
  return t;
}

std::filesystem::path write_temp(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() / name;
  std::ofstream(path) << text;
  return path;
}
}  // namespace

TEST_CASE("CheetahVelSparse: the embedded half-cheetah reproduces the golden model numbers (docs/environments.md §2)") {
  const sb::CheetahVelSparse env;
  const mjModel* m = env.sim().model();
  CHECK(m->nq == 9);
  CHECK(m->nv == 9);
  CHECK(m->nu == 6);
  CHECK(m->nbody == 8);
  CHECK(m->ngeom == 9);
  CHECK(m->opt.timestep == 0.01);
  CHECK(m->opt.integrator == mjINT_EULER);
  CHECK(env.dt() == doctest::Approx(0.05).epsilon(1e-15));
  const double masses[8] = {0, 6.2502, 1.5435, 1.5874, 1.0954, 1.4381, 1.2008, 0.8845};
  for (int b = 0; b < 8; ++b) CHECK(std::abs(m->body_mass[b] - masses[b]) < 5.1e-5);  // golden values to 4 decimals
  CHECK(mj_getTotalmass(m) == doctest::Approx(14.0).epsilon(1e-12));
  CHECK(m->body_inertia[3] == doctest::Approx(0.8971).epsilon(1e-4));
  CHECK(m->body_inertia[4] == doctest::Approx(0.8857).epsilon(1e-4));
  CHECK(m->body_inertia[5] == doctest::Approx(0.01796).epsilon(1e-3));
  const double damping[9] = {0, 0, 0, 6, 4.5, 3, 4.5, 3, 1.5};
  const double stiffness[9] = {0, 0, 0, 240, 180, 120, 180, 120, 60};
  for (int j = 0; j < 9; ++j) {
    CHECK(m->dof_damping[j] == damping[j]);
    CHECK(m->jnt_stiffness[j] == stiffness[j]);
    CHECK(m->dof_armature[j] == (j < 3 ? 0.0 : 0.1));
  }
  const double gears[6] = {120, 90, 60, 120, 60, 30};
  for (int a = 0; a < 6; ++a) {
    CHECK(m->actuator_gear[6 * a] == gears[a]);
    CHECK(m->actuator_ctrllimited[a] == 1);
    CHECK(m->actuator_ctrlrange[2 * a] == -1.0);
    CHECK(m->actuator_ctrlrange[2 * a + 1] == 1.0);
  }
  for (int g = 0; g < m->ngeom; ++g) CHECK(m->geom_friction[3 * g] == 0.4);
  // At qpos0: the torso frame origin is (0, 0, 0.7), its subtree COM (0.038, 0, 0.551).
  const mjData* d = env.sim().data();
  CHECK(d->xpos[3] == 0.0);
  CHECK(d->xpos[5] == doctest::Approx(0.7).epsilon(1e-12));
  CHECK(d->subtree_com[3] == doctest::Approx(0.038).epsilon(0.01));
  CHECK(d->subtree_com[5] == doctest::Approx(0.551).epsilon(1e-3));
}

TEST_CASE("CheetahVelSparse: reward unit cases (docs/algorithm.md §9 item 11)") {
  sb::CheetahVelSparse env;
  sb::Rng rng(1);
  env.set_task(1.0);
  env.reset(rng);
  const double ctrl = 6 * 0.25;  // a = 0.5 * 1^6 -> |a|^2 = 1.5, cost 0.075
  CHECK(env.reward(1.2, ctrl) == doctest::Approx(1.725).epsilon(1e-12));
  CHECK(env.reward(2.0, ctrl) == doctest::Approx(-0.075).epsilon(1e-12));
  CHECK(env.reward(1.5, ctrl) == doctest::Approx(1.5 - 0.075).epsilon(1e-12));  // e = 0.5 inclusive
  CHECK(env.reward(0.5, 0.0) == doctest::Approx(1.5).epsilon(1e-12));
  CHECK(env.reward(1.0, 0.0) == 2.0);
  CHECK(env.reward(1.5000001, 0.0) == 0.0);
  CHECK(env.reward(-3.0, 0.0) == 0.0);
}

TEST_CASE("CheetahVelSparse: a step's velocity and reward follow from the simulated x (frame_skip 5)") {
  sb::CheetahVelSparse env;
  sb::Rng rng(3);
  env.set_task(0.2);
  env.reset(rng);
  for (int s = 0; s < 20; ++s) {
    Eigen::VectorXd a = random_action(rng);
    a[0] = 1.7;  // clipped to 1 before it is applied and costed
    const double x0 = env.sim().data()->qpos[0];
    const sb::StepResult r = env.step(a);
    const double v = (env.sim().data()->qpos[0] - x0) / 0.05;
    CHECK(env.velocity() == doctest::Approx(v).epsilon(1e-12));
    CHECK(env.sim().data()->ctrl[0] == 1.0);
    const double e = std::abs(v - 0.2);
    const double ctrl = 1.0 + a.tail(5).squaredNorm();
    CHECK(r.reward == doctest::Approx((e <= 0.5 ? 2.0 - e : 0.0) - 0.05 * ctrl).epsilon(1e-9));
    CHECK_FALSE(r.success);
  }
  CHECK(env.sim().data()->time == doctest::Approx(20 * 0.05).epsilon(1e-12));
}

TEST_CASE("CheetahVelSparse: observation layout, reset noise and the done flag") {
  sb::CheetahVelSparse env;
  CHECK(env.observation_dim() == 20);
  CHECK(env.action_dim() == 6);
  CHECK(env.episode_length() == 200);
  sb::Rng rng(11);
  const Eigen::VectorXd obs0 = env.reset(rng);
  const mjData* d = env.sim().data();
  for (int i = 0; i < 9; ++i) CHECK(std::abs(d->qpos[i]) <= 0.1);  // qpos0 = 0, noise U(-0.1, 0.1)
  double vel_sq = 0;
  for (int i = 0; i < 9; ++i) vel_sq += d->qvel[i] * d->qvel[i];
  CHECK(vel_sq > 0);
  CHECK(vel_sq < 9 * 0.1 * 0.1 * 6);  // 0.1 N(0, 1): far below 6 sigma^2 per entry on average
  for (int i = 0; i < 8; ++i) CHECK(obs0[i] == d->qpos[i + 1]);
  for (int i = 0; i < 9; ++i) CHECK(obs0[8 + i] == d->qvel[i]);
  // The torso frame origin, not the COM: (qpos[0], 0, 0.7 + qpos[1]) at reset.
  CHECK(obs0[17] == doctest::Approx(d->qpos[0]).epsilon(1e-12));
  CHECK(obs0[18] == doctest::Approx(0.0).scale(1).epsilon(1e-12));
  CHECK(obs0[19] == doctest::Approx(0.7 + d->qpos[1]).epsilon(1e-12));
  for (int s = 1; s <= 200; ++s) {
    const sb::StepResult r = env.step(random_action(rng));
    CHECK(r.done == (s == 200));
    if (s == 100) {
      const Eigen::VectorXd& o = env.observation();
      for (int i = 0; i < 8; ++i) CHECK(o[i] == d->qpos[i + 1]);
      for (int i = 0; i < 9; ++i) CHECK(o[8 + i] == d->qvel[i]);
      for (int i = 0; i < 3; ++i) CHECK(o[17 + i] == d->xpos[3 + i]);  // as mj_step leaves it (gym's read)
      CHECK(o[17] == doctest::Approx(d->qpos[0]).epsilon(0.05));
    }
  }
  CHECK_THROWS_AS(env.step(random_action(rng)), std::logic_error);
  CHECK_THROWS_AS(env.step(Eigen::VectorXd::Zero(5)), std::invalid_argument);
  env.reset(rng);
  Eigen::VectorXd nan_action = Eigen::VectorXd::Zero(6);
  nan_action[2] = std::nan("");
  CHECK_THROWS_AS(env.step(nan_action), std::invalid_argument);
  CHECK(env.steps() == 0);
}

TEST_CASE("CheetahVelSparse: obs_velocity_scale and observe_x_position rescale the observation only") {
  sb::CheetahVelSparse ref;
  sb::CheetahVelSparse scaled({.obs_velocity_scale = 0.1, .observe_x_position = false});
  sb::Rng ra(5), rb(5);
  ref.reset(ra);
  scaled.reset(rb);
  double moved = 0;
  for (int s = 1; s <= 60; ++s) {
    const Eigen::VectorXd a = random_action(ra);
    random_action(rb);
    const sb::StepResult r1 = ref.step(a), r2 = scaled.step(a);
    CHECK(r1.reward == r2.reward);  // the dynamics and the reward use the true state
    const Eigen::VectorXd& o1 = ref.observation();
    const Eigen::VectorXd& o2 = scaled.observation();
    for (int i = 0; i < 8; ++i) CHECK(o2[i] == o1[i]);
    for (int i = 8; i < 17; ++i) CHECK(o2[i] == 0.1 * o1[i]);
    CHECK(o2[17] == 0.0);
    CHECK(o2[18] == o1[18]);
    CHECK(o2[19] == o1[19]);
    moved = std::max(moved, std::abs(o1[17]));
  }
  CHECK(moved > 0.01);  // the reference's entry 17 is the absolute x, which the option hides
  CHECK(contains(config_error_message([] { sb::CheetahVelSparse({.obs_velocity_scale = 0}); }),
                 "obs_velocity_scale must be > 0 and finite, got 0"));
}

TEST_CASE("CheetahVelSparse: 200 random steps stay finite; equal seeds give identical trajectories") {
  sb::CheetahVelSparse a, b;
  a.set_task(2.5);
  b.set_task(2.5);
  const Trajectory ta = rollout(a, 42, 200), tb = rollout(b, 42, 200);
  for (const auto& o : ta.obs) CHECK(o.allFinite());
  for (double r : ta.rewards) CHECK(std::isfinite(r));
  CHECK(ta == tb);
  sb::CheetahVelSparse c;
  c.set_task(2.5);
  CHECK_FALSE(rollout(c, 43, 200) == ta);
  // A copy is deep: it continues identically and independently.
  sb::CheetahVelSparse d;
  sb::Rng rng(5);
  d.reset(rng);
  d.step(random_action(rng));
  sb::CheetahVelSparse e = d;
  CHECK(e.sim().model() != d.sim().model());
  CHECK(e.sim().data() != d.sim().data());
  const Eigen::VectorXd act = random_action(rng);
  d.step(act);
  CHECK_FALSE(e.observation() == d.observation());
  e.step(act);
  CHECK(e.observation() == d.observation());
}

TEST_CASE("CheetahVelSparse: step allocates nothing after the first reset") {
  sb::CheetahVelSparse env;
  sb::Rng rng(2);
  env.reset(rng);
  const Eigen::VectorXd a = random_action(rng);
  env.step(a);
  sb::test::AllocationScope scope;
  for (int s = 0; s < 50; ++s) env.step(a);
  env.reset(rng);
  CHECK(scope.count() == 0);
}

TEST_CASE("CheetahVelSparse: BamdpWrapper appends the done flag; done only after N * H steps") {
  sb::BamdpWrapper<sb::CheetahVelSparse> env(sb::CheetahVelSparse{}, {.episodes_per_task = 2});
  CHECK(env.observation_dim() == 21);
  CHECK(env.episode_length() == 400);
  sb::Rng rng(9);
  env.set_task(1.0);
  env.reset(rng);
  CHECK(env.inner().target_velocity() == 1.0);
  for (int s = 1; s <= 400; ++s) {
    const sb::StepResult r = env.step(random_action(rng));
    CHECK(env.observation()[20] == ((s == 200 || s == 400) ? 1.0 : 0.0));
    CHECK(r.done == (s == 400));
  }
}

TEST_CASE("CheetahVelSparseTasks: 120 tasks split 100 / 20, v* in [0, 3), OOD ranges keep the draws") {
  sb::Rng rng(73);
  const sb::CheetahVelSparseTasks tasks({}, rng);
  CHECK(tasks.num_tasks() == 120);
  CHECK(tasks.train_tasks().size() == 100);
  CHECK(tasks.eval_tasks().size() == 20);
  std::set<sb::Index> all(tasks.train_tasks().begin(), tasks.train_tasks().end());
  all.insert(tasks.eval_tasks().begin(), tasks.eval_tasks().end());
  CHECK(all.size() == 120);
  double lo = 10, hi = -10;
  for (sb::Index i = 0; i < 120; ++i) {
    lo = std::min(lo, tasks.task(i));
    hi = std::max(hi, tasks.task(i));
  }
  CHECK(lo >= 0.0);
  CHECK(hi < 3.0);
  CHECK(hi - lo > 2.5);  // 120 uniforms cover the range
  const auto ood = tasks.with_velocity_range(3.0, 4.0);
  CHECK(ood.eval_tasks() == tasks.eval_tasks());
  for (sb::Index i = 0; i < 120; ++i) {
    CHECK(ood.task(i) >= 3.0);
    CHECK(ood.task(i) < 4.0);
    CHECK(ood.task(i) == doctest::Approx(3.0 + tasks.task(i) / 3.0).epsilon(1e-12));
  }
  sb::Rng again(73);
  const sb::CheetahVelSparseTasks same({}, again);
  CHECK(same.task(7) == tasks.task(7));
  CHECK(same.train_tasks() == tasks.train_tasks());
  CHECK_THROWS_AS(tasks.task(120), std::out_of_range);
  CHECK(contains(config_error_message([&] { (void)tasks.with_velocity_range(4.0, 3.0); }), "velocity_high"));
  CHECK(contains(config_error_message([] {
                   sb::Rng r(1);
                   sb::CheetahVelSparseTasks({.num_tasks = 10, .num_train = 8, .num_eval = 3}, r);
                 }),
                 "num_train + num_eval must be <= num_tasks = 10, got 11"));
}

TEST_CASE("CheetahVelSparse: invalid configuration names the field and value") {
  CHECK(contains(config_error_message([] { sb::CheetahVelSparse({.frame_skip = 0}); }), "frame_skip must be >= 1, got 0"));
  CHECK(contains(config_error_message([] { sb::CheetahVelSparse({.episode_length = 0}); }), "episode_length"));
  CHECK(contains(config_error_message([] { sb::CheetahVelSparse({.ctrl_cost_weight = -1}); }), "ctrl_cost_weight"));
}

TEST_CASE("MujocoSim: the model_path override loads a file; bad files and sizes are reported") {
  const auto path = write_temp("simbelief_test_cheetah.xml", sb::mujoco_models::half_cheetah_xml);
  sb::CheetahVelSparseConfig c;
  c.model_path = path.string();
  sb::CheetahVelSparse from_file(c), embedded;
  CHECK(from_file.sim().model()->nbody == 8);
  CHECK(mj_getTotalmass(from_file.sim().model()) == doctest::Approx(14.0).epsilon(1e-12));
  from_file.set_task(1.0);
  embedded.set_task(1.0);
  CHECK(rollout(from_file, 4, 20) == rollout(embedded, 4, 20));
  c.model_path = (std::filesystem::temp_directory_path() / "simbelief_no_such_model.xml").string();
  CHECK_THROWS_AS(sb::CheetahVelSparse{c}, sb::MujocoError);
  const auto small = write_temp("simbelief_test_small.xml",
                                "<mujoco><worldbody><body name=\"torso\"><joint type=\"slide\"/>"
                                "<geom size=\"0.1\"/></body></worldbody></mujoco>");
  c.model_path = small.string();
  CHECK(contains(config_error_message([&] { sb::CheetahVelSparse{c}; }), "model_path must name a model with nq = 9"));
  CHECK_THROWS_AS(sb::MujocoSim::from_string("<mujoco><worldbody><body>", "broken.xml"), sb::MujocoError);
  std::filesystem::remove(path);
  std::filesystem::remove(small);
}
