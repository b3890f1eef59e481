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
// Every block's gradient of L = sum w_mean . mean + w_var . variance over B = 2 sequences of 5 inputs.
template <class E>
void check_every_block_gradient(E& enc, double step) {
  const sb::Index L = 5, B = 2, K = enc.latent_dim();
  const Inputs in = random_inputs(L, B);
  const Eigen::MatrixXd w_mean = Eigen::MatrixXd::Random(K, L * B), w_var = Eigen::MatrixXd::Random(K, L * B);
  auto loss = [&] {
    enc.forward(in.prev_action, in.prev_reward, in.obs, B);
    return (w_mean.array() * enc.mean().array()).sum() + (w_var.array() * enc.variance().array()).sum();
  };
  loss();
  enc.zero_grad();
  enc.backward(w_mean, w_var);
  for (std::size_t b = 0; b < enc.num_parameter_blocks(); ++b) {
    const Eigen::VectorXd analytic = enc.gradients(b);
    CHECK_MESSAGE(sb::test::check_gradient(loss, enc.parameters(b), analytic, step).relative_error < 1e-6, "block ", b);
    CHECK(analytic.norm() > 0);
  }
  CHECK((enc.variance().array() > 0).all());
}

// Acting one input per step equals the sequence pass; changing input 3 of sequence 0 changes its
// beliefs from 3 on, nothing before and nothing of sequence 1; a checkpoint restores every block
// into an encoder built from another seed. `make(rng)` builds the encoder.
template <class Make>
void check_causal_acting_checkpoint(Make&& make) {
  sb::Rng rng(5), other(99);
  auto enc = make(rng);
  const sb::Index L = 5, B = 2;
  Inputs in = random_inputs(L, B);
  enc.forward(in.prev_action, in.prev_reward, in.obs, B);
  const Eigen::MatrixXd mean = enc.mean(), var = enc.variance();
  auto state = enc.initial_state(B);
  for (sb::Index k = 0; k < L; ++k) {
    enc.step(in.prev_action.middleCols(k * B, B), in.prev_reward.middleCols(k * B, B), in.obs.middleCols(k * B, B),
             state);
    CHECK((enc.step_mean() - mean.middleCols(k * B, B)).norm() < 1e-12);
    CHECK((enc.step_variance() - var.middleCols(k * B, B)).norm() < 1e-12);
  }
  in.obs.col(3 * B) << 5, -5, 5;
  enc.forward(in.prev_action, in.prev_reward, in.obs, B);
  for (sb::Index k = 0; k < L; ++k) {
    CHECK((enc.mean().col(k * B) == mean.col(k * B)) == (k < 3));
    CHECK(enc.mean().col(k * B + 1) == mean.col(k * B + 1));
  }
  std::stringstream s;
  {
    sb::OutputArchive out(s);
    out("encoder", enc);
  }
  auto restored = make(other);
  {
    sb::InputArchive ar(s);
    ar("encoder", restored);
  }
  restored.forward(in.prev_action, in.prev_reward, in.obs, B);
  CHECK(restored.mean() == enc.mean());
}

using Snail = sb::SnailBeliefEncoder<double>;
Snail::Config small_snail() { return {.embedding = {4, 4}, .dense_blocks = 2, .filters = 3, .attention_dim = 4, .latent_dim = 2}; }
}  // namespace

TEST_CASE("RecurrentBeliefEncoder: the gradient of every block through softplus, the head and BPTT (central differences)") {
  sb::Rng rng(3);
  Encoder enc({.obs = 3, .act = 2}, small(), rng);
  REQUIRE(enc.num_parameter_blocks() == 5);  // three embeddings, the GRU, the head
  check_every_block_gradient(enc, 1e-6);
}

TEST_CASE("RecurrentBeliefEncoder: causal; step() gives the sequence pass's beliefs; checkpoints") {
  check_causal_acting_checkpoint([](sb::Rng& rng) { return Encoder({.obs = 3, .act = 2}, small(), rng); });
}

TEST_CASE("SnailBeliefEncoder: MetaCURE's widths; the gradient of every block (central differences)") {
  sb::Rng rng(7);
  const Snail metacure({.obs = 2, .act = 2}, Snail::Config{}, rng);
  CHECK(metacure.feature_dim() == 64 + 2 * (6 * 16 + 32));  // 64 -> 160 -> 192 -> 288 -> 320
  CHECK(metacure.num_parameter_blocks() == 1 + 12 + 6 + 1);
  Snail enc({.obs = 3, .act = 2}, small_snail(), rng);
  REQUIRE(enc.num_parameter_blocks() == 1 + 4 + 6 + 1);
  // Near-uniform attention at initialisation gives query and key gradients of about 1e-4, where a
  // step of 1e-6 is dominated by rounding: a step of 1e-4 (truncation error O(h^2)).
  check_every_block_gradient(enc, 1e-4);
}

TEST_CASE("SnailBeliefEncoder: causal; step() over the inputs so far gives the sequence pass's beliefs; checkpoints") {
  check_causal_acting_checkpoint([](sb::Rng& rng) { return Snail({.obs = 3, .act = 2}, small_snail(), rng); });
}
