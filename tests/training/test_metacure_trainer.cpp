// SPDX-License-Identifier: MIT
// training/metacure_trainer.hpp and presets/metacure.hpp: MetaCURE's shifted encoder inputs and
// buffers, the row pairing (B = L), the encoder's gradient routing (central differences in double;
// exploration and predictor losses leave it unchanged), the meta-test's exploration then
// exploitation schedule, bit-identical reruns and resume, the presets, and the learning smoke test.
#include <doctest/doctest.h>
#include <simbelief/core/serialization.hpp>
#include <simbelief/belief/snail_belief_encoder.hpp>
#include <simbelief/presets/metacure.hpp>

#include "env/config_error_check.hpp"
#include "support/allocation_counter.hpp"
#include "support/gradcheck.hpp"
#include "support/point_robot_learning.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>
#include <vector>

namespace sb = simbelief;
using Metacure = sb::MetacureTrainer<sb::PointRobotTasks>;
using MetacureDouble =
    sb::MetacureTrainer<sb::PointRobotTasks,
                        sb::SAC<sb::TanhGaussianPolicy<sb::BasicMLP<double>>, sb::TwinCritic<sb::BasicMLP<double>>>,
                        sb::RecurrentBeliefEncoder<sb::GRUd>>;

namespace metacure_test {
template <class Config>
Config tiny(Config c) {
  if constexpr (requires { c.encoder.trunk; })
    c.encoder.trunk = {.action_embedding = 4, .reward_embedding = 4, .observation_embedding = 8, .hidden_dim = 16};
  c.encoder.latent_dim = 3;
  c.exploitation.policy.net = {.hidden = {32, 32}};
  c.exploitation.critic.net = {.hidden = {32, 32}};
  c.exploitation.alpha = 0.01;
  c.exploration = c.exploitation;
  c.predictor = {.hidden = {16}};
  c.task_predictor.net = {.hidden = {8}};
  c.iterations = 3;
  c.initial_exploration_rollouts = 1;
  c.initial_episodes = 1;
  c.tasks_per_iteration = 2;
  c.exploration_rollouts = 1;
  c.prior_episodes = 1;
  c.posterior_episodes = 1;
  c.extra_posterior_episodes = 1;
  c.rl_updates_per_iteration = 3;
  c.meta_batch = 4;
  return c;
}
sb::PointRobotTasks small_tasks() {
  sb::Rng rng(1);
  return sb::PointRobotTasks({.num_tasks = 10, .num_train = 8, .num_eval = 2}, rng);
}
std::vector<float> flat(Metacure& t) {
  std::vector<float> p;
  auto append = [&p](const sb::Vector<float>& v) { p.insert(p.end(), v.data(), v.data() + v.size()); };
  append(t.agent().policy().parameters());
  append(t.agent().critic().target_parameters(1));
  append(t.exploration_agent().policy().parameters());
  append(t.exploration_agent().critic().target_parameters(0));
  for (std::size_t b = 0; b < t.encoder().num_parameter_blocks(); ++b) append(t.encoder().parameters(b));
  append(t.reward_predictor().parameters());
  append(t.task_reward_predictor().net(3).parameters());
  return p;
}
constexpr sb::Index H = 60;  // the point robot's episode length
}  // namespace metacure_test
using namespace metacure_test;

TEST_CASE("MetaCURE: exploration meta-episodes go to both buffers, exploitation episodes to the RL buffer; B = L") {
  auto c = tiny(Metacure::Config{});
  c.rl_updates_per_iteration = 1;
  Metacure trainer(small_tasks(), c, 5);
  CHECK(trainer.sequence_length() == H);
  trainer.step();
  sb::Index sequences = 0, rl = 0;
  for (sb::Index t = 0; t < 8; ++t) {
    const auto& seq = trainer.encoder_buffer(t);
    sequences += seq.size();
    rl += trainer.policy_buffers().task(t).size();
    CHECK(seq.max_length() == H);
    // per visit: 1 exploration meta-episode (both buffers) and 3 exploitation episodes (RL only)
    CHECK(trainer.policy_buffers().task(t).size() - 2 * H == (seq.size() - 1) * 4 * H);
  }
  CHECK(sequences == 8 + 2);
  CHECK(rl == trainer.env_steps());
  CHECK(trainer.env_steps() == H * (8 * 2 + 2 * 4));
  CHECK(trainer.progress().total_env_steps == H * (8 * 2 + 3 * 2 * 4));
  CHECK(trainer.policy_buffers().task(0).obs_dim() == 2);  // the inner observation, no BAMDP flag
  CHECK(trainer.last_stats().finite);
  CHECK(trainer.last_stats().latent.kl > 0);
  CHECK(trainer.last_stats().latent.exploration_q_loss > 0);

  using sb::test::config_error_message;
  using sb::test::contains;
  const auto tasks = small_tasks();
  auto bad = [&](auto edit) {
    return config_error_message([&] {
      auto x = c;
      edit(x);
      Metacure m(tasks, x, 1);
    });
  };
  // MetaCURE pairs RL row n with belief n: B must be L (the original silently requires it).
  const std::string pairing = bad([](Metacure::Config& x) { x.batch_per_task = 64; });
  CHECK(contains(pairing, "batch_per_task"));
  CHECK(contains(pairing, "E H = 60"));
  CHECK(contains(pairing, "got 64"));
  CHECK(bad([](Metacure::Config& x) { x.batch_per_task = 60; }) == "<no ConfigError>");
  CHECK(contains(bad([](Metacure::Config& x) { x.exploration_episodes = 2, x.batch_per_task = 60; }), "E H = 120"));
  CHECK(contains(bad([](Metacure::Config& x) { x.exploration_episodes = 0; }), "exploration_episodes"));
  CHECK(contains(bad([](Metacure::Config& x) { x.initial_exploration_rollouts = 0; }), "initial_exploration_rollouts"));
  CHECK(contains(bad([](Metacure::Config& x) { x.kl_weight = -1; }), "kl_weight"));
  CHECK(contains(bad([](Metacure::Config& x) { x.intrinsic_weight = NAN; }), "intrinsic_weight"));
  CHECK(contains(bad([](Metacure::Config& x) { x.reward_scale = 0; }), "reward_scale"));
  CHECK(contains(bad([](Metacure::Config& x) { x.resample_every = 0; }), "resample_every"));
}

TEST_CASE("MetaCURE: encoder inputs x_k = (o_k, a_{k-1}, r_{k-1}) with (a, r) = 0 at every inner episode's start") {
  auto c = tiny(Metacure::Config{});
  c.exploration_episodes = 2;  // L = 2 H: the second episode starts at input H
  c.rl_updates_per_iteration = 0;
  Metacure trainer(small_tasks(), c, 6);
  trainer.step();
  const auto& seq = trainer.encoder_buffer(0);
  REQUIRE(seq.max_length() == 2 * H);
  sb::Rng rng(3);
  sb::MaskedSequenceBatch<float> one;
  seq.sample(1, rng, one);
  for (sb::Index k = 0; k < 2 * H; ++k) CHECK(one.terminal(0, k) == (k == H - 1 ? 1.0f : 0.0f));  // the boundary flag
  trainer.rl_update_once(rng);
  const auto& last = trainer.last_update();
  const sb::Index M = c.meta_batch, L = 2 * H;
  REQUIRE(last.obs.cols() == (L + 1) * M);
  for (sb::Index m = 0; m < M; ++m) {
    CHECK(last.prev_action.col(m).isZero());  // x_0 = (o_0, 0, 0)
    CHECK(last.prev_reward(0, m) == 0);
    CHECK(last.prev_action.col(H * M + m).isZero());  // x_H = (o_0 of episode 2, 0, 0)
    CHECK(last.prev_reward(0, H * M + m) == 0);
    CHECK(!last.prev_action.col((H + 1) * M + m).isZero());
    CHECK(!last.prev_action.col(L * M + m).isZero());  // x_L = (o'_{L-1}, a_{L-1}, r_{L-1})
  }
  // x_{k+1} carries a_k of the sequence whose o_k is x_k's: the point robot moves by 0.1 a (the wrapper's map into [-0.1, 0.1]^2).
  for (sb::Index k = 1; k < H - 1; ++k) {
    const Eigen::Vector2f moved = last.obs.col((k + 1) * M) - last.obs.col(k * M);
    const Eigen::Vector2f a = last.prev_action.col((k + 1) * M);
    CHECK((moved - 0.1f * a).norm() < 1e-5f);
  }
}

TEST_CASE("MetaCURE: the encoder's gradient is d(c^2 L_Q + kl_weight KL)/dtheta through z_n only (central differences, double)") {
  auto c = tiny(MetacureDouble::Config{});
  c.rl_updates_per_iteration = 0;  // the first step only collects
  c.kl_weight = 0.7;
  c.reward_scale = 3;
  for (const auto form : {sb::MetacureKl::code, sb::MetacureKl::consistent}) {
    c.kl = form;
    MetacureDouble trainer(small_tasks(), c, 3);
    trainer.step();
    auto before = trainer.encoder();  // theta before the update's Adam step
    sb::Rng rng(9);
    trainer.rl_update_once(rng);
    const auto& last = trainer.last_update();
    const sb::Index M = c.meta_batch, L = H, K = 3, d_o = trainer.observation_dim();
    // dL_Q/dz_n: the z rows of the exploitation critic's input gradient, RL row m L + n <-> belief n of task m.
    const Eigen::MatrixXd& dx = trainer.agent().critic_obs_gradient();
    REQUIRE(dx.cols() == M * L);
    Eigen::MatrixXd g(K, M * L);
    for (sb::Index m = 0; m < M; ++m)
      for (sb::Index n = 0; n < L; ++n) g.col(n * M + m) = dx.col(m * L + n).segment(d_o, K);
    CHECK(g.norm() > 0);
    // L(theta) = c^2 sum g . z(theta) + w KL(b_0..b_{L-1}) with the update's eps: to first order
    // the critic loss depends on theta only through z, so its gradient is the same.
    auto loss = [&] {
      before.forward(last.prev_action, last.prev_reward, last.obs, M);
      const Eigen::MatrixXd mean = before.mean().leftCols(L * M), var = before.variance().leftCols(L * M);
      const Eigen::MatrixXd z = mean.array() + var.array().sqrt() * last.eps.array();
      Eigen::MatrixXd dm, dv;
      return c.reward_scale * c.reward_scale * (g.array() * z.array()).sum() +
             c.kl_weight * sb::metacure_kl<double>(mean, var, form, dm, dv);
    };
    for (std::size_t b = 0; b < before.num_parameter_blocks(); ++b) {
      const Eigen::VectorXd analytic = trainer.encoder().gradients(b);
      CHECK_MESSAGE(sb::test::check_gradient(loss, before.parameters(b), analytic).relative_error < 1e-6, "block ", b);
    }
  }
  // The exploration agent's and the predictors' losses leave the encoder's gradient unchanged.
  c.kl = sb::MetacureKl::code;
  MetacureDouble reference(small_tasks(), c, 3), changed(small_tasks(), [&] {
    auto x = c;
    x.intrinsic_weight = 5;
    x.reward_prediction_scale = 0.1;
    x.exploration.critic_optimizer.lr = 1e-2;
    x.predictor_optimizer.lr = 1e-2;
    return x;
  }(), 3);
  reference.step(), changed.step();
  sb::Rng r1(4), r2(4);
  for (int u = 0; u < 3; ++u) {
    reference.rl_update_once(r1), changed.rl_update_once(r2);
    for (std::size_t b = 0; b < reference.encoder().num_parameter_blocks(); ++b)
      CHECK(reference.encoder().gradients(b) == changed.encoder().gradients(b));
  }
  CHECK(reference.last_update().exploration_reward != changed.last_update().exploration_reward);
}

TEST_CASE("MetaCURE: the exploration reward is r + w r_int from the stepped predictors") {
  auto c = tiny(MetacureDouble::Config{});
  c.rl_updates_per_iteration = 0;
  c.intrinsic_weight = 0.2;
  MetacureDouble trainer(small_tasks(), c, 8);
  trainer.step();
  sb::Rng rng(2);
  trainer.rl_update_once(rng);
  const auto& last = trainer.last_update();
  CHECK(last.intrinsic_reward.cols() == c.meta_batch * H);
  CHECK(last.intrinsic_reward.norm() > 0);
  // r = exploration_reward - w r_int is the batch's reward: 0 or 1 on the sparse point robot.
  const Eigen::MatrixXd r = last.exploration_reward - 0.2 * last.intrinsic_reward;
  CHECK((r.array().abs() < 1e-12 || (r.array() - 1).abs() < 1e-12).all());
}

TEST_CASE("MetaCURE: an RL update allocates nothing once every task's predictor has been used") {
  auto c = tiny(Metacure::Config{});
  c.rl_updates_per_iteration = 0;
  Metacure trainer(small_tasks(), c, 8);
  trainer.step();
  sb::Rng rng(2);
  // Each per-task predictor sizes its buffers on its first fit: 30 updates of 4 tasks see all 8.
  for (int u = 0; u < 30; ++u) trainer.rl_update_once(rng);
  sb::test::AllocationScope scope;
  trainer.rl_update_once(rng);
  trainer.rl_update_once(rng);
  CHECK(scope.count() == 0);
}

TEST_CASE("MetaCURE: the meta-test explores with the running belief, then exploits one z from the whole exploration context") {
  auto c = tiny(Metacure::Config{});
  Metacure trainer(small_tasks(), c, 6);
  while (!trainer.step()) {
  }
  struct Seen {
    sb::Index episode, input_rows;
    Eigen::VectorXf z, mean, variance, obs, next, action;
    float reward;
  };
  const auto tasks = trainer.task_list(trainer.tasks(), {trainer.tasks().eval_tasks()[0]});
  auto run = [&](sb::Index episodes) {
    std::vector<Seen> steps;
    sb::Rng rng(4);
    trainer.evaluate(tasks, rng, episodes, [&](const Metacure::Step& s) {
      steps.push_back({s.episode, s.agent_input->rows(), s.belief->z.col(0), s.belief->mean.col(0),
                       s.belief->variance.col(0), s.observation->head(2).cast<float>(),
                       s.next_observation->head(2).cast<float>(), s.action->cast<float>(), float(s.result->reward)});
    });
    return steps;
  };
  const std::vector<Seen> steps = run(3);  // E = 1: one exploration episode, then two exploiting
  REQUIRE(steps.size() == 3 * H);
  for (sb::Index i = 0; i < 3 * H; ++i) {
    const Seen& s = steps[std::size_t(i)];
    CHECK(s.episode == i / H);
    CHECK(s.input_rows == (i < H ? 2 + 2 * 3 : 2 + 3));  // [o, mu, var] exploring, [o, z] exploiting
    if (i > 0 && i < H) CHECK(s.mean != steps[std::size_t(i - 1)].mean);  // re-inferred every step
    if (i > H) CHECK(s.z == steps[std::size_t(i - 1)].z);                // one z for both exploiting episodes
  }
  // The exploiting belief is the encoder's after x_0..x_H of the exploration episode.
  auto& enc = trainer.encoder();
  auto state = enc.initial_state(1);
  Eigen::MatrixXf a = Eigen::MatrixXf::Zero(2, 1), r = Eigen::MatrixXf::Zero(1, 1);
  for (sb::Index k = 0; k <= H; ++k) {
    const Eigen::MatrixXf o = k < H ? steps[std::size_t(k)].obs : steps[std::size_t(H - 1)].next;
    if (k > 0) a = steps[std::size_t(k - 1)].action, r(0, 0) = steps[std::size_t(k - 1)].reward;
    enc.step(a, r, o, state);
    if (k < H) CHECK((enc.step_mean().col(0) - steps[std::size_t(k)].mean).norm() < 1e-6f);
  }
  CHECK((enc.step_mean().col(0) - steps[std::size_t(H)].mean).norm() < 1e-6f);
  CHECK((enc.step_variance().col(0) - steps[std::size_t(H)].variance).norm() < 1e-6f);
  CHECK(steps[std::size_t(H)].z != steps[std::size_t(H)].mean);  // a sample, not the mean
  // N = 1: nothing to explore with; the one episode exploits a prior sample.
  const std::vector<Seen> single = run(1);
  CHECK(single[0].input_rows == 2 + 3);
  CHECK(single[0].mean == Eigen::VectorXf::Zero(3));
  CHECK(single[0].variance == Eigen::VectorXf::Ones(3));
}

TEST_CASE("MetaCURE: same seed, same bits on 1 or 2 threads; a checkpoint resumes bit-identically") {
  const auto tasks = small_tasks();
  auto c = tiny(Metacure::Config{});
  c.consider_dynamics = true;  // the transition predictors are state too
  Metacure a(tasks, c, 7);
  while (!a.step()) {
  }
  Metacure b(tasks, c, 7);
  while (!b.step()) {
  }
  CHECK(flat(a) == flat(b));
  auto two = c;
  two.threads = 2;
  Metacure threaded(tasks, two, 7);
  while (!threaded.step()) {
  }
  CHECK(flat(threaded) == flat(a));
  Metacure first(tasks, c, 7);
  first.step();
  first.step();
  std::stringstream state;
  {
    sb::OutputArchive out(state);
    out("trainer", first);
  }
  Metacure resumed(tasks, c, 99);
  {
    sb::InputArchive in(state);
    in("trainer", resumed);
  }
  CHECK(resumed.iteration() == 2);
  while (!resumed.step()) {
  }
  CHECK(flat(resumed) == flat(a));
  CHECK(resumed.env_steps() == a.env_steps());
  sb::Rng e1(3), e2(3);
  const auto eval = a.task_list(tasks, tasks.eval_tasks());
  CHECK(resumed.evaluate(eval, e1).return_mean == a.evaluate(eval, e2).return_mean);
  CHECK(a.last_stats().finite);
}

TEST_CASE("MetaCURE with the SNAIL encoder: trains, evaluates, reruns bit-identically and resumes") {
  using Snail = sb::MetacureTrainer<sb::PointRobotTasks, sb::SAC<sb::TanhGaussianPolicy<sb::MLP>, sb::TwinCritic<sb::MLP>>,
                                    sb::SnailBeliefEncoder<float>>;
  const auto tasks = small_tasks();
  auto c = tiny(Snail::Config{});
  c.encoder = {.embedding = {8, 8}, .dense_blocks = 6, .filters = 4, .attention_dim = 8, .latent_dim = 3};
  Snail a(tasks, c, 7), b(tasks, c, 7);
  a.step();
  b.step();
  std::stringstream state;
  {
    sb::OutputArchive out(state);
    out("trainer", a);
  }
  while (!a.step()) {
  }
  Snail resumed(tasks, c, 99);
  {
    sb::InputArchive in(state);
    in("trainer", resumed);
  }
  while (!resumed.step()) {
  }
  while (!b.step()) {
  }
  CHECK(a.last_stats().finite);
  CHECK(a.last_stats().latent.encoder_grad_norm > 0);
  sb::Rng e1(3), e2(3), e3(3);
  const auto eval = a.task_list(tasks, tasks.eval_tasks());
  const double ra = a.evaluate(eval, e1).return_mean;
  CHECK(b.evaluate(eval, e2).return_mean == ra);
  CHECK(resumed.evaluate(eval, e3).return_mean == ra);
  for (std::size_t k = 0; k < a.encoder().num_parameter_blocks(); ++k) {
    CHECK(resumed.encoder().parameters(k) == a.encoder().parameters(k));
    CHECK(b.encoder().parameters(k) == a.encoder().parameters(k));
  }
}

TEST_CASE("MetaCURE presets: matched takes SimBelief's budget, agents and encoder widths; native is MetaCURE's") {
  const auto fast = sb::presets::point_robot::fast();
  const Metacure::Config m = sb::presets::metacure<sb::PointRobotTasks>(fast);
  CHECK(m.exploitation.policy_optimizer.lr == fast.agent.policy_optimizer.lr);
  CHECK(m.exploration.critic.net.hidden == fast.agent.critic.net.hidden);
  CHECK(m.reward_scale == doctest::Approx(1 / fast.agent.alpha));
  CHECK(m.encoder.latent_dim == fast.learner.vae.encoder.latent_dim);
  CHECK(m.encoder.trunk.hidden_dim == fast.learner.vae.encoder.hidden_dim);
  CHECK(m.exploration_episodes == 1);
  CHECK(m.batch_per_task == 0);  // L = E H
  // SimBelief's env steps: per task (initial and per visit) rollouts x N episodes, half exploring.
  CHECK(m.initial_exploration_rollouts + m.initial_episodes == fast.initial_rollouts * 2);
  CHECK(m.exploration_rollouts + m.prior_episodes + m.posterior_episodes + m.extra_posterior_episodes ==
        fast.rollouts_per_task * 2);
  CHECK(m.exploration_rollouts == fast.rollouts_per_task);
  CHECK(m.tasks_per_iteration == fast.tasks_per_iteration);
  const Metacure::Config n = sb::presets::point_robot::metacure_native();
  CHECK(n.exploitation.critic.net.hidden == std::vector<sb::Index>{300, 300, 300});
  CHECK(n.predictor.hidden == std::vector<sb::Index>{300, 300, 300});
  CHECK(n.encoder.latent_dim == 5);
  CHECK(n.kl_weight == 1e-3);
  CHECK(n.intrinsic_weight == 0.2);
  CHECK(n.reward_prediction_scale == 10);
  CHECK(n.kl == sb::MetacureKl::code);
  CHECK(n.post_belief == sb::MetacurePostBelief::shifted);
  CHECK(n.exploration_rollouts == 4);
  CHECK(n.iterations == 3000);
  // The MuJoCo suites' natives (templates on the Config type; the point robot's Config stands in).
  const auto cheetah = sb::presets::cheetah_vel_sparse::metacure_native<Metacure::Config>();
  CHECK(cheetah.encoder.latent_dim == 2);
  CHECK(cheetah.reward_scale == 10);
  CHECK(cheetah.exploitation.alpha == doctest::Approx(0.1));
  CHECK(cheetah.exploration.critic.net.hidden == std::vector<sb::Index>{300, 300, 300});
  CHECK(cheetah.exploitation.gamma == 0.99);
  CHECK(cheetah.reward_prediction_scale == 1);
  CHECK(!cheetah.consider_dynamics);
  const auto walker = sb::presets::walker_rand_params::metacure_native<Metacure::Config>();
  CHECK(walker.encoder.latent_dim == 4);
  CHECK(walker.meta_batch == 10);
  CHECK(walker.consider_dynamics);
  CHECK(walker.resample_every == 4);
  CHECK(walker.task_predictor.form == sb::TaskPredictorForm::one_hot);
  auto suited = m;
  sb::presets::walker_rand_params::metacure_suite(suited);
  CHECK(suited.consider_dynamics);
  CHECK(suited.task_predictor.form == sb::TaskPredictorForm::one_hot);
}

TEST_CASE("MetaCURE learns Point-Robot-Sparse above a random policy" * doctest::test_suite("learning")) {
  const learning_test::LearningResult r = learning_test::point_robot_learning<Metacure>(
      [](const sb::MetaTrainer<sb::PointRobotTasks>::Config& c) {
        return sb::presets::metacure<sb::PointRobotTasks>(c);
      });
  std::printf("MetaCURE point robot: eval success %.2f (random policy %.2f), return %.1f (random policy %.1f), %.0f s\n",
              r.trained_success, r.random_success, r.trained_return, r.random_return, r.seconds);
  CHECK(r.trained_return >= r.random_return + 10);
  CHECK(r.trained_success >= r.random_success + 0.2);
}
