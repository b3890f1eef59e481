// SPDX-License-Identifier: MIT
// rl/recurrent_sac.hpp with rl/recurrent_actor.hpp, rl/recurrent_critic.hpp, rl/recurrent_trunk.hpp
// and rl/sequence_replay.hpp (RL²'s recurrent SAC): the input alignment, the masked TD loss and
// the alpha loss (hand values of docs/baselines.md, "RL²"), whole-sequence gradients through both
// GRUs (central differences, double), the target critic's copy and Polyak averaging, the sequence
// buffer, and no allocation in an update.
#include <doctest/doctest.h>
#include <simbelief/core/serialization.hpp>
#include <simbelief/nn/gru.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/rl/recurrent_sac.hpp>

#include "support/allocation_counter.hpp"
#include "support/gradcheck.hpp"

#include <cmath>
#include <sstream>

namespace sb = simbelief;

namespace rl2_test {
using SACd = sb::RecurrentSAC<sb::MLPd, sb::GRUd>;
using SACf = sb::RecurrentSAC<sb::MLP, sb::GRU>;

template <class Config>
Config small(Config c) {
  const sb::RecurrentTrunkConfig trunk{.action_embedding = 4, .reward_embedding = 3, .observation_embedding = 5,
                                       .hidden_dim = 6};
  c.actor.trunk = trunk;
  c.actor.shortcut_embedding = 5;
  c.actor.policy.net = {.hidden = {8}};
  c.critic.trunk = trunk;
  c.critic.shortcut_embedding = 12;
  c.critic.head = {.hidden = {8}};
  return c;
}

// Random sequences of the given lengths (obs 3, act 2) in a buffer.
template <class S>
sb::BasicSequenceReplay<S> filled(std::initializer_list<sb::Index> lengths, sb::Rng& rng) {
  sb::BasicSequenceReplay<S> buffer(3, 2, 1000);
  for (sb::Index L : lengths) {
    sb::Matrix<S> o(3, L + 1), a(2, L), r(1, L), d(1, L);
    sb::fill_uniform(o, rng, -1, 1);
    sb::fill_uniform(a, rng, -0.9, 0.9);
    sb::fill_uniform(r, rng, 0, 1);
    d.setZero();
    d(0, L - 1) = S(1);  // the last step reaches the goal
    buffer.add(o, a, r, d);
  }
  return buffer;
}

// Every parameter (or gradient) block of a component, flattened (for FD over all of them at once).
template <class C, class Block>
Eigen::VectorXd flattened(C& c, Block block) {
  sb::Index n = 0;
  for (std::size_t i = 0; i < c.num_parameter_blocks(); ++i) n += block(c, i).size();
  Eigen::VectorXd v(n);
  n = 0;
  for (std::size_t i = 0; i < c.num_parameter_blocks(); ++i) {
    v.segment(n, block(c, i).size()) = block(c, i);
    n += block(c, i).size();
  }
  return v;
}
template <class C>
Eigen::VectorXd all_parameters(C& c) {
  return flattened(c, [](C& x, std::size_t i) -> auto& { return x.parameters(i); });
}
template <class C>
Eigen::VectorXd all_gradients(C& c) {
  return flattened(c, [](C& x, std::size_t i) -> auto& { return x.gradients(i); });
}
template <class C>
void set_parameters(C& c, const Eigen::VectorXd& v) {
  sb::Index n = 0;
  for (std::size_t i = 0; i < c.num_parameter_blocks(); ++i) {
    c.parameters(i) = v.segment(n, c.parameters(i).size());
    n += c.parameters(i).size();
  }
}
}  // namespace rl2_test
using namespace rl2_test;

TEST_CASE("RL²: the actor reads (a_{t-1}, r_{t-1}, o_t) from (0, 0, o_0); the critic's current branch (o_t, a_t)") {
  sb::Rng rng(1);
  sb::BasicSequenceReplay<double> buffer(3, 2, 100);
  sb::Matrix<double> o(3, 3), a(2, 2), r(1, 2), d = sb::Matrix<double>::Zero(1, 2);
  o << 1, 2, 3, 4, 5, 6, 7, 8, 9;
  a << 0.1, 0.2, 0.3, 0.4;
  r << 0.5, 0.6;
  buffer.add(o, a, r, d);
  sb::MaskedSequenceBatch<double> batch;
  buffer.sample(1, rng, batch);
  REQUIRE(batch.steps == 2);
  CHECK(batch.obs == o);
  SACd sac({.obs = 3, .act = 2}, small(SACd::Config{}), rng);
  sac.critic_loss(batch, rng);
  // Input rows t = 0, 1, 2: (0, 0, o0), (a0, r0, o1), (a1, r1, o2).
  sb::Matrix<double> prev_a(2, 3), prev_r(1, 3);
  prev_a << 0, 0.1, 0.2, 0, 0.3, 0.4;
  prev_r << 0, 0.5, 0.6;
  CHECK(sac.previous_actions() == prev_a);
  CHECK(sac.previous_rewards() == prev_r);
  // Q_t sees a_t through its shortcut and a_{t-1} through its trunk: changing a_1 moves Q_1 only,
  // changing a_0 moves Q_0 (shortcut) and Q_1 (trunk).
  auto& critic = sac.critic();
  auto q_of = [&](const sb::Matrix<double>& actions) {
    sb::Matrix<double> pa(2, 2), pr(1, 2);
    pa << 0, actions(0, 0), 0, actions(1, 0);
    pr << 0, r(0, 0);
    return sb::Matrix<double>(critic.forward(pa, pr, o.leftCols(2), actions, 1));
  };
  const sb::Matrix<double> q = q_of(a);
  sb::Matrix<double> a1 = a, a0 = a;
  a1(0, 1) += 0.5;
  a0(0, 0) += 0.5;
  const sb::Matrix<double> q1 = q_of(a1), q0 = q_of(a0);
  CHECK(q1.col(0) == q.col(0));
  CHECK(q1.col(1) != q.col(1));
  CHECK(q0.col(0) != q.col(0));
  CHECK(q0.col(1) != q.col(1));
}

TEST_CASE("RL²: masked TD mean (hand value 0.5 per head) and the critic loss over padded sequences") {
  Eigen::MatrixXd q(1, 3), y(1, 3), m(1, 3);
  q << 1, 2, 3;
  y << 1, 1, 1;
  m << 1, 1, 0;
  CHECK(sb::masked_squared_error<double>(q, y, m) == doctest::Approx(0.5));
  sb::Rng rng(2);
  auto buffer = filled<double>({4, 2}, rng);
  sb::MaskedSequenceBatch<double> batch;
  buffer.sample(5, rng, batch);
  REQUIRE(batch.steps == 4);
  // A padded step has mask 0 and zero data; its length is the sampled sequence's.
  for (sb::Index b = 0; b < 5; ++b) {
    double valid = 0;
    for (sb::Index t = 0; t < 4; ++t) valid += batch.mask(0, t * 5 + b);
    CHECK((valid == 4 || valid == 2));
    if (valid == 2) CHECK(batch.action.col(2 * 5 + b).isZero());
  }
  SACd sac({.obs = 3, .act = 2}, small(SACd::Config{}), rng);
  sb::Rng r1(5), r2(5);
  sb::SACStats stats;
  sac.critic_gradients(batch, r1, stats);
  const double loss = sac.critic_loss(batch, r2);
  CHECK(stats.q_loss == doctest::Approx(loss).epsilon(1e-12));
  // The same loss by hand from the targets: only valid steps count.
  const sb::Index TB = 4 * 5;
  sb::Matrix<double> pa(2, TB), pr(1, TB);
  pa.leftCols(5).setZero();
  pr.leftCols(5).setZero();
  pa.rightCols(TB - 5) = batch.action.leftCols(TB - 5);
  pr.rightCols(TB - 5) = batch.reward.leftCols(TB - 5);
  const sb::Matrix<double> qs = sac.critic().forward(pa, pr, batch.obs.leftCols(TB), batch.action, 5);
  double sum = 0;
  for (sb::Index j = 0; j < TB; ++j)
    sum += batch.mask(0, j) * (std::pow(qs(0, j) - sac.last_target()(0, j), 2) + std::pow(qs(1, j) - sac.last_target()(0, j), 2));
  CHECK(loss == doctest::Approx(sum / batch.mask.sum()).epsilon(1e-12));
}

TEST_CASE("RL²: the alpha loss -alpha (mean log pi + H) (hand value 3) lowers alpha when the policy is wide") {
  const sb::AlphaLoss a = sb::sequence_alpha_loss(0.0, -1.0, -2.0);
  CHECK(a.value == doctest::Approx(3.0));
  CHECK(a.gradient == doctest::Approx(3.0));
  CHECK(sb::sequence_alpha_loss(std::log(2.0), -1.0, -2.0).gradient == doctest::Approx(6.0));
  sb::Rng rng(3);
  auto buffer = filled<float>({6, 6}, rng);
  sb::MaskedSequenceBatch<float> batch;
  buffer.sample(4, rng, batch);
  auto c = small(SACf::Config{});
  c.auto_entropy = true;
  c.alpha = 1.0;
  c.target_entropy = -50;  // far below any mean log pi here: the loss wants alpha smaller
  SACf sac({.obs = 3, .act = 2}, c, rng);
  const sb::SACStats s = sac.update(batch, rng);
  CHECK(s.alpha == doctest::Approx(1.0));
  CHECK(s.alpha_loss == doctest::Approx(-(s.log_prob_mean - 50)).epsilon(1e-5));
  CHECK(sac.current_alpha() < 1.0f);
}

TEST_CASE("RL²: whole-sequence gradients of L_Q and L_pi through both GRUs match central differences (T = 4, double)") {
  sb::Rng rng(4);
  auto buffer = filled<double>({4, 3}, rng);
  sb::MaskedSequenceBatch<double> batch;
  buffer.sample(3, rng, batch);
  REQUIRE(batch.steps == 4);
  auto c = small(SACd::Config{});
  c.alpha = 0.3;
  SACd sac({.obs = 3, .act = 2}, c, rng);
  // Move the target critic off the critic, so that y is not a function of the critic's parameters.
  for (std::size_t i = 0; i < sac.target_critic().num_parameter_blocks(); ++i)
    sac.target_critic().parameters(i).array() += 0.05;
  {
    sb::SACStats stats;
    sb::Rng draw(7);
    sac.critic_gradients(batch, draw, stats);
    const Eigen::VectorXd analytic = all_gradients(sac.critic());
    Eigen::VectorXd theta = all_parameters(sac.critic());
    auto loss = [&] {
      set_parameters(sac.critic(), theta);
      sb::Rng same(7);
      return sac.critic_loss(batch, same);
    };
    const auto r = sb::test::check_gradient(loss, theta, analytic);
    CHECK(r.relative_error < 1e-6);
    CHECK(analytic.norm() > 0);
    set_parameters(sac.critic(), theta);
  }
  {
    sb::SACStats stats;
    sb::Rng draw(8);
    sac.actor_gradients(batch, draw, stats);
    const Eigen::VectorXd analytic = all_gradients(sac.actor());
    Eigen::VectorXd theta = all_parameters(sac.actor());
    auto loss = [&] {
      set_parameters(sac.actor(), theta);
      sb::Rng same(8);
      return sac.actor_loss(batch, same);
    };
    const auto r = sb::test::check_gradient(loss, theta, analytic);
    CHECK(r.relative_error < 1e-6);
    // The GRU's own block carries gradient (the loss reaches it through time).
    const std::size_t rnn_block = sac.actor().trunk().num_parameter_blocks() - 1;
    CHECK(sac.actor().gradients(rnn_block).norm() > 0);
  }
}

TEST_CASE("RL²: the target critic is a deep copy, Polyak-averaged to 0.995^k") {
  sb::Rng rng(5);
  SACd sac({.obs = 3, .act = 2}, small(SACd::Config{}), rng);
  auto& critic = sac.critic();
  auto& target = sac.target_critic();
  REQUIRE(target.num_parameter_blocks() == critic.num_parameter_blocks());
  for (std::size_t i = 0; i < critic.num_parameter_blocks(); ++i) {
    CHECK(target.parameters(i) == critic.parameters(i));
    CHECK(target.parameters(i).data() != critic.parameters(i).data());
  }
  for (std::size_t i = 0; i < critic.num_parameter_blocks(); ++i) {
    critic.parameters(i).setZero();
    target.parameters(i).setOnes();
  }
  for (int k = 0; k < 3; ++k) target.soft_update_from(critic, 0.005);
  for (std::size_t i = 0; i < critic.num_parameter_blocks(); ++i)
    CHECK((target.parameters(i).array() - std::pow(0.995, 3)).abs().maxCoeff() < 1e-15);
}

TEST_CASE("RL²: the sequence buffer drops the oldest first, round-trips, and refuses inconsistent input") {
  sb::Rng rng(6);
  sb::BasicSequenceReplay<float> buffer(3, 2, 10);
  auto add = [&](sb::Index L, float tag) {
    sb::Matrix<float> o = sb::Matrix<float>::Constant(3, L + 1, tag), a = sb::Matrix<float>::Zero(2, L);
    sb::Matrix<float> r = sb::Matrix<float>::Constant(1, L, tag), d = sb::Matrix<float>::Zero(1, L);
    buffer.add(o, a, r, d);
  };
  add(4, 1);
  add(4, 2);
  CHECK(buffer.size() == 2);
  add(3, 3);  // 11 > 10 steps: the first goes
  CHECK(buffer.size() == 2);
  CHECK(buffer.steps() == 7);
  sb::MaskedSequenceBatch<float> batch;
  for (int k = 0; k < 20; ++k) {
    buffer.sample(2, rng, batch);
    for (sb::Index b = 0; b < 2; ++b) CHECK(batch.reward(0, b) != 1.0f);
  }
  std::stringstream ss;
  {
    sb::OutputArchive out(ss);
    out("buffer", buffer);
  }
  sb::BasicSequenceReplay<float> loaded(3, 2, 10);
  {
    sb::InputArchive in(ss);
    in("buffer", loaded);
  }
  CHECK(loaded.size() == 2);
  CHECK(loaded.steps() == 7);
  sb::Rng r1(9), r2(9);
  sb::MaskedSequenceBatch<float> x, y;
  buffer.sample(4, r1, x);
  loaded.sample(4, r2, y);
  CHECK(x.obs == y.obs);
  CHECK(x.reward == y.reward);
  CHECK(x.mask == y.mask);
  // A smaller capacity refuses the stored sequences, and leaves the buffer as it was.
  std::stringstream again;
  {
    sb::OutputArchive out(again);
    out("buffer", buffer);
  }
  sb::BasicSequenceReplay<float> small_buffer(3, 2, 5);
  {
    sb::InputArchive in(again);
    CHECK_THROWS_AS(in("buffer", small_buffer), sb::SerializationError);
  }
  CHECK(small_buffer.size() == 0);
  sb::Matrix<float> o(3, 4), a(2, 2), r(1, 3), d(1, 3);
  CHECK_THROWS_AS(buffer.add(o, a, r, d), sb::ConfigError);
  CHECK_THROWS_AS(sb::BasicSequenceReplay<float>(3, 2, 0), sb::ConfigError);
}

TEST_CASE("RL²: an update allocates nothing after the first; bad settings are named") {
  sb::Rng rng(7);
  auto buffer = filled<float>({8, 8, 8}, rng);
  sb::MaskedSequenceBatch<float> batch;
  SACf sac({.obs = 3, .act = 2}, small(SACf::Config{}), rng);
  buffer.sample(4, rng, batch);
  sac.update(batch, rng);
  {
    sb::test::AllocationScope scope;
    buffer.sample(4, rng, batch);
    sac.update(batch, rng);
    CHECK(scope.count() == 0);
  }
  auto bad = small(SACf::Config{});
  bad.tau = 0;
  CHECK_THROWS_WITH_AS(SACf({.obs = 3, .act = 2}, bad, rng), doctest::Contains("tau"), sb::ConfigError);
  bad = small(SACf::Config{});
  bad.critic.shortcut_embedding = 0;
  CHECK_THROWS_WITH_AS(SACf({.obs = 3, .act = 2}, bad, rng), doctest::Contains("shortcut_embedding"), sb::ConfigError);
  bad = small(SACf::Config{});
  bad.actor.trunk.observation_embedding = 0;
  CHECK_THROWS_WITH_AS(SACf({.obs = 3, .act = 2}, bad, rng), doctest::Contains("observation_embedding"), sb::ConfigError);
}
