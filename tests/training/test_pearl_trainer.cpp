// SPDX-License-Identifier: MIT
// training/pearl_trainer.hpp and presets/pearl.hpp: PEARL's KL (hand values of docs/baselines.md,
// "PEARL"), the encoder's gradient routing (central differences in double), the buffers' collection
// schedule, the meta-test's z schedule, bit-identical reruns and resume, and the seeded learning
// smoke test.
#include <doctest/doctest.h>
#include <simbelief/core/serialization.hpp>
#include <simbelief/presets/pearl.hpp>

#include "env/config_error_check.hpp"
#include "support/allocation_counter.hpp"
#include "support/gradcheck.hpp"
#include "support/point_robot_learning.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>
#include <vector>

namespace sb = simbelief;
using Pearl = sb::PearlTrainer<sb::PointRobotTasks>;
using PearlDouble = sb::PearlTrainer<sb::PointRobotTasks, sb::BasicMLP<double>,
                                     sb::SAC<sb::TanhGaussianPolicy<sb::BasicMLP<double>>, sb::TwinCritic<sb::BasicMLP<double>>>>;

namespace pearl_test {
template <class Config>
Config tiny(Config c) {
  c.encoder.net = {.hidden = {16, 16}, .init = sb::InitScheme::rlkit};
  c.encoder.latent_dim = 3;
  c.agent.policy.net = {.hidden = {32, 32}};
  c.agent.critic.net = {.hidden = {32, 32}};
  c.agent.alpha = 0.01;
  c.iterations = 3;
  c.initial_episodes = 1;
  c.tasks_per_iteration = 2;
  c.prior_episodes = 1;
  c.posterior_episodes = 2;
  c.extra_posterior_episodes = 1;
  c.rl_updates_per_iteration = 3;
  c.meta_batch = 4;
  c.batch_per_task = 8;
  c.context_batch = 16;
  return c;
}
sb::PointRobotTasks small_tasks() {
  sb::Rng rng(1);
  return sb::PointRobotTasks({.num_tasks = 10, .num_train = 8, .num_eval = 2}, rng);
}
std::vector<float> flat(Pearl& t) {
  std::vector<float> p;
  auto append = [&p](const sb::Vector<float>& v) { p.insert(p.end(), v.data(), v.data() + v.size()); };
  append(t.agent().policy().parameters());
  append(t.agent().critic().target_parameters(1));
  append(t.encoder().parameters());
  return p;
}
}  // namespace pearl_test
using namespace pearl_test;

TEST_CASE("PEARL: the KL to the prior, summed over tasks and dims (hand values)") {
  Eigen::MatrixXd mean(1, 1), var(1, 1);
  mean << 0.5;
  var << 0.25;
  // 0.5 (0.25 + 0.25 - 1 - ln 0.25)
  CHECK(sb::kl_to_standard_normal<double>(mean, var) == doctest::Approx(0.443147).epsilon(1e-6));
  Eigen::MatrixXd two_mean(1, 2), two_var(1, 2);
  two_mean << 0.5, 0.5;
  two_var << 0.25, 0.25;
  CHECK(sb::kl_to_standard_normal<double>(two_mean, two_var) == doctest::Approx(0.886294).epsilon(1e-6));
}

TEST_CASE("PEARL: the encoder's gradient is d(c^2 L_Q + kl_weight KL)/dtheta through z (central differences, double)") {
  auto c = tiny(PearlDouble::Config{});
  c.rl_updates_per_iteration = 0;  // the first step only collects
  c.kl_weight = 0.7;
  c.reward_scale = 3;
  PearlDouble trainer(small_tasks(), c, 3);
  trainer.step();
  auto before = trainer.encoder();  // theta before the update's Adam step
  sb::Rng rng(9);
  trainer.rl_update_once(rng);
  const Eigen::VectorXd analytic = trainer.encoder().gradients();
  const auto& last = trainer.last_update();
  REQUIRE(last.context.cols() == c.meta_batch * c.context_batch);
  REQUIRE(last.z_gradient.cols() == c.meta_batch);
  // L(theta) = c^2 sum dL_Q/dz . z(theta) + w KL(theta) with the update's eps: to first order the
  // critic loss depends on theta only through z, so its gradient is the same.
  auto loss = [&] {
    before.posterior(last.context, c.meta_batch);
    const Eigen::MatrixXd z = before.mean().array() + before.variance().array().sqrt() * last.eps.array();
    return c.reward_scale * c.reward_scale * (last.z_gradient.array() * z.array()).sum() +
           c.kl_weight * sb::kl_to_standard_normal<double>(before.mean(), before.variance());
  };
  const auto r = sb::test::check_gradient(loss, before.parameters(), analytic);
  CHECK(r.relative_error < 1e-6);
  CHECK(last.z_gradient.norm() > 0);
  // dL_Q/dz is the z rows of the critic's input gradient, summed over each task's rows.
  const Eigen::MatrixXd& dx = trainer.agent().critic_obs_gradient();
  const sb::Index d_o = trainer.observation_dim(), B = c.batch_per_task;
  for (sb::Index m = 0; m < c.meta_batch; ++m)
    CHECK((last.z_gradient.col(m) - dx.block(d_o, m * B, 3, B).rowwise().sum()).norm() < 1e-12);
}

TEST_CASE("PEARL: an RL update allocates nothing after the first") {
  auto c = tiny(Pearl::Config{});
  c.rl_updates_per_iteration = 0;
  Pearl trainer(small_tasks(), c, 8);
  trainer.step();
  sb::Rng rng(2);
  trainer.rl_update_once(rng);
  sb::test::AllocationScope scope;
  trainer.rl_update_once(rng);
  trainer.rl_update_once(rng);
  CHECK(scope.count() == 0);
}

TEST_CASE("PEARL: collection clears a collected task's encoder buffer; the RL buffer keeps everything") {
  auto c = tiny(Pearl::Config{});
  c.rl_updates_per_iteration = 1;
  Pearl trainer(small_tasks(), c, 5);
  trainer.step();
  const sb::Index H = 60;  // the point robot's episode length
  sb::Index total_rl = 0, touched = 0;
  for (sb::Index t = 0; t < 8; ++t) {
    const sb::Index rl = trainer.policy_buffers().task(t).size(), enc = trainer.encoder_buffers().task(t).size();
    total_rl += rl;
    if (rl > H) {  // collected this iteration: 1 initial + (1 prior + 2 posterior + 1 extra) per visit
      ++touched;
      CHECK(enc == 3 * H);  // cleared, then prior and posterior episodes (not the extra one)
      CHECK((rl - H) % (4 * H) == 0);
    } else {
      CHECK(rl == H);
      CHECK(enc == H);  // the initial episode went to both
    }
  }
  CHECK(touched >= 1);
  CHECK(total_rl == trainer.env_steps());
  CHECK(trainer.env_steps() == H * (8 * 1 + 2 * 4));
  CHECK(trainer.progress().total_env_steps == H * (8 + 3 * 2 * 4));
  CHECK(trainer.policy_buffers().task(0).obs_dim() == 2);  // the inner observation, no BAMDP flag
  CHECK(trainer.context_dim() == 2 + 2 + 1);
}

TEST_CASE("PEARL: the meta-test acts on a prior sample, then on the posterior of the meta-episode so far (or online)") {
  auto c = tiny(Pearl::Config{});
  c.wrapper.episodes_per_task = 3;
  Pearl trainer(small_tasks(), c, 6);
  while (!trainer.step()) {
  }
  struct Seen {
    sb::Index episode;
    Eigen::VectorXf z, mean, variance, context;
  };
  std::vector<Seen> steps;
  sb::Rng rng(4);
  const auto tasks = trainer.task_list(trainer.tasks(), {trainer.tasks().eval_tasks()[0]});
  const auto result = trainer.evaluate(tasks, rng, 3, [&](const Pearl::Step& s) {
    Eigen::VectorXf ctx(5);
    ctx << s.observation->head(2).cast<float>(), s.action->cast<float>(), float(s.result->reward);
    steps.push_back({s.episode, s.belief->z.col(0), s.belief->mean.col(0), s.belief->variance.col(0), ctx});
  });
  REQUIRE(steps.size() == 3 * 60);
  CHECK(result.episode_returns.size() == 3);
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const sb::Index e = steps[i].episode;
    CHECK(e == sb::Index(i / 60));
    if (i % 60 != 0) CHECK(steps[i].z == steps[i - 1].z);  // constant within an episode
  }
  CHECK(steps[0].mean == Eigen::VectorXf::Zero(3));  // episode 1: the prior
  CHECK(steps[0].variance == Eigen::VectorXf::Ones(3));
  CHECK(steps[60].z != steps[0].z);
  // Episode 2's posterior is that of episode 1's 60 transitions, episode 3's of all 120.
  for (int e = 1; e <= 2; ++e) {
    Eigen::MatrixXf context(5, 60 * e);
    for (int k = 0; k < 60 * e; ++k) context.col(k) = steps[std::size_t(k)].context;
    trainer.encoder().posterior(context, 1);
    CHECK((trainer.encoder().mean().col(0) - steps[std::size_t(60 * e)].mean).norm() < 1e-6f);
    CHECK((trainer.encoder().variance().col(0) - steps[std::size_t(60 * e)].variance).norm() < 1e-6f);
  }
  // prior_eval_episodes = 2: episodes 1 and 2 on prior samples.
  auto c2 = c;
  c2.prior_eval_episodes = 2;
  Pearl other(small_tasks(), c2, 6);
  other.step();
  std::vector<Eigen::VectorXf> means;
  sb::Rng rng2(4);
  other.evaluate(tasks, rng2, 3, [&](const Pearl::Step& s) { means.push_back(s.belief->mean.col(0)); });
  CHECK(means[60] == Eigen::VectorXf::Zero(3));
  CHECK(means[120] != Eigen::VectorXf::Zero(3));
  // Online: after the prior episode, the posterior follows every step.
  c2.prior_eval_episodes = 1;
  c2.online_posterior = true;
  Pearl online(small_tasks(), c2, 6);
  online.step();
  std::vector<Eigen::VectorXf> zs, online_means;
  sb::Rng rng3(4);
  online.evaluate(tasks, rng3, 3, [&](const Pearl::Step& s) {
    zs.push_back(s.belief->z.col(0));
    online_means.push_back(s.belief->mean.col(0));
  });
  CHECK(zs[1] == zs[0]);  // episode 1 keeps its prior sample
  CHECK(online_means[59] == Eigen::VectorXf::Zero(3));
  CHECK(zs[62] != zs[61]);  // episode 2 resamples after every step
  CHECK(online_means[62] != online_means[61]);
}

TEST_CASE("PEARL: same seed, same bits on 1 or 2 threads; a checkpoint resumes bit-identically; bad settings") {
  const auto tasks = small_tasks();
  const auto c = tiny(Pearl::Config{});
  Pearl a(tasks, c, 7);
  while (!a.step()) {
  }
  Pearl b(tasks, c, 7);
  while (!b.step()) {
  }
  CHECK(flat(a) == flat(b));
  auto two = c;
  two.threads = 2;
  Pearl threaded(tasks, two, 7);
  while (!threaded.step()) {
  }
  CHECK(flat(threaded) == flat(a));
  Pearl first(tasks, c, 7);
  first.step();
  first.step();
  std::stringstream state;
  {
    sb::OutputArchive out(state);
    out("trainer", first);
  }
  Pearl resumed(tasks, c, 99);
  {
    sb::InputArchive in(state);
    in("trainer", resumed);
  }
  CHECK(resumed.iteration() == 2);
  while (!resumed.step()) {
  }
  CHECK(flat(resumed) == flat(a));
  CHECK(resumed.env_steps() == a.env_steps());
  CHECK(a.last_stats().finite);
  CHECK(a.last_stats().latent_mean.kl > 0);

  using sb::test::config_error_message;
  using sb::test::contains;
  auto bad = [&](auto edit) {
    return config_error_message([&] {
      auto x = c;
      edit(x);
      Pearl p(tasks, x, 1);
    });
  };
  CHECK(contains(bad([](Pearl::Config& x) { x.context_batch = 0; }), "context_batch"));
  CHECK(contains(bad([](Pearl::Config& x) { x.kl_weight = -1; }), "kl_weight"));
  CHECK(contains(bad([](Pearl::Config& x) { x.reward_scale = 0; }), "reward_scale"));
  CHECK(contains(bad([](Pearl::Config& x) { x.prior_episodes = 0, x.posterior_episodes = 0; }), "posterior_episodes"));
  CHECK(contains(bad([](Pearl::Config& x) { x.initial_episodes = 0; }), "initial_episodes"));
}

TEST_CASE("PEARL presets: matched takes SimBelief's budget and sizes; native is oyster's") {
  const auto fast = sb::presets::point_robot::fast();
  const Pearl::Config m = sb::presets::pearl<sb::PointRobotTasks>(fast);
  CHECK(m.agent.policy_optimizer.lr == fast.agent.policy_optimizer.lr);
  CHECK(m.agent.alpha == fast.agent.alpha);
  CHECK(m.iterations == fast.iterations);
  CHECK(m.encoder.latent_dim == fast.learner.vae.encoder.latent_dim);
  CHECK(m.encoder.net.hidden == std::vector<sb::Index>{128, 128});
  // Equal env steps: SimBelief's rollouts are meta-episodes of N episodes.
  CHECK(m.initial_episodes == fast.initial_rollouts * 2);
  CHECK(m.prior_episodes + m.posterior_episodes == fast.rollouts_per_task * 2);
  CHECK(m.tasks_per_iteration == fast.tasks_per_iteration);
  const Pearl::Config n = sb::presets::point_robot::pearl_native();
  CHECK(n.encoder.net.hidden == std::vector<sb::Index>{200, 200, 200});
  CHECK(n.encoder.latent_dim == 5);
  CHECK(n.agent.critic.net.hidden == std::vector<sb::Index>{300, 300, 300});
  CHECK(n.context_batch == 1024);
  CHECK(n.posterior_episodes == 15);
}

// PEARL's first episode acts on a prior sample, so in a short run its any-step success stays near
// the random policy's; what its posterior buys shows in episode 2 and in the meta-episode return
// (docs/baselines.md, "PEARL"). 80 iterations: at 40 its return is still at the random policy's.
TEST_CASE("PEARL learns Point-Robot-Sparse well above a random policy" * doctest::test_suite("learning")) {
  const learning_test::LearningResult r = learning_test::point_robot_learning<Pearl>(
      [](const sb::MetaTrainer<sb::PointRobotTasks>::Config& c) {
        Pearl::Config p = sb::presets::pearl<sb::PointRobotTasks>(c);
        p.iterations = 80;
        return p;
      });
  std::printf("PEARL point robot: eval success %.2f (random policy %.2f), return %.1f (random policy %.1f), %.0f s\n",
              r.trained_success, r.random_success, r.trained_return, r.random_return, r.seconds);
  CHECK(r.trained_return >= r.random_return + 10);
  CHECK(r.trained_success >= r.random_success);
}
