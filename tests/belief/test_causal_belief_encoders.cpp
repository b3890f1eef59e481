// SPDX-License-Identifier: MIT
// belief/recurrent_belief_encoder.hpp and snail_belief_encoder.hpp: MetaCURE's causal encoders
// (recurrent and SNAIL): gradients of every parameter block (central differences in double),
// causality, and acting step by step against the sequence pass.
#include <doctest/doctest.h>
#include <simbelief/belief/recurrent_belief_encoder.hpp>
#include <simbelief/belief/snail_belief_encoder.hpp>
#include <simbelief/core/serialization.hpp>

#include "support/gradcheck.hpp"

#include <sstream>

namespace sb = simbelief;

namespace {
using Encoder = sb::RecurrentBeliefEncoder<sb::GRUd>;
Encoder::Config small() {
  Encoder::Config c;
  c.trunk = {.action_embedding = 3, .reward_embedding = 2, .observation_embedding = 4, .hidden_dim = 5};
  c.latent_dim = 2;
  return c;
}
struct Inputs {
  Eigen::MatrixXd prev_action, prev_reward, obs;
};
Inputs random_inputs(sb::Index L, sb::Index B) {
  return {Eigen::MatrixXd::Random(2, L * B), Eigen::MatrixXd::Random(1, L * B), Eigen::MatrixXd::Random(3, L * B)};
}
}  // namespace

TEST_CASE("RecurrentBeliefEncoder: the gradient of every block through softplus, the head and BPTT (central differences)") {
  sb::Rng rng(3);
  Encoder enc({.obs = 3, .act = 2}, small(), rng);
  const sb::Index L = 4, B = 2;
  const Inputs in = random_inputs(L, B);
  const Eigen::MatrixXd w_mean = Eigen::MatrixXd::Random(2, L * B), w_var = Eigen::MatrixXd::Random(2, L * B);
  auto loss = [&] {
    enc.forward(in.prev_action, in.prev_reward, in.obs, B);
    return (w_mean.array() * enc.mean().array()).sum() + (w_var.array() * enc.variance().array()).sum();
  };
  loss();
  enc.zero_grad();
  enc.backward(w_mean, w_var);
  REQUIRE(enc.num_parameter_blocks() == 5);  // three embeddings, the GRU, the head
  for (std::size_t b = 0; b < enc.num_parameter_blocks(); ++b) {
    const Eigen::VectorXd analytic = enc.gradients(b);
    const auto r = sb::test::check_gradient(loss, enc.parameters(b), analytic);
    CHECK_MESSAGE(r.relative_error < 1e-6, "block ", b);
    CHECK(analytic.norm() > 0);
  }
  CHECK((enc.variance().array() > 0).all());
}

TEST_CASE("RecurrentBeliefEncoder: the belief after input k sees inputs 0..k only; step() gives the sequence pass's beliefs") {
  sb::Rng rng(5);
  Encoder enc({.obs = 3, .act = 2}, small(), rng);
  const sb::Index L = 5, B = 2;
  Inputs in = random_inputs(L, B);
  enc.forward(in.prev_action, in.prev_reward, in.obs, B);
  const Eigen::MatrixXd mean = enc.mean(), var = enc.variance();
  // Acting, sequence 1 alone, one input per step.
  auto state = enc.initial_state(1);
  for (sb::Index k = 0; k < L; ++k) {
    const sb::Index c = k * B + 1;
    enc.step(in.prev_action.col(c), in.prev_reward.col(c), in.obs.col(c), state);
    CHECK((enc.step_mean() - mean.col(c)).norm() < 1e-12);
    CHECK((enc.step_variance() - var.col(c)).norm() < 1e-12);
  }
  // Changing input 3 of sequence 0 changes its beliefs from 3 on, nothing before, nothing of sequence 1.
  in.obs.col(3 * B) << 5, -5, 5;
  enc.forward(in.prev_action, in.prev_reward, in.obs, B);
  for (sb::Index k = 0; k < L; ++k) {
    CHECK((enc.mean().col(k * B) == mean.col(k * B)) == (k < 3));
    CHECK(enc.mean().col(k * B + 1) == mean.col(k * B + 1));
  }
  // Checkpoints hold every block.
  std::stringstream s;
  {
    sb::OutputArchive out(s);
    out("encoder", enc);
  }
  sb::Rng other(99);
  Encoder restored({.obs = 3, .act = 2}, small(), other);
  {
    sb::InputArchive ar(s);
    ar("encoder", restored);
  }
  restored.forward(in.prev_action, in.prev_reward, in.obs, B);
  CHECK(restored.mean() == enc.mean());
}

namespace {
using Snail = sb::SnailBeliefEncoder<double>;
Snail::Config small_snail() { return {.embedding = {4, 4}, .dense_blocks = 2, .filters = 3, .attention_dim = 4, .latent_dim = 2}; }
}  // namespace

TEST_CASE("SnailBeliefEncoder: MetaCURE's widths; the gradient of every block (central differences)") {
  sb::Rng rng(7);
  const Snail metacure({.obs = 2, .act = 2}, Snail::Config{}, rng);
  CHECK(metacure.feature_dim() == 64 + 2 * (6 * 16 + 32));  // 64 -> 160 -> 192 -> 288 -> 320
  CHECK(metacure.num_parameter_blocks() == 1 + 12 + 6 + 1);
  Snail enc({.obs = 3, .act = 2}, small_snail(), rng);
  const sb::Index L = 5, B = 2;
  const Inputs in = random_inputs(L, B);
  const Eigen::MatrixXd w_mean = Eigen::MatrixXd::Random(2, L * B), w_var = Eigen::MatrixXd::Random(2, L * B);
  auto loss = [&] {
    enc.forward(in.prev_action, in.prev_reward, in.obs, B);
    return (w_mean.array() * enc.mean().array()).sum() + (w_var.array() * enc.variance().array()).sum();
  };
  loss();
  enc.zero_grad();
  enc.backward(w_mean, w_var);
  REQUIRE(enc.num_parameter_blocks() == 1 + 4 + 6 + 1);
  // Near-uniform attention at initialisation gives query and key gradients of about 1e-4, where a
  // step of 1e-6 is dominated by rounding: a step of 1e-4 (truncation error O(h^2)).
  for (std::size_t b = 0; b < enc.num_parameter_blocks(); ++b) {
    const Eigen::VectorXd analytic = enc.gradients(b);
    CHECK_MESSAGE(sb::test::check_gradient(loss, enc.parameters(b), analytic, 1e-4).relative_error < 1e-6, "block ", b);
    CHECK(analytic.norm() > 0);
  }
}

TEST_CASE("SnailBeliefEncoder: causal; step() over the inputs so far gives the sequence pass's beliefs") {
  sb::Rng rng(8);
  Snail enc({.obs = 3, .act = 2}, small_snail(), rng);
  const sb::Index L = 5, B = 2;
  Inputs in = random_inputs(L, B);
  enc.forward(in.prev_action, in.prev_reward, in.obs, B);
  const Eigen::MatrixXd mean = enc.mean(), var = enc.variance();
  auto state = enc.initial_state(B);
  for (sb::Index k = 0; k < L; ++k) {
    enc.step(in.prev_action.middleCols(k * B, B), in.prev_reward.middleCols(k * B, B), in.obs.middleCols(k * B, B), state);
    CHECK((enc.step_mean() - mean.middleCols(k * B, B)).norm() < 1e-12);
    CHECK((enc.step_variance() - var.middleCols(k * B, B)).norm() < 1e-12);
  }
  in.obs.col(3 * B) << 5, -5, 5;
  enc.forward(in.prev_action, in.prev_reward, in.obs, B);
  for (sb::Index k = 0; k < L; ++k) {
    CHECK(((enc.mean().col(k * B) - mean.col(k * B)).norm() == 0) == (k < 3));
    CHECK(enc.mean().col(k * B + 1) == mean.col(k * B + 1));
  }
  std::stringstream s;
  {
    sb::OutputArchive out(s);
    out("encoder", enc);
  }
  sb::Rng other(99);
  Snail restored({.obs = 3, .act = 2}, small_snail(), other);
  {
    sb::InputArchive ar(s);
    ar("encoder", restored);
  }
  restored.forward(in.prev_action, in.prev_reward, in.obs, B);
  CHECK(restored.mean() == enc.mean());
}
