// SPDX-License-Identifier: MIT
// model/latent_dynamics.hpp: L_dyn (paper eq. 4, docs/algorithm.md §3.2) gradients for every parameter block and for
// the belief samples, each loss part against an independent composition of the modules, the docs/algorithm.md
// §9 item 8 values through the std head, prediction/cache independence, allocation-free hot path,
// config errors, parameter blocks and serialization.
#include <doctest/doctest.h>
#include <simbelief/core/serialization.hpp>
#include <simbelief/distributions/diagonal_gaussian.hpp>
#include <simbelief/model/latent_dynamics.hpp>

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "env/config_error_check.hpp"
#include "support/allocation_counter.hpp"
#include "support/gradcheck.hpp"

namespace sb = simbelief;
using sb::test::check_gradient;

namespace latent_dynamics_test {
using Dynamics = sb::LatentDynamics<sb::MLPd, sb::MLPd, sb::BatchNormMLPd>;
using DynamicsF = sb::LatentDynamics<sb::MLP, sb::MLP, sb::BatchNormMLP>;
constexpr sb::Index d_o = 3, d_a = 2, K = 4, F = 8;

// Small widths so the finite-difference checks stay fast (F = 8 instead of 50).
inline Dynamics::Config small_config(sb::Index action_embedding, bool layer_norm = true) {
  Dynamics::Config c;
  c.reward = {.hidden = {6, 5}};
  c.transition = {.hidden = {6}, .output_activation = sb::Activation::relu};
  c.inverse = {.hidden = {6, 5}};
  c.state_encoder_hidden = {7, 6};
  c.latent_state_dim = F;
  c.augmented_embedding = 5;
  c.action_embedding = action_embedding;
  c.transition_width = 5;
  c.layer_norm = layer_norm;
  return c;
}

template <class S>
struct Batch {
  sb::Matrix<S> o, a, r, o_next, z, z_next;
};

template <class S>
Batch<S> make_batch(sb::Index n, sb::Index obs, sb::Index act, sb::Index latent, sb::Rng& rng) {
  Batch<S> b{sb::Matrix<S>(obs, n), sb::Matrix<S>(act, n), sb::Matrix<S>(1, n),
             sb::Matrix<S>(obs, n), sb::Matrix<S>(latent, n), sb::Matrix<S>(latent, n)};
  sb::fill_uniform(b.o, rng, -1.0, 1.0);
  sb::fill_uniform(b.o_next, rng, -1.0, 1.0);
  sb::fill_uniform(b.a, rng, -1.0, 1.0);
  sb::fill_uniform(b.r, rng, 0.0, 1.0);
  sb::fill_standard_normal(b.z, rng);
  sb::fill_standard_normal(b.z_next, rng);
  return b;
}

inline Eigen::VectorXd flat_copy(const Eigen::MatrixXd& m) { return Eigen::Map<const Eigen::VectorXd>(m.data(), m.size()); }

// h = 1e-5: some T_l gradients are ~1e-3, where the roundoff of h = 1e-6 (~1e-10 per entry) is already
// a few 1e-7 of the norm; the truncation error of h = 1e-5 stays ~1e-10.
inline void check_all_gradients(sb::Index action_embedding, bool layer_norm, unsigned seed) {
  sb::Rng rng(seed);
  Dynamics dyn({.obs = d_o, .act = d_a}, K, small_config(action_embedding, layer_norm), rng);
  Batch<double> b = make_batch<double>(6, d_o, d_a, K, rng);
  auto loss = [&] { return dyn.loss(b.o, b.a, b.r, b.o_next, b.z, b.z_next); };
  dyn.zero_grad();
  const sb::DynamicsStats stats = dyn.loss_and_gradients(b.o, b.a, b.r, b.o_next, b.z, b.z_next);
  CHECK(stats.finite);
  CHECK(stats.total == doctest::Approx(loss()).epsilon(1e-12));
  for (std::size_t i = 0; i < dyn.num_parameter_blocks(); ++i) {
    CAPTURE(i);
    const Eigen::VectorXd analytic = dyn.gradients(i);
    CHECK(analytic.cwiseAbs().maxCoeff() > 0);
    CHECK(check_gradient(loss, dyn.parameters(i), analytic, 1e-5).relative_error < 1e-6);
  }
  const Eigen::VectorXd dz = flat_copy(dyn.grad_z()), dz_next = flat_copy(dyn.grad_z_next());
  CHECK(check_gradient(loss, sb::test::flat(b.z), dz, 1e-5).relative_error < 1e-6);
  CHECK(check_gradient(loss, sb::test::flat(b.z_next), dz_next, 1e-5).relative_error < 1e-6);
}
}  // namespace latent_dynamics_test

using namespace latent_dynamics_test;

TEST_CASE("LatentDynamics: L_dyn gradients w.r.t. every parameter block, z and z' (double)") {
  SUBCASE("action_embedding > 0, LayerNorm") { check_all_gradients(3, true, 41); }
  SUBCASE("action_embedding = 0 (action dropped, point robot), LayerNorm") { check_all_gradients(0, true, 43); }
  SUBCASE("action_embedding > 0, no LayerNorm") { check_all_gradients(3, false, 47); }
}

TEST_CASE("LatentDynamics: each loss part against an independent composition of the modules") {
  sb::Rng rng(5);
  const Dynamics::Config c = small_config(3);
  Dynamics dyn({.obs = d_o, .act = d_a}, K, c, rng);
  REQUIRE(dyn.num_parameter_blocks() == 10);
  const sb::Index aug = c.augmented_embedding, ae = c.action_embedding;
  sb::MLPd g(d_o, F, {.hidden = c.state_encoder_hidden, .hidden_activation = sb::Activation::elu}, rng);
  sb::Lineard t_state(F + K, aug, {.activation = sb::Activation::relu}, rng);
  sb::Lineard t_action(d_a, ae, {.activation = sb::Activation::relu}, rng);
  sb::MLPd trunk(aug + ae, c.transition_width, c.transition, rng);
  sb::LayerNormd norm(c.transition_width, c.transition_width, {}, rng);
  sb::Lineard head(c.transition_width, 2 * F, {}, rng);
  sb::Lineard r_state(F + K, aug, {.activation = sb::Activation::relu}, rng);
  sb::Lineard r_action(d_a, ae, {.activation = sb::Activation::relu}, rng);
  sb::MLPd reward(aug + ae, 1, c.reward, rng);
  sb::BatchNormMLPd inverse(2 * (F + K), d_a, c.inverse, rng);
  std::vector<Eigen::VectorXd*> targets{&g.parameters(),       &t_state.parameters(),  &t_action.parameters(),
                                        &trunk.parameters(),   &norm.parameters(),     &head.parameters(),
                                        &r_state.parameters(), &r_action.parameters(), &reward.parameters(),
                                        &inverse.parameters()};
  for (std::size_t i = 0; i < targets.size(); ++i) {
    REQUIRE(targets[i]->size() == dyn.parameters(i).size());
    *targets[i] = dyn.parameters(i);
  }
  sb::fill_uniform(norm.parameters(), rng, 0.5, 1.5);  // a non-trivial LayerNorm affine map
  dyn.parameters(4) = norm.parameters();

  const sb::Index n = 5;
  Batch<double> b = make_batch<double>(n, d_o, d_a, K, rng);
  const sb::DynamicsStats stats = dyn.loss_and_gradients(b.o, b.a, b.r, b.o_next, b.z, b.z_next);

  const Eigen::MatrixXd g_o = g.predict(b.o), g_next = g.predict(b.o_next);
  CHECK((dyn.encoded_state() - g_o).cwiseAbs().maxCoeff() < 1e-14);
  CHECK((dyn.encoded_next_state() - g_next).cwiseAbs().maxCoeff() < 1e-14);
  auto concat = [](const Eigen::MatrixXd& top, const Eigen::MatrixXd& bottom) {
    Eigen::MatrixXd out(top.rows() + bottom.rows(), top.cols());
    out << top, bottom;
    return out;
  };
  const Eigen::MatrixXd s_plus = concat(g_o, b.z), s_next_plus = concat(g_next, b.z_next);

  // L_T: mean over rows and F of 0.5 ((mu - g(o')) / sigma)^2 + log sigma, sigma = bounded_std(raw).
  const Eigen::MatrixXd t_in = concat(t_state.predict(s_plus), t_action.predict(b.a));
  const Eigen::MatrixXd raw = head.predict(norm.predict(trunk.predict(t_in)));
  double l_t = 0;
  for (sb::Index j = 0; j < n; ++j)
    for (sb::Index f = 0; f < F; ++f) {
      const double sigma = sb::bounded_std(raw(F + f, j));
      const double u = (raw(f, j) - g_next(f, j)) / sigma;
      l_t += 0.5 * u * u + std::log(sigma);
    }
  l_t /= double(n * F);
  CHECK(stats.transition == doctest::Approx(l_t).epsilon(1e-12));
  // the same through the public prediction and gaussian_nll
  Eigen::MatrixXd mean, std_dev, nll;
  dyn.predict_transition(dyn.encoded_state(), b.z, b.a, mean, std_dev);
  CHECK((mean - raw.topRows(F)).cwiseAbs().maxCoeff() < 1e-14);
  sb::gaussian_nll<double>(mean, std_dev, dyn.encoded_next_state(), nll);
  CHECK(nll.mean() == doctest::Approx(stats.transition).epsilon(1e-12));

  // L_R: mean (R_l([g(o'), z'], a) - r)^2.
  const Eigen::MatrixXd r_hat = reward.predict(concat(r_state.predict(s_next_plus), r_action.predict(b.a)));
  double l_r = 0;
  for (sb::Index j = 0; j < n; ++j) l_r += (r_hat(0, j) - b.r(0, j)) * (r_hat(0, j) - b.r(0, j));
  CHECK(stats.reward == doctest::Approx(l_r / double(n)).epsilon(1e-12));
  CHECK((dyn.predict_reward(g_next, b.z_next, b.a) - r_hat).cwiseAbs().maxCoeff() < 1e-14);

  // L_I: mean |a - I_l([g(o), z, g(o'), z'])|, batch statistics over the n rows.
  const Eigen::MatrixXd a_hat = inverse.predict(concat(s_plus, s_next_plus));
  double l_i = 0;
  for (sb::Index j = 0; j < n; ++j)
    for (sb::Index d = 0; d < d_a; ++d) l_i += std::abs(b.a(d, j) - a_hat(d, j));
  CHECK(stats.inverse == doctest::Approx(l_i / double(n * d_a)).epsilon(1e-12));
  CHECK((dyn.predict_inverse(g_o, b.z, g_next, b.z_next) - a_hat).cwiseAbs().maxCoeff() < 1e-14);

  CHECK(stats.total == doctest::Approx(l_t + l_r / double(n) + l_i / double(n * d_a)).epsilon(1e-12));
  const sb::DynamicsStats evaluated = dyn.evaluate(b.o, b.a, b.r, b.o_next, b.z, b.z_next);
  CHECK(evaluated.transition == doctest::Approx(stats.transition).epsilon(1e-12));
  CHECK(evaluated.reward == doctest::Approx(stats.reward).epsilon(1e-12));
  CHECK(evaluated.inverse == doctest::Approx(stats.inverse).epsilon(1e-12));
}

TEST_CASE("LatentDynamics: docs/algorithm.md §9 item 8 through the model's std head (raw 0 -> 5.00005; NLL 0.818147)") {
  sb::Rng rng(3);
  Dynamics dyn({.obs = d_o, .act = d_a}, K, small_config(0), rng);
  // g = 1 everywhere: the last layer of g has W = 0, b = 1.
  Eigen::VectorXd& g = dyn.parameters(0);
  g.tail(F * 6 + F).setZero();
  g.tail(F).setOnes();
  // The T_l head is the last transition block; zero it so mu = 0 and the std rows' raw output is 0.
  std::size_t head = 0;
  for (std::size_t i = 0; i < dyn.num_parameter_blocks(); ++i)
    if (dyn.block_part(i) == sb::DynamicsPart::transition) head = i;
  Eigen::VectorXd& h = dyn.parameters(head);
  REQUIRE(h.size() == 5 * 2 * F + 2 * F);
  h.setZero();
  Batch<double> b = make_batch<double>(4, d_o, d_a, K, rng);
  const Eigen::MatrixXd ones = Eigen::MatrixXd::Ones(F, 4);
  Eigen::MatrixXd mean, std_dev;
  dyn.predict_transition(ones, b.z, b.a, mean, std_dev);
  CHECK(mean.cwiseAbs().maxCoeff() == 0.0);
  CHECK(std_dev.minCoeff() == doctest::Approx(5.00005).epsilon(1e-9));
  CHECK(std_dev.maxCoeff() == doctest::Approx(5.00005).epsilon(1e-9));
  // sigma = 2 via the std-row biases: mu = 0, target g(o') = 1 -> 0.5 * 0.25 + ln 2 = 0.818147.
  const double p = (2.0 - 1e-4) / (10.0 - 1e-4);
  h.tail(F).setConstant(std::log(p / (1.0 - p)));
  const sb::DynamicsStats stats = dyn.loss_and_gradients(b.o, b.a, b.r, b.o_next, b.z, b.z_next);
  CHECK(stats.transition == doctest::Approx(0.818147).epsilon(1e-6));
  CHECK(stats.transition == doctest::Approx(0.125 + std::log(2.0)).epsilon(1e-12));
}

TEST_CASE("LatentDynamics: predictions do not disturb the training caches or gradients") {
  sb::Rng rng(17);
  Dynamics dyn({.obs = d_o, .act = d_a}, K, small_config(3), rng);
  Batch<double> b = make_batch<double>(6, d_o, d_a, K, rng), other = make_batch<double>(9, d_o, d_a, K, rng);
  auto snapshot = [&] {
    Eigen::VectorXd all(0);
    for (std::size_t i = 0; i < dyn.num_parameter_blocks(); ++i) {
      Eigen::VectorXd next(all.size() + dyn.gradients(i).size());
      next << all, dyn.gradients(i);
      all = next;
    }
    return all;
  };
  dyn.zero_grad();
  const sb::DynamicsStats first = dyn.loss_and_gradients(b.o, b.a, b.r, b.o_next, b.z, b.z_next);
  const Eigen::VectorXd grads = snapshot();
  const Eigen::MatrixXd dz = dyn.grad_z(), dz_next = dyn.grad_z_next(), g_o = dyn.encoded_state(),
                        g_next = dyn.encoded_next_state();
  Eigen::MatrixXd mean, std_dev;
  const Eigen::MatrixXd g_other = Eigen::MatrixXd::Random(F, 9);
  dyn.predict_transition(g_other, other.z, other.a, mean, std_dev);
  dyn.predict_reward(g_other, other.z_next, other.a);
  dyn.predict_inverse(g_other, other.z, g_other, other.z_next);
  dyn.evaluate(other.o, other.a, other.r, other.o_next, other.z, other.z_next);
  CHECK(snapshot() == grads);
  CHECK(dyn.grad_z() == dz);
  CHECK(dyn.grad_z_next() == dz_next);
  CHECK(dyn.encoded_state() == g_o);
  CHECK(dyn.encoded_next_state() == g_next);
  dyn.zero_grad();
  CHECK(snapshot().cwiseAbs().maxCoeff() == 0.0);
  const sb::DynamicsStats second = dyn.loss_and_gradients(b.o, b.a, b.r, b.o_next, b.z, b.z_next);
  CHECK(second.total == first.total);
  CHECK(snapshot() == grads);
  CHECK(dyn.grad_z() == dz);
  CHECK(dyn.grad_z_next() == dz_next);
  dyn.loss_and_gradients(b.o, b.a, b.r, b.o_next, b.z, b.z_next);  // accumulates
  CHECK((snapshot() - 2.0 * grads).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("LatentDynamics: NaN input is reported in the stats, not thrown") {
  sb::Rng rng(19);
  Dynamics dyn({.obs = d_o, .act = d_a}, K, small_config(0), rng);
  Batch<double> b = make_batch<double>(4, d_o, d_a, K, rng);
  CHECK(dyn.loss_and_gradients(b.o, b.a, b.r, b.o_next, b.z, b.z_next).finite);
  b.r(0, 2) = std::numeric_limits<double>::quiet_NaN();
  const sb::DynamicsStats stats = dyn.loss_and_gradients(b.o, b.a, b.r, b.o_next, b.z, b.z_next);
  CHECK_FALSE(stats.finite);
  CHECK(std::isfinite(stats.transition));
}

TEST_CASE("LatentDynamics: no allocation after warm-up at 4096 rows (float, point-robot sizes)") {
  sb::Rng rng(23);
  DynamicsF::Config c;
  c.transition = {.hidden = {64}, .output_activation = sb::Activation::relu};
  c.reward = {.hidden = {64, 32}};
  c.inverse = {.hidden = {64, 64}};
  c.action_embedding = 0;
  DynamicsF dyn({.obs = 3, .act = 2}, 10, c, rng);
  Batch<float> b = make_batch<float>(4096, 3, 2, 10, rng);
  sb::Matrix<float> mean, std_dev;
  auto run = [&] {
    dyn.loss_and_gradients(b.o, b.a, b.r, b.o_next, b.z, b.z_next);
    dyn.predict_transition(dyn.encoded_state(), b.z, b.a, mean, std_dev);
    dyn.predict_reward(dyn.encoded_next_state(), b.z_next, b.a);
    dyn.predict_inverse(dyn.encoded_state(), b.z, dyn.encoded_next_state(), b.z_next);
    dyn.evaluate(b.o, b.a, b.r, b.o_next, b.z, b.z_next);
    dyn.zero_grad();
  };
  run();
  sb::test::AllocationScope scope;
  run();
  run();
  CHECK(scope.count() == 0);
  CHECK(dyn.grad_z().rows() == 10);
  CHECK(dyn.grad_z().cols() == 4096);
  CHECK(dyn.encoded_state().rows() == 50);
}

TEST_CASE("LatentDynamics: parameter blocks and their parts") {
  sb::Rng rng(29);
  using P = sb::DynamicsPart;
  Dynamics full({.obs = d_o, .act = d_a}, K, small_config(3, true), rng);
  const std::vector<P> expected{P::state_encoder, P::transition, P::transition, P::transition, P::transition,
                                P::transition,    P::reward,     P::reward,     P::reward,     P::inverse};
  REQUIRE(full.num_parameter_blocks() == expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) CHECK(full.block_part(i) == expected[i]);
  // parameter counts: g 3->7->6->8, T_l state (F+K)->5, action 2->3, trunk 8->6->5, LN 5, head 5->16
  CHECK(full.parameters(0).size() == (3 * 7 + 7) + (7 * 6 + 6) + (6 * 8 + 8));
  CHECK(full.parameters(1).size() == 12 * 5 + 5);
  CHECK(full.parameters(2).size() == 2 * 3 + 3);
  CHECK(full.parameters(4).size() == 10);
  CHECK(full.parameters(5).size() == 5 * 16 + 16);
  CHECK(full.parameters(9).size() == (24 * 6 + 6 + 12) + (6 * 5 + 5 + 10) + (5 * 2 + 2));
  Dynamics bare({.obs = d_o, .act = d_a}, K, small_config(0, false), rng);
  const std::vector<P> fewer{P::state_encoder, P::transition, P::transition, P::transition,
                             P::reward,        P::reward,     P::inverse};
  REQUIRE(bare.num_parameter_blocks() == fewer.size());
  for (std::size_t i = 0; i < fewer.size(); ++i) CHECK(bare.block_part(i) == fewer[i]);
  CHECK_THROWS_AS(bare.block_part(7), std::out_of_range);
  // copies are deep
  Dynamics copy = full;
  copy.parameters(3).setZero();
  CHECK(full.parameters(3).cwiseAbs().maxCoeff() > 0);
}

TEST_CASE("LatentDynamics: invalid configs throw ConfigError naming class, field and value") {
  sb::Rng rng(1);
  using sb::test::config_error_message;
  using sb::test::contains;
  auto message = [&](auto edit, sb::Dims dims = {.obs = d_o, .act = d_a}, sb::Index latent = K) {
    Dynamics::Config c = small_config(3);
    edit(c);
    return config_error_message([&] { const Dynamics d(dims, latent, c, rng); });
  };
  auto expect = [](const std::string& m, const std::string& field, const std::string& value) {
    CAPTURE(m);
    CHECK(contains(m, "LatentDynamics::Config: " + field));
    CHECK(contains(m, "got " + value));
  };
  expect(message([](auto& c) { c.latent_state_dim = 0; }), "latent_state_dim", "0");
  expect(message([](auto& c) { c.augmented_embedding = -2; }), "augmented_embedding", "-2");
  expect(message([](auto& c) { c.action_embedding = -1; }), "action_embedding", "-1");
  expect(message([](auto& c) { c.transition_width = 0; }), "transition_width", "0");
  expect(message([](auto& c) { c.state_encoder_hidden = {64, 0}; }), "state_encoder_hidden", "0");
  expect(message([](auto& c) { c.min_std = 0; }), "min_std", "0");
  expect(message([](auto& c) { c.max_std = 1e-5; }), "max_std", "1e-05");
  expect(message([](auto& c) { c.max_std = std::numeric_limits<double>::infinity(); }), "max_std", "inf");
  const std::string latent = message([](auto&) {}, {.obs = d_o, .act = d_a}, 0);
  CHECK(contains(latent, "LatentDynamics: latent_dim"));
  CHECK(contains(message([](auto&) {}, {.obs = 0, .act = d_a}), "LatentDynamics: dims.obs"));
  CHECK(contains(message([](auto&) {}, {.obs = d_o, .act = 0}), "LatentDynamics: dims.act"));
  // errors of the nested module configs come from the modules themselves
  CHECK(contains(message([](auto& c) { c.inverse.eps = 0; }), "BasicBatchNormMLP::Config: eps"));
}

TEST_CASE("LatentDynamics: serialize round trip restores every block; a shape mismatch is detected") {
  sb::Rng rng(31);
  Dynamics a({.obs = d_o, .act = d_a}, K, small_config(3), rng);
  Dynamics b({.obs = d_o, .act = d_a}, K, small_config(3), rng);
  Batch<double> batch = make_batch<double>(6, d_o, d_a, K, rng);
  CHECK(a.loss(batch.o, batch.a, batch.r, batch.o_next, batch.z, batch.z_next) !=
        b.loss(batch.o, batch.a, batch.r, batch.o_next, batch.z, batch.z_next));
  std::stringstream ss;
  sb::OutputArchive out(ss);
  out("dynamics", a);
  sb::InputArchive in(ss);
  in("dynamics", b);
  for (std::size_t i = 0; i < a.num_parameter_blocks(); ++i) CHECK(a.parameters(i) == b.parameters(i));
  CHECK(a.loss(batch.o, batch.a, batch.r, batch.o_next, batch.z, batch.z_next) ==
        b.loss(batch.o, batch.a, batch.r, batch.o_next, batch.z, batch.z_next));
  Dynamics::Config wider = small_config(3);
  wider.latent_state_dim = F + 1;
  Dynamics mismatch({.obs = d_o, .act = d_a}, K, wider, rng);
  std::stringstream ss2;
  sb::OutputArchive out2(ss2);
  out2("dynamics", a);
  sb::InputArchive in2(ss2);
  CHECK_THROWS_AS(in2("dynamics", mismatch), sb::SerializationError);
}
