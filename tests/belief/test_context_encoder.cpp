// SPDX-License-Identifier: MIT
// belief/context_encoder.hpp: BPTT gradient checks for every block, the zero-width rule, the prior,
// step/sequence agreement, allocation-free acting, config errors, serialization.
#include <doctest/doctest.h>
#include <simbelief/belief/context_encoder.hpp>
#include <simbelief/core/serialization.hpp>

#include <sstream>
#include <string>

#include "support/allocation_counter.hpp"
#include "support/gradcheck.hpp"

namespace {
namespace sb = simbelief;
using sb::Index;
using sb::Matrix;

template <class S>
Matrix<S> random_matrix(Index rows, Index cols, sb::Rng& rng, double lo = -1.0, double hi = 1.0) {
  Matrix<S> m(rows, cols);
  sb::fill_uniform(m, rng, lo, hi);
  return m;
}

using EncoderD = sb::ContextEncoder<sb::GRUd>;
const EncoderD::Config small_config{.hidden_dim = 5, .latent_dim = 3, .action_embedding = 4, .state_embedding = 3,
                                    .reward_embedding = 2};

template <class Encoder>
std::string config_error(sb::Dims dims, typename Encoder::Config config) {
  sb::Rng rng(1);
  try {
    Encoder encoder(dims, config, rng);
  } catch (const sb::ConfigError& e) {
    return e.what();
  }
  return "<no ConfigError>";
}
}  // namespace

TEST_CASE("ContextEncoder: gradients of every parameter block through heads, BPTT with a reset, extractors") {
  sb::Rng rng(11);
  const Index T = 5, S = 3, d_o = 3, d_a = 2;
  EncoderD encoder({.obs = d_o, .act = d_a}, small_config, rng);
  REQUIRE(encoder.num_parameter_blocks() == 5);  // action, state, reward, GRU, heads
  sb::fill_uniform(encoder.parameters(3), rng, -0.7, 0.7);  // nonzero GRU biases: every term exercised
  const Eigen::MatrixXd actions = random_matrix<double>(d_a, T * S, rng), obs = random_matrix<double>(d_o, T * S, rng),
                        rewards = random_matrix<double>(1, T * S, rng);
  Eigen::MatrixXd reset = Eigen::MatrixXd::Ones(T, S);
  reset(2, 1) = 0;  // a reset in the middle of sequence 1
  const Index K = 3, H = 5;
  const Eigen::MatrixXd c_mean = random_matrix<double>(K, (T + 1) * S, rng),
                        c_logvar = random_matrix<double>(K, (T + 1) * S, rng),
                        c_hidden = random_matrix<double>(H, (T + 1) * S, rng);

  for (bool with_hidden : {false, true}) {
    CAPTURE(with_hidden);
    auto loss = [&] {
      encoder.encode_sequence(actions, obs, rewards, S, reset);
      double l = (encoder.mean().array() * c_mean.array()).sum() + (encoder.logvar().array() * c_logvar.array()).sum();
      if (with_hidden) l += (encoder.hidden().array() * c_hidden.array()).sum();
      return l;
    };
    encoder.zero_grad();
    loss();
    if (with_hidden) encoder.backward_sequence(c_mean, c_logvar, c_hidden);
    else encoder.backward_sequence(c_mean, c_logvar);
    for (std::size_t i = 0; i < encoder.num_parameter_blocks(); ++i) {
      CAPTURE(i);
      const Eigen::VectorXd analytic = encoder.gradients(i);
      CHECK(analytic.norm() > 0);
      CHECK(sb::test::check_gradient(loss, encoder.parameters(i), analytic).relative_error < 1e-6);
    }
  }
}

TEST_CASE("ContextEncoder: zero-width rule (point robot: action_embedding 0 -> GRU input 32 + 8 = 40)") {
  sb::Rng rng(2);
  sb::ContextEncoder<sb::GRU> encoder({.obs = 3, .act = 2},
                                      {.action_embedding = 0, .state_embedding = 32, .reward_embedding = 8}, rng);
  CHECK(encoder.input_dim() == 40);
  CHECK(encoder.net().input_dim() == 40);
  CHECK(encoder.num_parameter_blocks() == 4);
  CHECK(encoder.parameters(0).size() == 3 * 32 + 32);  // the state extractor comes first
  CHECK(encoder.parameters(1).size() == 1 * 8 + 8);
  CHECK(encoder.parameters(3).size() == 128 * 20 + 20);  // heads: Linear(128 -> 2K)
  const Index T = 4, S = 2;
  const Matrix<float> obs = random_matrix<float>(3, T * S, rng), rewards = random_matrix<float>(1, T * S, rng);
  encoder.encode_sequence(random_matrix<float>(2, T * S, rng), obs, rewards, S, Matrix<float>());
  const Matrix<float> mean = encoder.mean();
  encoder.encode_sequence(Matrix<float>(), obs, rewards, S, Matrix<float>());  // actions are not read
  CHECK(encoder.mean() == mean);
  CHECK(encoder.mean().cols() == (T + 1) * S);
  CHECK(encoder.hidden().rows() == 128);

  sb::ContextEncoder<sb::GRU> cheetah({.obs = 21, .act = 6}, {}, rng);
  CHECK(cheetah.input_dim() == 64);
  CHECK(cheetah.num_parameter_blocks() == 5);
}

TEST_CASE_TEMPLATE("ContextEncoder: the prior is the heads' biases and the t = 0 belief", S, float, double) {
  sb::Rng rng(3);
  sb::ContextEncoder<sb::BasicGRU<S>> encoder({.obs = 3, .act = 2}, {.latent_dim = 4}, rng);
  Matrix<S> mean, logvar;
  encoder.prior(3, mean, logvar);
  const sb::Vector<S>& head = encoder.parameters(encoder.num_parameter_blocks() - 1);
  REQUIRE(mean.rows() == 4);
  REQUIRE(mean.cols() == 3);
  for (Index c = 0; c < 3; ++c) {
    CHECK(mean.col(c) == head.segment(head.size() - 8, 4));
    CHECK(logvar.col(c) == head.tail(4));
  }
  const Index T = 3, B = 3;
  encoder.encode_sequence(random_matrix<S>(2, T * B, rng), random_matrix<S>(3, T * B, rng),
                          random_matrix<S>(1, T * B, rng), B, Matrix<S>());
  CHECK(encoder.mean().leftCols(B).isApprox(mean));
  CHECK(encoder.logvar().leftCols(B).isApprox(logvar));
  CHECK(encoder.hidden().leftCols(B).isZero());
}

TEST_CASE_TEMPLATE("ContextEncoder: step mode reproduces encode_sequence, resets included", S, float, double) {
  sb::Rng rng(4);
  sb::ContextEncoder<sb::BasicGRU<S>> encoder({.obs = 3, .act = 2}, {.latent_dim = 5, .reward_embedding = 8}, rng);
  const Index T = 7, B = 3;
  const Matrix<S> actions = random_matrix<S>(2, T * B, rng), obs = random_matrix<S>(3, T * B, rng),
                  rewards = random_matrix<S>(1, T * B, rng);
  Matrix<S> reset = Matrix<S>::Ones(T, B);
  reset(6, 0) = 0;  // reset-before-encode on the last transition (B4)
  reset(3, 2) = 0;
  encoder.encode_sequence(actions, obs, rewards, B, reset);
  typename sb::ContextEncoder<sb::BasicGRU<S>>::State h = encoder.initial_state(B);
  const double tol = std::is_same_v<S, float> ? 1e-5 : 1e-12;
  for (Index t = 0; t < T; ++t) {
    for (Index b = 0; b < B; ++b) h.col(b) *= reset(t, b);
    encoder.step(actions.middleCols(t * B, B), obs.middleCols(t * B, B), rewards.middleCols(t * B, B), h);
    CHECK((h - encoder.hidden().middleCols((t + 1) * B, B)).cwiseAbs().maxCoeff() < tol);
    CHECK((encoder.step_mean() - encoder.mean().middleCols((t + 1) * B, B)).cwiseAbs().maxCoeff() < tol);
    CHECK((encoder.step_logvar() - encoder.logvar().middleCols((t + 1) * B, B)).cwiseAbs().maxCoeff() < tol);
  }
}

TEST_CASE("ContextEncoder: no allocation after warm-up (step at a batch, encode + backward at a shape)") {
  sb::Rng rng(5);
  sb::ContextEncoder<sb::GRU> encoder({.obs = 3, .act = 2}, {.action_embedding = 0, .reward_embedding = 8}, rng);
  const Index T = 120, B = 4;
  const Matrix<float> obs = random_matrix<float>(3, T * B, rng), rewards = random_matrix<float>(1, T * B, rng);
  const Matrix<float> none, d = random_matrix<float>(10, (T + 1) * B, rng);
  Matrix<float> a1 = random_matrix<float>(2, 16, rng), o1 = random_matrix<float>(3, 16, rng),
                r1 = random_matrix<float>(1, 16, rng), prior_mean, prior_logvar;
  Matrix<float> h = encoder.initial_state(16);
  encoder.step(a1, o1, r1, h);
  encoder.prior(16, prior_mean, prior_logvar);
  encoder.encode_sequence(none, obs, rewards, B, none);
  encoder.backward_sequence(d, d);
  sb::test::AllocationScope scope;
  for (int i = 0; i < 3; ++i) {
    encoder.step(a1, o1, r1, h);
    encoder.prior(16, prior_mean, prior_logvar);
    encoder.encode_sequence(none, obs, rewards, B, none);
    encoder.backward_sequence(d, d);
  }
  CHECK(scope.count() == 0);
}

TEST_CASE("ContextEncoder: invalid configs throw ConfigError naming class, field and value") {
  const sb::Dims dims{.obs = 3, .act = 2};
  using E = sb::ContextEncoder<sb::GRU>;
  CHECK(config_error<E>(dims, {.latent_dim = 0}) == "ContextEncoder::Config: latent_dim must be > 0, got 0");
  CHECK(config_error<E>(dims, {.hidden_dim = -2}) == "ContextEncoder::Config: hidden_dim must be > 0, got -2");
  CHECK(config_error<E>(dims, {.action_embedding = -1}) ==
        "ContextEncoder::Config: action_embedding must be >= 0, got -1");
  CHECK(config_error<E>(dims, {.state_embedding = -3}) ==
        "ContextEncoder::Config: state_embedding must be >= 0, got -3");
  CHECK(config_error<E>(dims, {.reward_embedding = -4}) ==
        "ContextEncoder::Config: reward_embedding must be >= 0, got -4");
  CHECK(config_error<E>(dims, {.action_embedding = 0, .state_embedding = 0, .reward_embedding = 0}) ==
        "ContextEncoder::Config: action_embedding + state_embedding + reward_embedding must be > 0, got 0");
  CHECK(config_error<E>({.obs = 0, .act = 2}, {}) == "ContextEncoder: dims.obs must be > 0, got 0");
  CHECK(config_error<E>({.obs = 3, .act = 0}, {}) ==
        "ContextEncoder: dims.act must be > 0 when action_embedding > 0, got 0");
  CHECK(config_error<E>({.obs = 3, .act = 0}, {.action_embedding = 0}) == "<no ConfigError>");
}

TEST_CASE("ContextEncoder: serialization round-trips every block; copies are deep") {
  sb::Rng rng(6);
  EncoderD source({.obs = 3, .act = 2}, small_config, rng);
  EncoderD target({.obs = 3, .act = 2}, small_config, rng);
  std::stringstream stream;
  sb::OutputArchive out(stream);
  source.serialize(out);
  sb::InputArchive in(stream);
  target.serialize(in);
  for (std::size_t i = 0; i < source.num_parameter_blocks(); ++i) CHECK(target.parameters(i) == source.parameters(i));
  EncoderD copy = source;
  copy.parameters(0).setZero();
  CHECK(source.parameters(0) != copy.parameters(0));
}
