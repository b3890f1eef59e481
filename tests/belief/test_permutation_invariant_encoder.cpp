// SPDX-License-Identifier: MIT
// belief/permutation_invariant_encoder.hpp: PEARL's context encoder against the hand values of
// docs/baselines.md ("PEARL"), its order invariance, and central differences through the product.
#include <doctest/doctest.h>
#include <simbelief/belief/permutation_invariant_encoder.hpp>
#include <simbelief/core/serialization.hpp>

#include "env/config_error_check.hpp"
#include "support/gradcheck.hpp"

#include <algorithm>
#include <numeric>
#include <sstream>
#include <vector>

namespace sb = simbelief;
using Encoder = sb::PermutationInvariantEncoder<sb::BasicMLP<double>>;

namespace pearl_encoder_test {
Encoder::Config small() {
  Encoder::Config c;
  c.net = {.hidden = {8, 8}, .init = sb::InitScheme::rlkit};
  c.latent_dim = 3;
  return c;
}
Eigen::MatrixXd random_matrix(sb::Index rows, sb::Index cols, sb::Rng& rng) {
  Eigen::MatrixXd m(rows, cols);
  for (sb::Index i = 0; i < m.size(); ++i) m.data()[i] = sb::uniform(rng, -1, 1);
  return m;
}
}  // namespace pearl_encoder_test
using namespace pearl_encoder_test;

TEST_CASE("PEARL encoder: softplus variances (hand values), one factor per transition, no prior factor") {
  CHECK(sb::softplus(0.0) == doctest::Approx(0.693147).epsilon(1e-6));
  CHECK(sb::softplus(-2.0) == doctest::Approx(0.126928).epsilon(1e-6));
  sb::Rng rng(1);
  Encoder enc(4, small(), rng);
  CHECK(enc.config().net.hidden == std::vector<sb::Index>{8, 8});
  CHECK(Encoder::Config{}.net.hidden == std::vector<sb::Index>{200, 200, 200});  // PEARL's default
  CHECK(Encoder::Config{}.latent_dim == 5);
  // One transition: the posterior is that transition's own factor (mu, softplus(raw)).
  const Eigen::MatrixXd c = random_matrix(4, 1, rng);
  enc.infer(c, 1);
  const Eigen::MatrixXd out = enc.net().predict(c);
  for (sb::Index k = 0; k < 3; ++k) {
    CHECK(enc.mean()(k, 0) == doctest::Approx(out(k, 0)).epsilon(1e-12));
    CHECK(enc.variance()(k, 0) == doctest::Approx(sb::softplus(out(3 + k, 0))).epsilon(1e-12));
  }
  enc.prior(2);
  CHECK(enc.mean() == Eigen::MatrixXd::Zero(3, 2));
  CHECK(enc.variance() == Eigen::MatrixXd::Ones(3, 2));
}

TEST_CASE("PEARL encoder: the posterior does not depend on the order of the context") {
  sb::Rng rng(2);
  Encoder enc(5, small(), rng);
  const sb::Index N = 7;
  const Eigen::MatrixXd context = random_matrix(5, 2 * N, rng);
  enc.infer(context, 2);
  const Eigen::MatrixXd mean = enc.mean(), variance = enc.variance();
  std::vector<sb::Index> order(static_cast<std::size_t>(N));
  std::iota(order.begin(), order.end(), 0);
  std::reverse(order.begin(), order.end());
  std::swap(order[1], order[4]);
  Eigen::MatrixXd shuffled = context;
  for (sb::Index n = 0; n < N; ++n) shuffled.col(N + n) = context.col(N + order[std::size_t(n)]);  // task 1 only
  enc.posterior(shuffled, 2);
  CHECK((enc.mean() - mean).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((enc.variance() - variance).cwiseAbs().maxCoeff() < 1e-12);
  CHECK(enc.variance().maxCoeff() < 1.0);  // seven factors: tighter than one
}

TEST_CASE("PEARL encoder: central differences through the product into every parameter (double)") {
  sb::Rng rng(3);
  Encoder enc(4, small(), rng);
  const Eigen::MatrixXd context = random_matrix(4, 3 * 5, rng);
  const Eigen::MatrixXd a = random_matrix(3, 3, rng), b = random_matrix(3, 3, rng);
  auto loss = [&] {
    enc.posterior(context, 3);
    return (a.array() * enc.mean().array()).sum() + (b.array() * enc.variance().array()).sum();
  };
  enc.zero_grad();
  enc.infer(context, 3);
  enc.backward(a, b);
  const Eigen::VectorXd analytic = enc.gradients();
  const auto r = sb::test::check_gradient(loss, enc.parameters(), analytic);
  CHECK(r.relative_error < 1e-6);
  CHECK(analytic.norm() > 0);
}

TEST_CASE("PEARL encoder: invalid settings name the field; parameters round-trip") {
  using sb::test::config_error_message;
  using sb::test::contains;
  CHECK(contains(config_error_message([] {
                   auto c = small();
                   c.latent_dim = 0;
                   sb::Rng rng(1);
                   Encoder e(4, c, rng);
                 }),
                 "latent_dim"));
  CHECK(contains(config_error_message([] {
                   auto c = small();
                   c.min_variance = 0;
                   sb::Rng rng(1);
                   Encoder e(4, c, rng);
                 }),
                 "min_variance"));
  sb::Rng rng(5), other(6);
  Encoder a(4, small(), rng), b(4, small(), other);
  std::stringstream s;
  {
    sb::OutputArchive out(s);
    out("encoder", a);
  }
  sb::InputArchive in(s);
  in("encoder", b);
  CHECK(b.parameters() == a.parameters());
}
