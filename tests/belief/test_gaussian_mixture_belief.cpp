// SPDX-License-Identifier: MIT
// belief/gaussian_mixture_belief.hpp: moments, offsets, gradients, and the offset net trained by L_Q.
#include <doctest/doctest.h>
#include <simbelief/belief/gaussian_mixture_belief.hpp>
#include <simbelief/distributions/gaussian_mixture.hpp>

#include "support/gradcheck.hpp"

namespace sb = simbelief;
using Eigen::MatrixXd;

namespace mixture_test {
MatrixXd random(sb::Index r, sb::Index c, sb::Rng& rng, double scale) {
  MatrixXd m(r, c);
  sb::fill_standard_normal(m, rng);
  return m * scale;
}
}  // namespace mixture_test
using mixture_test::random;

TEST_CASE("mixture belief without offset equals the moment-matched mixture (docs/algorithm.md §9 item 3)") {
  sb::Rng rng(1);
  sb::GaussianMixtureBeliefd belief(1, 4, {}, rng);
  MatrixXd h = MatrixXd::Zero(4, 1);
  belief.predict(MatrixXd::Constant(1, 1, 0.4), MatrixXd::Constant(1, 1, -1.0), MatrixXd::Constant(1, 1, -0.2),
                 MatrixXd::Constant(1, 1, 0.5), h);
  CHECK(belief.mean()(0) == doctest::Approx(0.1));
  CHECK(std::exp(belief.log_variance()(0)) == doctest::Approx(1.098300).epsilon(1e-6));
  sb::GaussianMixtureBeliefd only_r(1, 4, {.weight_specific = 1, .weight_latent = 0}, rng);
  only_r.predict(MatrixXd::Constant(1, 1, 0.7), MatrixXd::Constant(1, 1, -0.3), MatrixXd::Constant(1, 1, 5.0),
                 MatrixXd::Constant(1, 1, 1.0), h);
  CHECK(only_r.mean()(0) == doctest::Approx(0.7));  // latent-off ablation: b_r only
  CHECK(only_r.log_variance()(0) == doctest::Approx(-0.3));
}

TEST_CASE("mixture belief: gradients w.r.t. both beliefs and the offset network, every mode (double)") {
  for (auto mode : {sb::OffsetMode::none, sb::OffsetMode::outside, sb::OffsetMode::inside}) {
    CAPTURE(int(mode));
    sb::Rng rng(3);
    const sb::Index k = 3, hdim = 6, n = 5;
    sb::GaussianMixtureBeliefd belief(k, hdim, {.weight_specific = 0.4, .weight_latent = 0.6, .offset = mode, .offset_hidden = {8}}, rng);
    // Push the raw delta_var away from the 1e-6 floor so the check stays on smooth ground.
    belief.offset_network().bias_view(1).tail(k).setConstant(0.3);
    MatrixXd mu_r = random(k, n, rng, 1), lv_r = random(k, n, rng, 0.3), mu_l = random(k, n, rng, 1),
             lv_l = random(k, n, rng, 0.3), h = random(hdim, n, rng, 1);
    const MatrixXd cm = random(k, n, rng, 1), cl = random(k, n, rng, 1);
    belief.zero_grad();
    belief.combine(mu_r, lv_r, mu_l, lv_l, h);
    belief.backward(cm, cl);
    auto loss = [&] {
      belief.predict(mu_r, lv_r, mu_l, lv_l, h);
      return (belief.mean().array() * cm.array() + belief.log_variance().array() * cl.array()).sum();
    };
    auto vec = [](const MatrixXd& m) { return Eigen::Map<const Eigen::VectorXd>(m.data(), m.size()); };
    const MatrixXd dmr = belief.d_mu_r(), dlr = belief.d_lv_r(), dml = belief.d_mu_l(), dll = belief.d_lv_l();
    const Eigen::VectorXd dtheta = belief.gradients(0);
    CHECK(sb::test::check_gradient(loss, sb::test::flat(mu_r), vec(dmr)).relative_error < 1e-6);
    CHECK(sb::test::check_gradient(loss, sb::test::flat(lv_r), vec(dlr)).relative_error < 1e-6);
    CHECK(sb::test::check_gradient(loss, sb::test::flat(mu_l), vec(dml)).relative_error < 1e-6);
    CHECK(sb::test::check_gradient(loss, sb::test::flat(lv_l), vec(dll)).relative_error < 1e-6);
    if (mode == sb::OffsetMode::none) {
      CHECK(dtheta.isZero());  // the released code: the offset has no influence
    } else {
      CHECK(dtheta.norm() > 0);
      CHECK(sb::test::check_gradient(loss, belief.parameters(0), dtheta).relative_error < 1e-6);
    }
  }
}

TEST_CASE("offset loss L_off = mean KL(N(dmu, dvar) || b_r): gradient (double)") {
  sb::Rng rng(5);
  const sb::Index k = 2, hdim = 4, n = 6;
  sb::GaussianMixtureBeliefd belief(k, hdim, {.offset_hidden = {8}}, rng);
  belief.offset_network().bias_view(1).tail(k).setConstant(0.5);
  const MatrixXd h = random(hdim, n, rng, 1), mu_r = random(k, n, rng, 1), lv_r = random(k, n, rng, 0.3);
  belief.zero_grad();
  const double value = belief.offset_loss_and_gradients(h, mu_r, lv_r);
  CHECK(value > 0);
  const Eigen::VectorXd g = belief.gradients(0);
  auto loss = [&] {
    sb::GaussianMixtureBeliefd copy = belief;
    return copy.offset_loss_and_gradients(h, mu_r, lv_r);
  };
  CHECK(sb::test::check_gradient(loss, belief.parameters(0), g).relative_error < 1e-6);
}
