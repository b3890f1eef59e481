// SPDX-License-Identifier: MIT
// belief/hyperx_learner.hpp and presets/hyperx.hpp: HyperX's reward against its hand values
// (docs/baselines.md, "HyperX") and against its parts, the anneal and its quirk, the trainer's hooks,
// bit-identical reruns and resume, and the seeded learning smoke test.
#include <doctest/doctest.h>
#include <simbelief/core/checkpoint.hpp>
#include <simbelief/core/serialization.hpp>
#include <simbelief/presets/hyperx.hpp>

#include "env/config_error_check.hpp"
#include "support/allocation_counter.hpp"
#include "support/point_robot_learning.hpp"
#include "support/tiny_trainer.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

namespace sb = simbelief;
using sb::test::config_error_message;
using sb::test::contains;
using HyperXTrainer = sb::HyperXTrainer<sb::PointRobotTasks>;

namespace hyperx_test {
// VariBAD's learner at test sizes, with HyperX's bonuses.
sb::HyperXLearner<>::Config tiny_learner() {
  sb::HyperXLearner<>::Config c;
  c.base.latent_belief = false;
  c.base.vae.encoder = {.hidden_dim = 16, .latent_dim = 3, .action_embedding = 0, .state_embedding = 8, .reward_embedding = 4};
  c.base.vae.decoder = {.state_embedding = 8, .hidden = {16}};
  c.exploration.rnd = {.embedding = 8, .hidden = {16}, .output_dim = 8};
  return c;
}
// The trainer tests' small config (tests/support/tiny_trainer.hpp), three iterations, made HyperX.
HyperXTrainer::Config tiny_trainer() {
  auto c = trainer_test::tiny_config();
  c.iterations = 3;
  sb::HyperXBonusConfig bonus;
  bonus.rnd = {.embedding = 8, .hidden = {32}, .output_dim = 16};
  return sb::presets::hyperx<sb::PointRobotTasks>(c, bonus);
}
using trainer_test::small_tasks;

// Stored rows [o | mu_r | logvar_r | ...] of the learner's layout, uniform in [-1, 1].
sb::Matrix<float> random_rows(const sb::HyperXLearner<>& learner, sb::Index n, sb::Rng& rng) {
  sb::Matrix<float> rows(learner.stored_dim(), n);
  for (sb::Index i = 0; i < rows.size(); ++i) rows.data()[i] = float(sb::uniform(rng, -1, 1));
  return rows;
}

std::vector<float> flat(HyperXTrainer& trainer) {
  std::vector<float> p;
  auto append = [&p](const sb::Vector<float>& v) { p.insert(p.end(), v.data(), v.data() + v.size()); };
  append(trainer.agent().policy().parameters());
  append(trainer.agent().critic().target_parameters(1));
  for (std::size_t i = 0; i < trainer.learner().vae().num_parameter_blocks(); ++i) append(trainer.learner().vae().parameters(i));
  append(trainer.learner().rnd().predictor().parameters());
  p.push_back(float(trainer.learner().hyper_state_normaliser().variance()));
  p.push_back(float(trainer.learner().vae_error_normaliser().variance()));
  return p;
}
}  // namespace hyperx_test
using namespace hyperx_test;

TEST_CASE("HyperX reward: hand values of the VAE-error bonus and of the total") {
  CHECK(sb::vae_error_bonus(0.4, 1.0) == doctest::Approx(0.36));  // p_phi 0.4, r = 1
  // r = 1, w = 0.75, w_hs * normalised beta_hs = 0.01 * 2, w_vae * normalised beta_vae = 0.1 * 0.36
  CHECK(sb::hyperx_reward(1.0, 0.75, 0.01, 2.0, 0.1, 0.36) == doctest::Approx(1.042));
  CHECK(sb::hyperx_reward(1.0, 0.0, 0.01, 2.0, 0.1, 0.36) == 1.0);  // the anneal's end: the plain reward
}

TEST_CASE("HyperXLearner: the agent batch carries r + w (w_hs b_hs / s_hs + w_vae b_vae / s_vae), stored rows untouched") {
  sb::Rng rng(4);
  sb::HyperXLearner<> learner({.obs = 3, .act = 2}, tiny_learner(), rng);
  const sb::Index T = 12, n = 20;
  // Two collected meta-episodes feed the normalisers: T discounted returns each.
  for (int e = 0; e < 2; ++e) {
    const sb::Matrix<float> rows = random_rows(learner, T, rng);
    sb::Matrix<float> rewards = sb::Matrix<float>::Zero(1, T);
    rewards(0, T - 1) = 1;
    learner.observe_collected_meta_episode(rows, rewards, rng);
  }
  CHECK(learner.hyper_state_normaliser().count() == doctest::Approx(1e-4 + 2 * T));
  CHECK(learner.vae_error_normaliser().count() == doctest::Approx(1e-4 + 2 * T));
  CHECK(learner.hyper_state_normaliser().variance() != 1.0);
  // A quarter of the run done: w = 0.75. No task list: no RND step.
  sb::MetaEpisodeBuffer<float> episodes(1, 3, 2, T, 10 * T);
  learner.begin_iteration({.iteration = 1, .iterations = 4, .env_steps = 25, .total_env_steps = 100}, episodes, {}, rng);
  CHECK(learner.bonus_weight() == doctest::Approx(0.75));

  sb::Batch<float> stored, agent;
  stored.resize(learner.stored_dim(), 2, n);
  stored.obs = random_rows(learner, n, rng);
  stored.next_obs = random_rows(learner, n, rng);
  stored.action.setZero();
  for (sb::Index i = 0; i < n; ++i) stored.reward(0, i) = float(i % 3 == 0);
  stored.terminal.setZero();
  const sb::Batch<float> before = stored;
  // The oracle: the learner's own parts, on copies of its bonus stream and decoder.
  sb::Rng stream = learner.bonus_rng();
  auto decoder = learner.bonus_decoder();
  const sb::Matrix<float> hs = learner.hyper_state_bonuses(stored.next_obs);
  const sb::Matrix<float> vae = learner.vae_error_bonuses(decoder, stored.next_obs, stored.reward, stream);
  learner.prepare_agent_batch(stored, agent);
  CHECK(stored.next_obs == before.next_obs);
  CHECK(stored.reward == before.reward);
  REQUIRE(agent.reward.cols() == n);
  const double sd_hs = std::sqrt(learner.hyper_state_normaliser().variance() + 1e-8);
  const double sd_vae = std::sqrt(learner.vae_error_normaliser().variance() + 1e-8);
  for (sb::Index i = 0; i < n; ++i) {
    CHECK(hs(0, i) >= 0);
    CHECK(vae(0, i) >= 0);
    const double expected = sb::hyperx_reward(stored.reward(0, i), 0.75, 0.01, hs(0, i) / sd_hs, 0.1, vae(0, i) / sd_vae);
    CHECK(agent.reward(0, i) == doctest::Approx(expected).epsilon(1e-5));
  }
  CHECK(agent.reward != stored.reward);  // the bonuses are positive
  // The base learner's inputs are untouched by the bonuses: x' = [o', mu_r, logvar_r].
  CHECK(agent.next_obs.topRows(3) == stored.next_obs.topRows(3));

  // Preparing a batch again allocates nothing.
  {
    sb::test::AllocationScope scope;
    learner.prepare_agent_batch(stored, agent);
    CHECK(scope.count() == 0);
  }

  // A cap on the normalised bonuses.
  sb::HyperXLearner<>::Config capped = tiny_learner();
  capped.exploration.clip = 1e-3;
  sb::Rng rng2(4);
  sb::HyperXLearner<> small({.obs = 3, .act = 2}, capped, rng2);
  small.prepare_agent_batch(stored, agent);  // w = 1 before any iteration, unit variances
  for (sb::Index i = 0; i < n; ++i)
    CHECK(agent.reward(0, i) <= stored.reward(0, i) + float(1e-3 * (0.01 + 0.1)) + 1e-6f);
}

TEST_CASE("HyperXLearner: the anneal, HyperX's pretraining quirk, an explicit length, and bonuses off") {
  sb::Rng rng(5);
  sb::MetaEpisodeBuffer<float> episodes(1, 3, 2, 4, 40);
  auto weight_at = [&](sb::HyperXLearner<>::Config c, sb::Index iteration, double steps, double total) {
    sb::Rng r(5);
    sb::HyperXLearner<> learner({.obs = 3, .act = 2}, std::move(c), r);
    learner.begin_iteration({.iteration = iteration, .iterations = 10, .env_steps = sb::Index(steps),
                             .total_env_steps = sb::Index(total)},
                            episodes, {}, r);
    return learner.bonus_weight();
  };
  const auto base = tiny_learner();
  CHECK(weight_at(base, 3, 5e6, 2e7) == doctest::Approx(0.75));
  CHECK(weight_at(base, 9, 2e7, 2e7) == 0.0);
  CHECK(weight_at(base, 0, 0, 2e7) == 1.0);
  auto quirk = base;
  quirk.exploration.zero_first_iteration_weight = true;
  CHECK(weight_at(quirk, 0, 1e6, 2e7) == 0.0);
  CHECK(weight_at(quirk, 1, 5e6, 2e7) == doctest::Approx(0.75));
  auto flat_weight = base;
  flat_weight.exploration.anneal = false;
  CHECK(weight_at(flat_weight, 5, 1.5e7, 2e7) == 1.0);
  auto length = base;
  length.exploration.anneal_env_steps = 10000000;
  CHECK(weight_at(length, 5, 5e6, 2e7) == doctest::Approx(0.5));

  // Both weights 0: the rewards are the stored ones, bit for bit, and no stream is drawn.
  auto off = base;
  off.exploration.hyper_state_weight = 0;
  off.exploration.vae_error_weight = 0;
  sb::HyperXLearner<> learner({.obs = 3, .act = 2}, off, rng);
  sb::Batch<float> stored, agent;
  stored.resize(learner.stored_dim(), 2, 6);
  stored.obs = random_rows(learner, 6, rng);
  stored.next_obs = random_rows(learner, 6, rng);
  stored.action.setZero();
  stored.reward.setConstant(0.5f);
  stored.terminal.setZero();
  const sb::Rng stream = learner.bonus_rng();
  learner.prepare_agent_batch(stored, agent);
  CHECK(agent.reward == stored.reward);
  CHECK(learner.bonus_rng() == stream);
}

TEST_CASE("HyperXLearner: invalid bonus settings name the field") {
  auto message = [](auto edit) {
    return config_error_message([&] {
      auto c = tiny_learner();
      edit(c.exploration);
      sb::Rng rng(1);
      sb::HyperXLearner<> learner({.obs = 3, .act = 2}, c, rng);
    });
  };
  CHECK(contains(message([](sb::HyperXBonusConfig& x) { x.hyper_state_weight = -0.1; }), "exploration.hyper_state_weight"));
  CHECK(contains(message([](sb::HyperXBonusConfig& x) { x.vae_error_weight = NAN; }), "exploration.vae_error_weight"));
  CHECK(contains(message([](sb::HyperXBonusConfig& x) { x.normaliser_gamma = 1.5; }), "exploration.normaliser_gamma"));
  CHECK(contains(message([](sb::HyperXBonusConfig& x) { x.rnd_episodes = 0; }), "exploration.rnd_episodes"));
  CHECK(contains(message([](sb::HyperXBonusConfig& x) { x.state_indices = {0, 3}; }), "exploration.state_indices"));
  CHECK(contains(message([](sb::HyperXBonusConfig& x) { x.state_indices = {1, 1}; }), "must not repeat"));
  CHECK(contains(message([](sb::HyperXBonusConfig& x) { x.rnd.output_dim = 0; }), "output_dim"));
  CHECK(message([](sb::HyperXBonusConfig& x) { x.state_indices = {0, 1}; }) == "<no ConfigError>");
}

TEST_CASE("HyperX presets: VariBAD's learner with the bonuses, every other trainer field SimBelief's") {
  const auto fast = sb::presets::point_robot::fast();
  const HyperXTrainer::Config hx = sb::presets::hyperx<sb::PointRobotTasks>(fast, sb::presets::point_robot::hyperx_bonus());
  CHECK_FALSE(hx.learner.base.latent_belief);
  CHECK(hx.learner.base.vae.encoder.latent_dim == fast.learner.vae.encoder.latent_dim);
  CHECK(hx.iterations == fast.iterations);
  CHECK(hx.rl_updates_per_iteration == fast.rl_updates_per_iteration);
  CHECK(hx.batch_per_task == fast.batch_per_task);
  CHECK(hx.sac_lr_decay_start == fast.sac_lr_decay_start);
  CHECK(hx.fix_warmup_actions == fast.fix_warmup_actions);
  CHECK(hx.agent.policy_optimizer.lr == fast.agent.policy_optimizer.lr);
  CHECK(hx.wrapper.episodes_per_task == fast.wrapper.episodes_per_task);
  CHECK(hx.learner.exploration.hyper_state_weight == 0.01);
  CHECK(hx.learner.exploration.vae_error_weight == 0.1);
  CHECK(hx.learner.exploration.rnd.output_dim == 128);
  const HyperXTrainer::Config native = sb::presets::point_robot::hyperx_native();
  CHECK(native.learner.base.vae.encoder.latent_dim == 5);
  CHECK(native.agent.grad_clip_value == 0);
}

TEST_CASE("HyperX trainer: the hooks feed the normalisers and the RND, the bonuses reach SAC; reruns and resume are "
          "bit-identical") {
  sb::Rng task_rng(1);
  const sb::PointRobotTasks tasks = small_tasks(task_rng);
  const HyperXTrainer::Config c = tiny_trainer();
  HyperXTrainer a(tasks, c, 7);
  while (!a.step()) {
  }
  // Every collected step (not the evaluations) went into both normalisers.
  const double count = a.learner().hyper_state_normaliser().count();
  CHECK(count == doctest::Approx(1e-4 + double(a.env_steps())));
  CHECK(a.learner().vae_error_normaliser().count() == doctest::Approx(count));
  a.evaluate(a.task_list(tasks, tasks.eval_tasks()));
  CHECK(a.learner().hyper_state_normaliser().count() == count);
  // The anneal of the last iteration: 1 - (env steps before it) / (the run's total), one
  // iteration's share (8 train tasks x 1 initial rollout + 3 iterations x 2 tasks x 1 rollout).
  const sb::Index total = a.progress().total_env_steps, T = total / 14;
  CHECK(a.env_steps() == total);
  const sb::HyperXStats& s = a.last_stats().latent_mean;
  CHECK(s.bonus_weight == doctest::Approx(1.0 - double(total - 2 * T) / double(total)));
  CHECK(s.hyper_state_bonus > 0);
  CHECK(s.vae_error_bonus > 0);
  CHECK(s.intrinsic_reward > 0);
  CHECK(std::isfinite(s.rnd_loss));
  CHECK(s.rnd_loss > 0);
  CHECK(a.last_stats().finite);

  // An explicit anneal length.
  auto longer = c;
  longer.learner.exploration.anneal_env_steps = 10 * total;
  HyperXTrainer b(tasks, longer, 7);
  while (!b.step()) {
  }
  CHECK(b.last_stats().latent_mean.bonus_weight == doctest::Approx(1.0 - double(total - 2 * T) / double(10 * total)));

  // More RND steps on the same stream lower the predictor's loss (an unscaled prior and a larger
  // rate, so that 40 steps go far).
  auto more = c;
  more.learner.exploration.rnd.prior_weight_scale = 1;
  more.learner.exploration.rnd.optimizer.lr = 3e-3;
  auto more_steps = more;
  more_steps.learner.exploration.rnd_updates_per_iteration = 40;
  HyperXTrainer one(tasks, more, 7), forty(tasks, more_steps, 7);
  one.step();
  forty.step();
  INFO("RND loss after 1 step ", one.last_stats().latent_mean.rnd_loss, ", after 40 ",
       forty.last_stats().latent_mean.rnd_loss);
  CHECK(forty.last_stats().latent_mean.rnd_loss < 0.5 * one.last_stats().latent_mean.rnd_loss);

  // Same seed, same bits, on 1 or 2 threads.
  HyperXTrainer again(tasks, c, 7);
  while (!again.step()) {
  }
  CHECK(flat(again) == flat(a));
  auto two = c;
  two.threads = 2;
  HyperXTrainer threaded(tasks, two, 7);
  while (!threaded.step()) {
  }
  CHECK(flat(threaded) == flat(a));

  // Resume after iteration 2 of 3 into a trainer built from another seed.
  HyperXTrainer first(tasks, c, 7);
  first.step();
  first.step();
  std::stringstream state;
  {
    sb::OutputArchive out(state);
    out("trainer", first);
  }
  HyperXTrainer resumed(tasks, c, 999);
  {
    std::stringstream in(state.str());
    sb::InputArchive ar(in);
    ar("trainer", resumed);
  }
  CHECK(resumed.iteration() == 2);
  while (!resumed.step()) {
  }
  CHECK(flat(resumed) == flat(a));
  CHECK(resumed.learner().hyper_state_normaliser().count() == count);
}

TEST_CASE("HyperX (off-policy) learns Point-Robot-Sparse well above a random policy" * doctest::test_suite("learning")) {
  const learning_test::LearningResult r = learning_test::point_robot_learning<HyperXTrainer>(
      [](const sb::MetaTrainer<sb::PointRobotTasks>::Config& c) {
        return sb::presets::hyperx<sb::PointRobotTasks>(c, sb::presets::point_robot::hyperx_bonus());
      });
  std::printf("HyperX point robot: eval success %.2f (random policy %.2f), return %.1f, %.0f s\n", r.trained_success,
              r.random_success, r.trained_return, r.seconds);
  CHECK(r.trained_success >= r.random_success + 0.3);
}
