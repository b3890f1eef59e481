// SPDX-License-Identifier: MIT
// training/meta_trainer.hpp: schedule bookkeeping, determinism, and a seeded learning test on
// Point-Robot-Sparse against the random policy measured in the same test.
#include <doctest/doctest.h>
#include <simbelief/env/point_robot.hpp>
#include <simbelief/core/checkpoint.hpp>
#include <simbelief/core/serialization.hpp>
#include <simbelief/presets/varibad.hpp>
#include <simbelief/training/meta_trainer.hpp>

#include "support/point_robot_learning.hpp"
#include "support/tiny_trainer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

namespace sb = simbelief;
using Trainer = sb::MetaTrainer<sb::PointRobotTasks>;

using namespace trainer_test;

namespace contract_test {
// Types that miss one piece of a contract each: the concepts must reject them, and so must the
// template heads they constrain.
struct NoScalar {};
struct LearnerWithoutSequenceStep {  // every BeliefLearner call but sequence_update
  using Scalar = float;
  struct Config {};
  using ActingState = sb::BisimBeliefLearner<>::ActingState;
  using UpdateStats = sb::LatentStats;
  using SequenceStats = sb::ElboStats;
  LearnerWithoutSequenceStep(sb::Dims, Config, sb::Rng&) {}
  sb::Index agent_input_dim() const { return 1; }
  sb::Index stored_dim() const { return 1; }
  void begin_meta_episode(ActingState&) {}
  void observe(sb::ConstMatrixRef<float>, sb::ConstMatrixRef<float>, sb::ConstMatrixRef<float>, bool, ActingState&) {}
  void agent_input(sb::ConstMatrixRef<float>, const ActingState&, sb::Matrix<float>&) {}
  void store_row(sb::ConstMatrixRef<float>, const ActingState&, sb::Matrix<float>&) {}
  void prepare_agent_batch(const sb::Batch<float>&, sb::Batch<float>&) {}
  template <class C>
  sb::LatentStats update(const sb::Batch<float>&, sb::Index, sb::Index, sb::Rng&, C&) { return {}; }
  void rebuild_actor_input(const sb::Batch<float>&, sb::Matrix<float>&) {}
};
struct StatsWithoutMaxima {
  bool finite = true;
};
using SacAgent = sb::SAC<sb::TanhGaussianPolicy<sb::MLP>, sb::TwinCritic<sb::MLP>>;
template <class L>
concept TrainerAccepts = requires { typename sb::MetaTrainer<sb::PointRobotTasks, L>; };
template <class A>
concept TrainerAcceptsAgent = requires { typename sb::MetaTrainer<sb::PointRobotTasks, sb::BisimBeliefLearner<>, A>; };
}  // namespace contract_test

TEST_CASE("concepts of the upper layers: the library's types model them, incomplete ones do not") {
  using namespace contract_test;
  using Default = sb::BisimBeliefLearner<>;
  static_assert(sb::BeliefLearner<Default>);
  static_assert(sb::BeliefLearner<sb::BisimBeliefLearner<sb::GRUd, sb::LatentDynamics<sb::MLPd, sb::MLPd, sb::BatchNormMLPd>,
                                                         sb::GaussianMixtureBeliefd>>);
  static_assert(!sb::BeliefLearner<NoScalar>);
  static_assert(!sb::BeliefLearner<LearnerWithoutSequenceStep>);
  static_assert(!sb::BeliefLearner<SacAgent>);
  static_assert(sb::LatentDynamicsModel<sb::LatentDynamics<sb::MLP, sb::MLP, sb::BatchNormMLP>>);
  static_assert(!sb::LatentDynamicsModel<sb::MLP>);
  static_assert(sb::MixtureBelief<sb::GaussianMixtureBelief>);
  static_assert(!sb::MixtureBelief<sb::MLP>);
  static_assert(sb::SequenceRewardDecoder<sb::RewardDecoder>);
  static_assert(!sb::SequenceRewardDecoder<sb::MLP, sb::RewardDecoding>);
  static_assert(sb::UpdateStatistics<sb::LatentStats> && sb::UpdateStatistics<sb::ElboStats> &&
                sb::UpdateStatistics<sb::SACStats>);
  static_assert(!sb::UpdateStatistics<StatsWithoutMaxima>);
  static_assert(sb::MetaTrainerAgent<SacAgent>);
  static_assert(!sb::MetaTrainerAgent<Default>);
  static_assert(sb::CriticStep<sb::detail::CriticStepArchetype<float>, float>);
  static_assert(!sb::CriticStep<sb::detail::CriticStepArchetype<float>, double>);
  // The template heads refuse what the concepts refuse.
  static_assert(TrainerAccepts<Default>);
  static_assert(!TrainerAccepts<LearnerWithoutSequenceStep>);
  static_assert(!TrainerAccepts<sb::MLP>);
  static_assert(TrainerAcceptsAgent<SacAgent>);
  static_assert(!TrainerAcceptsAgent<sb::MLP>);
  // A double learner with a float agent: the scalars must agree.
  using DoubleLearner = sb::BisimBeliefLearner<sb::GRUd, sb::LatentDynamics<sb::MLPd, sb::MLPd, sb::BatchNormMLPd>,
                                               sb::GaussianMixtureBeliefd>;
  static_assert(!TrainerAccepts<DoubleLearner>);

  // keep_maxima keeps a NaN wherever it appears and otherwise takes the larger value per field.
  sb::LatentStats max, x;
  max.bisim = 2.0, max.kl = 1.0;
  x.bisim = 1.0, x.kl = std::nan("");
  sb::keep_maxima(max, x);
  CHECK(max.bisim == 2.0);
  CHECK(std::isnan(max.kl));
  x.kl = 5.0;
  sb::keep_maxima(max, x);
  CHECK(std::isnan(max.kl));
  // accumulate_stats sums weighted fields and ands the finite flags.
  sb::ElboStats sum, e{.reconstruction = 2.0, .kl = 4.0, .total = 6.0, .finite = false};
  sb::accumulate_stats(sum, e, 0.25);
  CHECK(sum.reconstruction == 0.5);
  CHECK(sum.kl == 1.0);
  CHECK(sum.total == 1.5);
  CHECK_FALSE(sum.finite);
}

TEST_CASE("MetaTrainer: the iteration's maxima are the largest per-update values") {
  sb::Rng rng(3);
  auto config = tiny_config();
  config.iterations = 1;
  config.rl_updates_per_iteration = 1;
  Trainer one_update(small_tasks(rng), config, rng);
  one_update.step(rng);
  const auto& st = one_update.last_stats();
  // With one update the maxima, the means and the last update are the same numbers.
  CHECK(st.sac_max.critic_grad_norm == st.sac.critic_grad_norm);
  CHECK(st.latent_max.latent_grad_norm == st.latent.latent_grad_norm);
  CHECK(st.latent_mean.latent_grad_norm == doctest::Approx(st.latent.latent_grad_norm));
  sb::Rng rng2(3);
  config.rl_updates_per_iteration = 4;
  Trainer four(small_tasks(rng2), config, rng2);
  four.step(rng2);
  const auto& s4 = four.last_stats();
  CHECK(s4.sac_max.critic_grad_norm >= s4.sac.critic_grad_norm);
  CHECK(s4.sac_max.critic_grad_norm >= s4.sac_mean.critic_grad_norm);
  CHECK(s4.latent_max.state_encoder_grad_norm >= s4.latent_mean.state_encoder_grad_norm);
  CHECK(s4.latent_max.state_encoder_grad_norm > 0);
}

TEST_CASE("MetaTrainer: iteration bookkeeping and invalid configuration") {
  sb::Rng rng(1);
  Trainer trainer(small_tasks(rng), tiny_config(), rng);
  CHECK_FALSE(trainer.step(rng));
  // iteration 0: 8 train tasks x 1 random meta-episode + 2 x 1 policy meta-episodes, T = 120
  CHECK(trainer.env_steps() == (8 + 2) * 120);
  CHECK(trainer.last_stats().finite);
  CHECK(trainer.step(rng));
  CHECK(trainer.iteration() == 2);
  CHECK(trainer.env_steps() == (8 + 2 + 2) * 120);
  CHECK(trainer.step(rng));  // done stays done
  CHECK(trainer.iteration() == 2);
  const auto eval = trainer.evaluate(trainer.task_list(trainer.tasks(), trainer.tasks().eval_tasks()), rng);
  CHECK(eval.tasks == 2);
  CHECK(eval.episode_returns.size() == 2);
  CHECK(eval.success >= 0.0);
  CHECK(eval.success <= 1.0);

  auto bad = tiny_config();
  bad.meta_batch = 0;
  CHECK_THROWS_WITH_AS(Trainer(small_tasks(rng), bad, rng), "MetaTrainer::Config: meta_batch must be >= 1, got 0",
                       sb::ConfigError);
  bad = tiny_config();
  bad.products = sb::ProductPrecision::bfloat16;
  if constexpr (sb::detail::bf16_products_available) {
    CHECK_NOTHROW(Trainer(small_tasks(rng), bad, rng));
  } else {
    CHECK_THROWS_WITH_AS(Trainer(small_tasks(rng), bad, rng),
                         doctest::Contains("MetaTrainer::Config: products bfloat16 needs a build"), sb::ConfigError);
  }
  bad = tiny_config();
  bad.threads = 0;
  CHECK_THROWS_WITH_AS(Trainer(small_tasks(rng), bad, rng), "MetaTrainer::Config: threads must be in [1, 256], got 0",
                       sb::ConfigError);
  bad.threads = 257;
  CHECK_THROWS_WITH_AS(Trainer(small_tasks(rng), bad, rng), "MetaTrainer::Config: threads must be in [1, 256], got 257",
                       sb::ConfigError);
}

TEST_CASE("MetaTrainer: the late SAC learning-rate decay follows its hand-checked schedule") {
  sb::Rng rng(3);
  auto c = tiny_config();
  c.iterations = 10;
  c.sac_lr_decay_start = 0.5;
  c.sac_lr_final_scale = 0.1;
  Trainer trainer(small_tasks(rng), c, rng);
  // s = 5: iterations 0..4 keep the rate; iteration 5 is 1/5 of the way, iteration 9 the last.
  for (sb::Index it = 0; it < 5; ++it) CHECK(trainer.sac_learning_rate_scale(it) == 1.0);
  CHECK(trainer.sac_learning_rate_scale(5) == doctest::Approx(1.0 - 0.9 * 0.2));
  CHECK(trainer.sac_learning_rate_scale(7) == doctest::Approx(1.0 - 0.9 * 0.6));
  CHECK(trainer.sac_learning_rate_scale(9) == doctest::Approx(0.1));
  CHECK(trainer.sac_learning_rate_scale(12) == doctest::Approx(0.1));  // beyond the end it stays
  for (int i = 0; i < 8; ++i) trainer.step(rng);
  CHECK(trainer.agent().learning_rate_scale() == doctest::Approx(1.0 - 0.9 * 0.6));  // set for iteration 7

  auto bad = tiny_config();
  bad.sac_lr_decay_start = 1.5;
  CHECK_THROWS_WITH_AS(Trainer(small_tasks(rng), bad, rng),
                       "MetaTrainer::Config: sac_lr_decay_start must be in [0, 1], got 1.5", sb::ConfigError);
  bad = tiny_config();
  bad.sac_lr_final_scale = 0.0;
  CHECK_THROWS_WITH_AS(Trainer(small_tasks(rng), bad, rng),
                       "MetaTrainer::Config: sac_lr_final_scale must be in (0, 1], got 0", sb::ConfigError);
  bad.sac_lr_final_scale = std::nan("");
  CHECK_THROWS_AS(Trainer(small_tasks(rng), bad, rng), sb::ConfigError);

  // Off (final scale 1, any start) is the constant-rate run bit for bit; on, the policy differs.
  auto policy_after = [](double start, double final_scale) {
    sb::Rng r(11);
    auto cfg = tiny_config();
    cfg.sac_lr_decay_start = start;
    cfg.sac_lr_final_scale = final_scale;
    Trainer t(small_tasks(r), cfg, r);
    while (!t.step(r)) {
    }
    const auto& p = t.agent().policy().parameters();
    return std::vector<float>(p.data(), p.data() + p.size());
  };
  const auto constant = policy_after(1.0, 1.0);
  CHECK(policy_after(0.0, 1.0) == constant);
  CHECK(policy_after(0.0, 0.5) != constant);
}

TEST_CASE("MetaTrainer: same seed gives identical results, with 1, 2, 3 or 4 threads") {
  auto run = [](sb::Index threads) {
    sb::Rng rng(77);
    auto c = tiny_config();
    c.threads = threads;
    Trainer trainer(small_tasks(rng), c, rng);
    while (!trainer.step(rng)) {
    }
    sb::Rng eval_rng(5);
    const auto r = trainer.evaluate(trainer.task_list(trainer.tasks(), trainer.tasks().eval_tasks()), eval_rng);
    std::vector<float> params(trainer.agent().policy().parameters().data(),
                              trainer.agent().policy().parameters().data() + trainer.agent().policy().parameters().size());
    const auto& enc = trainer.learner().vae().parameters(0);
    params.insert(params.end(), enc.data(), enc.data() + enc.size());
    return std::make_pair(r.return_mean, params);
  };
  const auto a = run(1), b = run(1), c = run(2), d = run(3), e = run(4);
  CHECK(a.first == b.first);
  CHECK(a.second == b.second);
  CHECK(a.second == c.second);  // the VAE worker changes nothing but the wall time
  CHECK(a.first == c.first);
  CHECK(a.second == d.second);  // more threads than cores: the same bits
  CHECK(a.second == e.second);
  CHECK(a.first == e.first);
}

TEST_CASE("MetaTrainer: RL updates at 2048 rows give the same bits on 1, 2, 3 or 4 threads (second-core lane), "
          "with or without the next batch drawn beside the actor step") {
  auto run = [](sb::Index threads, bool draw_next, sb::ProductPrecision products = sb::ProductPrecision::float32) {
    sb::Rng rng(31);
    auto c = tiny_config();
    c.products = products;
    c.agent.policy.net = {.hidden = {64, 64}};
    c.agent.critic.net = {.hidden = {64, 64}};
    c.learner.latent_belief_hidden = {64};
    c.meta_batch = 16;
    c.batch_per_task = 128;  // 2048 rows: the critic step runs on the lane, products are cut in two
    c.threads = threads;
    Trainer trainer(small_tasks(rng), c, rng);
    for (sb::Index t = 0; t < 8; ++t) trainer.collect_meta_episode(t, true, rng);
    for (int u = 0; u < 4; ++u) REQUIRE(trainer.rl_update_once(rng, draw_next && u < 3).finite);
    std::vector<float> params;
    auto append = [&](const auto& v) { params.insert(params.end(), v.data(), v.data() + v.size()); };
    append(trainer.agent().policy().parameters());
    append(trainer.agent().critic().net(0).parameters());
    append(trainer.agent().critic().net(1).parameters());
    append(trainer.learner().latent_network().parameters());
    auto& dynamics = trainer.learner().dynamics();  // g, T_l, R_l, I_l (their targets run on either side)
    for (std::size_t b = 0; b < dynamics.num_parameter_blocks(); ++b) append(dynamics.parameters(b));
    params.push_back(float(sb::uniform01(rng)));  // the main stream is where four plain updates leave it
    return params;
  };
  const auto one = run(1, false), two = run(2, false);
  REQUIRE(one.size() == two.size());
  CHECK(one == two);
  CHECK(run(1, true) == one);
  CHECK(run(2, true) == one);
  CHECK(run(3, true) == one);
  CHECK(run(4, false) == one);
  if constexpr (sb::detail::bf16_products_available) {
    // bfloat16 products: applied (other bits), and the lane's share of each product runs at the
    // same precision, so the thread count still changes nothing.
    const auto bf1 = run(1, false, sb::ProductPrecision::bfloat16), bf2 = run(2, true, sb::ProductPrecision::bfloat16);
    CHECK(bf1 == bf2);
    CHECK(bf1 != one);
    CHECK(std::all_of(bf1.begin(), bf1.end(), [](float v) { return std::isfinite(v); }));
  }
}

using learning_test::LearningResult;
using learning_test::point_robot_learning;

TEST_CASE("SimBelief learns Point-Robot-Sparse well above a random policy" * doctest::test_suite("learning")) {
  const LearningResult r = point_robot_learning([](Trainer::Config c) { return c; });
  std::printf("SimBelief point robot: eval success %.2f (random policy %.2f), return %.1f, %.0f s\n", r.trained_success,
              r.random_success, r.trained_return, r.seconds);
  CHECK(r.trained_success >= r.random_success + 0.3);
}

TEST_CASE("VariBAD (off-policy) learns Point-Robot-Sparse well above a random policy" * doctest::test_suite("learning")) {
  const LearningResult r = point_robot_learning([](Trainer::Config c) { return sb::presets::varibad(c); });
  std::printf("VariBAD point robot: eval success %.2f (random policy %.2f), return %.1f, %.0f s\n", r.trained_success,
              r.random_success, r.trained_return, r.seconds);
  CHECK(r.trained_success >= r.random_success + 0.3);
}

TEST_CASE("VariBAD presets: the latent belief off, BOReL's native values, the agent sees [o, mu_r, logvar_r]") {
  const Trainer::Config fast = sb::presets::point_robot::fast();
  const Trainer::Config matched = sb::presets::varibad(fast);
  CHECK(fast.learner.latent_belief);
  CHECK_FALSE(matched.learner.latent_belief);
  CHECK(matched.learner.belief.offset == sb::OffsetMode::none);
  CHECK(sb::presets::varibad(matched).learner.latent_belief == matched.learner.latent_belief);  // idempotent
  CHECK(matched.learner.vae.encoder.latent_dim == fast.learner.vae.encoder.latent_dim);  // matched: SimBelief's sizes
  CHECK(matched.agent.grad_clip_value == 18);
  const Trainer::Config native = sb::presets::point_robot::varibad_native();
  CHECK_FALSE(native.learner.latent_belief);
  CHECK(native.learner.vae.encoder.latent_dim == 5);
  CHECK(native.agent.grad_clip_value == 0);
  CHECK(native.iterations == 4000);
  CHECK(native.agent.gamma == 0.9);
  // The policy input under the native preset: d_o + 2K = 3 + 10 = 13 rows, [o, mu_r, logvar_r].
  sb::Rng rng(8);
  sb::BisimBeliefLearner<> learner({.obs = 3, .act = 2}, native.learner, rng);
  REQUIRE(learner.agent_input_dim() == 13);
  sb::BisimBeliefLearner<>::ActingState state;
  learner.begin_meta_episode(state);
  sb::Matrix<float> action(2, 1), next_obs(3, 1), reward(1, 1), x;
  action << 0.3f, -0.2f;
  next_obs << 0.1f, 0.4f, 0.0f;
  reward << 1.0f;
  learner.observe(action, next_obs, reward, false, state);
  learner.agent_input(next_obs, state, x);
  REQUIRE(x.rows() == 13);
  CHECK(x.topRows(3) == next_obs);
  CHECK(x.middleRows(3, 5) == state.mu_r);  // the mixture with weight 0 on b_l is b_r's mean exactly
  for (sb::Index k = 0; k < 5; ++k) CHECK(x(8 + k, 0) == doctest::Approx(state.logvar_r(k, 0)).epsilon(1e-6));
}

TEST_CASE("MetaTrainer: a checkpoint resumes bit-identically; corrupt checkpoints are rejected") {
  auto c = tiny_config();
  c.iterations = 3;
  c.sac_lr_decay_start = 0.0;  // the decay's rate is not stored: resume must set it from the iteration
  c.sac_lr_final_scale = 0.5;
  sb::Rng task_rng(1);
  const sb::PointRobotTasks tasks = small_tasks(task_rng);
  auto parameters = [](Trainer& t) {
    std::vector<float> p;
    auto append = [&p](const sb::Vector<float>& v) { p.insert(p.end(), v.data(), v.data() + v.size()); };
    append(t.agent().policy().parameters());
    append(t.agent().critic().target_parameters(1));
    append(t.learner().latent_network().parameters());
    for (std::size_t i = 0; i < t.learner().vae().num_parameter_blocks(); ++i) append(t.learner().vae().parameters(i));
    for (std::size_t i = 0; i < t.learner().dynamics().num_parameter_blocks(); ++i) append(t.learner().dynamics().parameters(i));
    return p;
  };
  sb::Rng rng_a(5);
  Trainer uninterrupted(tasks, c, rng_a);
  while (!uninterrupted.step(rng_a)) {
  }

  sb::Rng rng_b(5);
  Trainer first(tasks, c, rng_b);
  first.step(rng_b);
  first.step(rng_b);
  std::stringstream state;
  {
    sb::OutputArchive out(state);
    out("trainer", first);
    out("rng", rng_b);
  }
  const std::string bytes = sb::encode_checkpoint({{"state", state.str()}});

  sb::Rng other(999);
  Trainer resumed(tasks, c, other);  // different initialisation, overwritten by the checkpoint
  sb::Rng rng_c(0);
  {
    const auto sections = sb::decode_checkpoint(bytes, "memory");
    std::stringstream in(sections.at("state"));
    sb::InputArchive ar(in);
    ar("trainer", resumed);
    ar("rng", rng_c);
  }
  CHECK(resumed.iteration() == 2);
  while (!resumed.step(rng_c)) {
  }
  CHECK(parameters(resumed) == parameters(uninterrupted));
  CHECK(resumed.env_steps() == uninterrupted.env_steps());

  std::string corrupt = bytes;
  corrupt[corrupt.size() / 2] ^= 0x20;
  CHECK_THROWS_AS(sb::decode_checkpoint(corrupt, "memory"), sb::SerializationError);
  CHECK_THROWS_AS(sb::decode_checkpoint(bytes.substr(0, bytes.size() - 7), "memory"), sb::SerializationError);
  std::string future = bytes;
  future[8] = 9;  // format version
  CHECK_THROWS_WITH_AS(sb::decode_checkpoint(future, "memory"),
                       "checkpoint memory: format version 9 is not supported (this build reads version 1)",
                       sb::SerializationError);
}

TEST_CASE("MetaTrainer: evaluate with an episode count and a per-step observer") {
  sb::Rng rng(11);
  Trainer trainer(small_tasks(rng), tiny_config(), rng);
  trainer.step(rng);
  const auto tasks = trainer.task_list(trainer.tasks(), trainer.tasks().eval_tasks());
  const sb::Index H = 60, K = trainer.learner().latent_dim(), d_o = 3;
  // The plain overload and the observer overload with N episodes make the same draws and results.
  sb::Rng a(5), b(5), c(5);
  const auto plain = trainer.evaluate(tasks, a);
  std::vector<Trainer::Step> steps;
  std::vector<Eigen::VectorXd> observations, next_observations;
  std::vector<Eigen::MatrixXf> mu_r, mu_mix;
  double reward_sum = 0;
  const auto observed = trainer.evaluate(tasks, b, 2, [&](const Trainer::Step& s) {
    steps.push_back(s);
    observations.push_back(*s.observation);
    next_observations.push_back(*s.next_observation);
    mu_r.push_back(s.belief->mu_r);
    mu_mix.push_back(s.agent_input->middleRows(d_o, K));  // x = [o; mixture mean; mixture log-variance]
    reward_sum += s.result->reward;
    CHECK(s.action->size() == 2);
    CHECK(s.belief->logvar_l.rows() == K);
    CHECK(s.agent_input->rows() == d_o + 2 * K);
  });
  CHECK(a() == b());
  CHECK(plain.success == observed.success);
  CHECK(plain.return_mean == observed.return_mean);
  CHECK(plain.episode_returns == observed.episode_returns);
  REQUIRE(steps.size() == tasks.size() * 2 * H);
  CHECK(reward_sum / double(tasks.size()) == doctest::Approx(observed.return_mean));
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const sb::Index within = sb::Index(i % (2 * H));
    CHECK(steps[i].task == sb::Index(i / (2 * H)));
    CHECK(steps[i].episode == within / H);
    CHECK(steps[i].step == within % H);
    CHECK(observations[i].size() == d_o);
    CHECK(mu_r[i].rows() == K);
    CHECK(mu_mix[i].rows() == K);
    // Within an episode the next observation is the one acted on at the next step (B6 aside).
    if (within % H != H - 1) CHECK(next_observations[i].head(2) == observations[i + 1].head(2));
  }
  // Step 0 of each meta-episode holds the prior b_r, the same for every task.
  CHECK(mu_r[0] == mu_r[std::size_t(2 * H)]);
  // With 3 episodes the first 2 are the 2-episode evaluation (one start-state draw per meta-episode).
  const auto three = trainer.evaluate(tasks, c, 3, [](const auto&) {});
  REQUIRE(three.episode_returns.size() == 3);
  CHECK(three.episode_returns[0] == observed.episode_returns[0]);
  CHECK(three.episode_returns[1] == observed.episode_returns[1]);
  sb::Rng d(5);
  CHECK_THROWS_AS(trainer.evaluate(tasks, d, 0, [](const auto&) {}), sb::ConfigError);
}

TEST_CASE("ExecutionContext: validates its config, hands out its Compute, runs side jobs beside") {
  CHECK_THROWS_WITH_AS(sb::ExecutionContext({.threads = 0}), "ExecutionConfig: threads must be in [1, 256], got 0",
                       sb::ConfigError);
  for (const sb::Index threads : {1, 2, 3}) {
    sb::ExecutionContext context({.threads = threads});
    CHECK(context.threads() == threads);
    int order = 0, side_at = -1, main_at = -1;
    context.run_beside([&] { side_at = order++; }, [&] { main_at = order++; });
    CHECK(order == 2);
    CHECK(side_at >= 0);
    CHECK(main_at >= 0);
    if (threads == 1) CHECK(main_at == 0);  // one thread: main first, then the side job
    // What either job throws reaches the caller, and the context stays usable.
    CHECK_THROWS_AS(context.run_beside([] { throw std::runtime_error("side"); }, [] {}), std::runtime_error);
    CHECK_THROWS_AS(context.run_beside([] {}, [] { throw std::runtime_error("main"); }), std::runtime_error);
    int ran = 0;
    context.run_beside([&] { ++ran; }, [&] { ++ran; });
    CHECK(ran == 2);
    const sb::Compute compute = context.compute();
    CHECK(compute.has_lane() == (threads > 1));
    CHECK(compute.products() == sb::ProductPrecision::float32);
    CHECK_FALSE(compute.without_lane().has_lane());
  }
  CHECK_FALSE(sb::Compute{}.has_lane());
  CHECK(sb::Compute{}.products() == sb::ProductPrecision::float32);
  if constexpr (sb::detail::bf16_products_available) {
    sb::ExecutionContext bf16({.threads = 2, .products = sb::ProductPrecision::bfloat16});
    CHECK(bf16.compute().products() == sb::ProductPrecision::bfloat16);
    CHECK(bf16.compute().without_lane().products() == sb::ProductPrecision::bfloat16);
  } else {
    CHECK_THROWS_AS(sb::ExecutionContext({.products = sb::ProductPrecision::bfloat16}), sb::ConfigError);
  }
}
