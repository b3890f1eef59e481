// SPDX-License-Identifier: MIT
// WalkerRandParams and WalkerRandParamsTasks (docs/environments.md §2, §6, §9; docs/algorithm.md §6.4).
#include <doctest/doctest.h>
#include <simbelief/adapters/mujoco/walker_rand_params.hpp>
#include <simbelief/env/bamdp_wrapper.hpp>

#include "env/config_error_check.hpp"
#include "support/allocation_counter.hpp"

#include <cmath>
#include <cstring>
#include <set>
#include <vector>

namespace sb = simbelief;
using sb::test::config_error_message;
using sb::test::contains;

namespace {
Eigen::VectorXd random_action(sb::Rng& rng) {
  Eigen::VectorXd a(6);
  for (int i = 0; i < 6; ++i) a[i] = sb::uniform(rng, -1.0, 1.0);
  return a;
}

// Observations and rewards of `steps` random-action steps after one reset (reward and obs bitwise).
std::vector<double> rollout(sb::WalkerRandParams& env, std::uint64_t seed, int steps) {
  sb::Rng rng(seed);
  std::vector<double> out;
  const Eigen::VectorXd& o0 = env.reset(rng);
  out.insert(out.end(), o0.data(), o0.data() + o0.size());
  for (int s = 0; s < steps; ++s) {
    out.push_back(env.step(random_action(rng)).reward);
    const Eigen::VectorXd& o = env.observation();
    out.insert(out.end(), o.data(), o.data() + o.size());
  }
  return out;
}

bool bit_identical(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}
}  // namespace

TEST_CASE("WalkerRandParams: the embedded walker2d reproduces the golden model numbers (docs/environments.md §2)") {
  const sb::WalkerRandParams env;
  const mjModel* m = env.sim().model();
  CHECK(m->nq == 9);
  CHECK(m->nv == 9);
  CHECK(m->nu == 6);
  CHECK(m->nbody == 8);
  CHECK(m->ngeom == 8);
  CHECK(m->opt.timestep == 0.004);
  CHECK(m->opt.integrator == mjINT_RK4);
  CHECK(env.dt() == doctest::Approx(0.016).epsilon(1e-15));
  const double masses[8] = {0, 3.6652, 4.0579, 2.7814, 3.1667, 4.0579, 2.7814, 3.1667};
  for (int b = 0; b < 8; ++b) CHECK(std::abs(m->body_mass[b] - masses[b]) < 5.1e-5);
  CHECK(std::abs(mj_getTotalmass(m) - 23.677) < 5.1e-4);
  // Hand check: torso capsule r = 0.05, length 0.4, density 1000: 1000 * pi r^2 (L + 4/3 r).
  CHECK(m->body_mass[1] == doctest::Approx(1000 * M_PI * 0.0025 * (0.4 + 4.0 / 3.0 * 0.05)).epsilon(1e-12));
  for (int j = 0; j < 9; ++j) {
    CHECK(m->dof_damping[j] == (j < 3 ? 0.0 : 0.1));
    CHECK(m->dof_armature[j] == (j < 3 ? 0.0 : 0.01));
  }
  for (int a = 0; a < 6; ++a) {
    CHECK(m->actuator_gear[6 * a] == 100.0);
    CHECK(m->actuator_ctrlrange[2 * a] == -1.0);
    CHECK(m->actuator_ctrlrange[2 * a + 1] == 1.0);
  }
  CHECK(m->qpos0[1] == 1.25);  // rootz ref: qpos[1] is the absolute torso height
  CHECK(m->geom_friction[0] == 0.7);  // floor
  for (int g = 1; g < 7; ++g) CHECK(m->geom_friction[3 * g] == 0.9);
  CHECK(m->geom_friction[3 * 7] == 1.9);  // left foot
  CHECK(env.sim().data()->xpos[5] == doctest::Approx(1.25).epsilon(1e-12));
}

TEST_CASE("WalkerRandParams: the 65-number task vector is the model's masses, inertias, dampings, frictions") {
  const sb::WalkerRandParams env;
  const sb::WalkerParams& p = env.default_task();
  const mjModel* m = env.sim().model();
  CHECK(p.values.size() == 65);
  CHECK(p.mass(1) == m->body_mass[1]);
  CHECK(p.inertia(3, 2) == m->body_inertia[3 * 3 + 2]);
  CHECK(p.damping(8) == m->dof_damping[8]);
  CHECK(p.friction(7, 0) == 1.9);
  CHECK(p.friction(0, 1) == 0.1);
  CHECK(sb::WalkerParams::kFriction + 24 == 65);
}

TEST_CASE("WalkerRandParams: sparse target-velocity reward unit cases (paper App. E)") {
  const sb::WalkerRandParams env;
  const double ctrl = 6 * 0.25;  // a = 0.5 * 1^6: cost 1e-3 * 1.5
  CHECK(env.reward(1.5, 0.0) == doctest::Approx(0.8).epsilon(1e-12));
  CHECK(env.reward(1.2, ctrl) == doctest::Approx(0.8 - 0.3 - 0.0015).epsilon(1e-12));
  CHECK(env.reward(2.0, ctrl) == doctest::Approx(0.3 - 0.0015).epsilon(1e-12));  // e = 0.5 inclusive
  CHECK(env.reward(1.0, 0.0) == doctest::Approx(0.3).epsilon(1e-12));
  CHECK(env.reward(2.0001, ctrl) == doctest::Approx(-0.0015).epsilon(1e-12));
  CHECK(env.reward(0.0, 0.0) == 0.0);
}

TEST_CASE("WalkerRandParams: step velocity, reward and observation layout (clipped qvel)") {
  sb::WalkerRandParams env;
  CHECK(env.observation_dim() == 17);
  sb::Rng rng(4);
  const Eigen::VectorXd o0 = env.reset(rng);
  const mjData* d = env.sim().data();
  const mjModel* m = env.sim().model();
  for (int i = 0; i < 9; ++i) CHECK(std::abs(d->qpos[i] - m->qpos0[i]) <= 0.005);
  for (int i = 0; i < 9; ++i) CHECK(std::abs(d->qvel[i]) <= 0.005);
  for (int i = 0; i < 8; ++i) CHECK(o0[i] == d->qpos[i + 1]);
  for (int i = 0; i < 9; ++i) CHECK(o0[8 + i] == d->qvel[i]);
  for (int s = 0; s < 30; ++s) {
    const Eigen::VectorXd a = random_action(rng);
    const double x0 = d->qpos[0];
    const sb::StepResult r = env.step(a);
    const double v = (d->qpos[0] - x0) / 0.016;
    CHECK(env.velocity() == doctest::Approx(v).epsilon(1e-12));
    const double e = std::abs(v - 1.5);
    CHECK(r.reward == doctest::Approx((e <= 0.5 ? 0.8 - e : 0.0) - 1e-3 * a.squaredNorm()).epsilon(1e-12));
  }
  CHECK(d->time == doctest::Approx(30 * 0.016).epsilon(1e-12));
  env.sim().data()->qvel[0] = 25.0;
  env.sim().data()->qvel[4] = -11.0;
  env.refresh_observation();
  CHECK(env.observation()[8] == 10.0);
  CHECK(env.observation()[12] == -10.0);
  CHECK(env.observation()[0] == d->qpos[1]);
}

TEST_CASE("WalkerRandParams: obs_velocity_scale scales the clipped qvel only") {
  sb::WalkerRandParams ref;
  sb::WalkerRandParams scaled({.obs_velocity_scale = 0.1});
  sb::Rng ra(4), rb(4);
  ref.reset(ra);
  scaled.reset(rb);
  for (int s = 0; s < 40; ++s) {
    const Eigen::VectorXd a = random_action(ra);
    random_action(rb);
    CHECK(ref.step(a).reward == scaled.step(a).reward);
    for (int i = 0; i < 8; ++i) CHECK(scaled.observation()[i] == ref.observation()[i]);
    for (int i = 8; i < 17; ++i) CHECK(scaled.observation()[i] == 0.1 * ref.observation()[i]);
  }
  scaled.sim().data()->qvel[0] = 25.0;
  scaled.refresh_observation();
  CHECK(scaled.observation()[8] == doctest::Approx(1.0).epsilon(1e-15));  // clipped to 10, then scaled
  CHECK(contains(config_error_message([] { sb::WalkerRandParams({.obs_velocity_scale = -1}); }),
                 "obs_velocity_scale must be > 0 and finite, got -1"));
}

TEST_CASE("WalkerRandParams: no falling termination by default; optional termination on a fall") {
  sb::Rng rng(8);
  sb::WalkerRandParams env;
  env.reset(rng);
  bool fell = false;
  for (int s = 1; s <= 200; ++s) {
    const sb::StepResult r = env.step(random_action(rng));
    CHECK(env.observation().allFinite());
    fell = fell || env.fallen();
    CHECK(r.done == (s == 200));
  }
  CHECK(fell);  // random actions topple the walker well within 200 steps: the check above means something
  CHECK_THROWS_AS(env.step(random_action(rng)), std::logic_error);

  sb::WalkerRandParamsConfig c;
  c.terminate_when_fallen = true;
  sb::WalkerRandParams falling(c);
  falling.reset(rng);
  int steps = 0;
  for (;;) {
    ++steps;
    const sb::StepResult r = falling.step(random_action(rng));
    CHECK(r.done == (falling.fallen() || steps == 200));
    if (r.done) break;
  }
  CHECK(steps < 200);
  const double h = falling.sim().data()->qpos[1], angle = falling.sim().data()->qpos[2];
  CHECK((h <= 0.8 || h >= 2.0 || std::abs(angle) >= 1.0));
  CHECK_THROWS_AS(falling.step(random_action(rng)), std::logic_error);
  falling.reset(rng);
  CHECK_NOTHROW(falling.step(random_action(rng)));
}

TEST_CASE("WalkerRandParams: equal seeds are identical; randomise-then-restore is bit-identical; no mj_setConst") {
  sb::Rng task_rng(73);
  const sb::WalkerRandParamsTasks tasks({.num_tasks = 6, .num_train = 4, .num_eval = 2}, task_rng);
  sb::WalkerRandParams env, twin;
  const std::vector<double> base = rollout(env, 21, 200);
  for (double x : base) CHECK(std::isfinite(x));
  CHECK(bit_identical(base, rollout(twin, 21, 200)));
  CHECK_FALSE(bit_identical(base, rollout(twin, 22, 200)));
  std::vector<double> subtree(8);
  std::memcpy(subtree.data(), env.sim().model()->body_subtreemass, 8 * sizeof(double));

  env.set_task(tasks.task(0));
  const std::vector<double> randomised = rollout(env, 21, 200);
  for (double x : randomised) CHECK(std::isfinite(x));
  CHECK_FALSE(bit_identical(base, randomised));
  const mjModel* m = env.sim().model();
  CHECK(m->body_mass[2] == tasks.task(0).mass(2));
  CHECK(m->geom_friction[3 * 5 + 1] == tasks.task(0).friction(5, 1));
  CHECK(m->dof_damping[6] == tasks.task(0).damping(6));
  // mj_setConst would recompute the subtree masses from the new body masses; they stay as compiled.
  CHECK(std::memcmp(subtree.data(), m->body_subtreemass, 8 * sizeof(double)) == 0);
  CHECK(env.active_task() == tasks.task(0));

  env.set_task(env.default_task());
  CHECK(bit_identical(base, rollout(env, 21, 200)));
  // A copy carries its randomised model.
  env.set_task(tasks.task(1));
  sb::Rng rng(1);
  env.reset(rng);
  const sb::WalkerRandParams copy = env;
  CHECK(copy.sim().model()->body_mass[3] == tasks.task(1).mass(3));
  CHECK(copy.sim().model() != env.sim().model());
}

TEST_CASE("WalkerRandParams: step allocates nothing; set_task rejects bad entries") {
  sb::WalkerRandParams env;
  sb::Rng rng(3);
  env.reset(rng);
  const Eigen::VectorXd a = random_action(rng);
  env.step(a);
  {
    sb::test::AllocationScope scope;
    for (int s = 0; s < 50; ++s) env.step(a);
    env.reset(rng);
    CHECK(scope.count() == 0);
  }
  sb::WalkerParams bad = env.default_task();
  bad.values[40] = -0.5;
  try {
    env.set_task(bad);
    FAIL("expected std::invalid_argument");
  } catch (const std::invalid_argument& e) {
    CHECK(contains(e.what(), "entry 40"));
  }
  CHECK(contains(config_error_message([] { sb::WalkerRandParams({.frame_skip = 0}); }), "frame_skip must be >= 1, got 0"));
  CHECK(contains(config_error_message([] { sb::WalkerRandParams({.velocity_clip = 0}); }), "velocity_clip"));
}

TEST_CASE("WalkerRandParamsTasks: 120 tasks split 100 / 20 with log-uniform multipliers in range") {
  sb::Rng rng(73);
  const sb::WalkerRandParamsTasks tasks({}, rng);
  CHECK(tasks.num_tasks() == 120);
  CHECK(tasks.train_tasks().size() == 100);
  CHECK(tasks.eval_tasks().size() == 20);
  std::set<sb::Index> all(tasks.train_tasks().begin(), tasks.train_tasks().end());
  all.insert(tasks.eval_tasks().begin(), tasks.eval_tasks().end());
  CHECK(all.size() == 120);
  const sb::WalkerParams base = tasks.make_environment().default_task();  // a copy: the env is a temporary
  const double big = std::pow(1.5, 3.0), small = std::pow(1.3, 3.0);
  double max_ratio = 0, min_ratio = 100;
  for (sb::Index t = 0; t < 120; ++t) {
    const sb::WalkerParams& p = tasks.task(t);
    CHECK(p.mass(0) == 0.0);        // the world body stays massless
    CHECK(p.damping(0) == 0.0);     // root dofs stay undamped
    for (sb::Index i = 0; i < 65; ++i) {
      const double b = base.values[std::size_t(i)];
      if (b == 0) continue;
      const double ratio = p.values[std::size_t(i)] / b;
      const double lim = (i >= sb::WalkerParams::kDamping && i < sb::WalkerParams::kFriction) ? small : big;
      CHECK(ratio >= 1 / lim * (1 - 1e-12));
      CHECK(ratio <= lim * (1 + 1e-12));
      if (i < sb::WalkerParams::kDamping || i >= sb::WalkerParams::kFriction) {
        max_ratio = std::max(max_ratio, ratio);
        min_ratio = std::min(min_ratio, ratio);
      }
    }
  }
  CHECK(max_ratio > 3.0);  // 1.5^3 = 3.375: the draws reach near both ends
  CHECK(min_ratio < 0.33);
  CHECK_FALSE(tasks.task(0) == tasks.task(1));
  CHECK(contains(config_error_message([] {
                   sb::Rng r(1);
                   sb::WalkerRandParamsTasks({.damping_base = -1.3}, r);
                 }),
                 "damping_base must be > 0 and finite, got -1.3"));
}

TEST_CASE("WalkerRandParams: BamdpWrapper appends the done flag; inner falls start new inner episodes") {
  sb::WalkerRandParamsConfig c;
  c.terminate_when_fallen = true;
  sb::BamdpWrapper<sb::WalkerRandParams> env(sb::WalkerRandParams(c), {.episodes_per_task = 2});
  CHECK(env.observation_dim() == 18);
  sb::Rng rng(2);
  env.reset(rng);
  int inner_dones = 0;
  for (int s = 1; s <= 400; ++s) {
    const sb::StepResult r = env.step(random_action(rng));
    inner_dones += env.inner_done() ? 1 : 0;
    CHECK(env.observation()[17] == (env.inner_done() ? 1.0 : 0.0));
    CHECK(r.done == (s == 400));
  }
  CHECK(inner_dones > 2);  // falls ended inner episodes early
}
