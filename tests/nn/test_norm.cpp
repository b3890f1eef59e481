// SPDX-License-Identifier: MIT
// BasicLayerNorm and BasicBatchNorm1d: gradient checks, normalisation statistics, affine map,
// predict vs forward, allocation-free hot paths, deep copies, config errors.
#include <doctest/doctest.h>
#include <simbelief/core/random.hpp>
#include <simbelief/nn/batch_norm.hpp>
#include <simbelief/nn/layer_norm.hpp>

#include <cmath>
#include <limits>
#include <string>
#include <type_traits>

#include "support/allocation_counter.hpp"
#include "support/gradcheck.hpp"

namespace {
using simbelief::Index;
using simbelief::Matrix;
using simbelief::Rng;

template <class S>
Matrix<S> random_matrix(Index rows, Index cols, Rng& rng, double lo = -1.0, double hi = 1.0) {
  Matrix<S> m(rows, cols);
  simbelief::fill_uniform(m, rng, lo, hi);
  return m;
}

// Inputs with a per-feature offset and scale, so that normalisation has work to do.
template <class S>
Matrix<S> skewed_input(Index rows, Index cols, Rng& rng) {
  Matrix<S> x = random_matrix<S>(rows, cols, rng, -2.0, 2.0);
  for (Index i = 0; i < rows; ++i) x.row(i) = x.row(i) * S(1 + i) + Matrix<S>::Constant(1, cols, S(3 - i));
  return x;
}

template <class Norm>
void check_norm_gradients(Index n, Index batch, unsigned seed) {
  Rng rng(seed);
  Norm norm(n, n, {}, rng);
  simbelief::fill_uniform(norm.parameters(), rng, -1.5, 1.5);  // gamma, beta away from 1, 0
  Eigen::MatrixXd x = skewed_input<double>(n, batch, rng);
  const Eigen::MatrixXd weights = random_matrix<double>(n, batch, rng);
  auto loss = [&] { return (norm.forward(x).array() * weights.array()).sum(); };

  norm.zero_grad();
  norm.forward(x);
  const Eigen::MatrixXd dx = norm.backward(weights);
  const Eigen::VectorXd grads = norm.gradients();
  const Eigen::VectorXd dx_flat = Eigen::Map<const Eigen::VectorXd>(dx.data(), dx.size());
  CHECK(simbelief::test::check_gradient(loss, simbelief::test::flat(x), dx_flat).relative_error < 1e-6);
  CHECK(simbelief::test::check_gradient(loss, norm.parameters().head(n), grads.head(n)).relative_error < 1e-6);
  CHECK(simbelief::test::check_gradient(loss, norm.parameters().tail(n), grads.tail(n)).relative_error < 1e-6);

  // backward_input gives the same dL/dx and leaves the gradients alone; backward accumulates.
  norm.forward(x);
  CHECK((norm.backward_input(weights) - dx).cwiseAbs().maxCoeff() == 0.0);
  CHECK(norm.gradients() == grads);
  norm.backward(weights);
  CHECK((norm.gradients() - 2 * grads).cwiseAbs().maxCoeff() < 1e-12);
  norm.zero_grad();
  CHECK(norm.gradients().cwiseAbs().maxCoeff() == 0.0);
}

template <class Norm>
void check_no_allocation(Index n, Index batch) {
  using S = typename Norm::Scalar;
  Rng rng(21);
  Norm norm(n, n, {}, rng);
  const Matrix<S> x = skewed_input<S>(n, batch, rng);
  const Matrix<S> other = skewed_input<S>(n, batch, rng);
  const Matrix<S> dy = random_matrix<S>(n, batch, rng);
  norm.forward(x);
  norm.backward(dy);
  norm.backward_input(dy);
  norm.predict(other);
  simbelief::test::AllocationScope scope;
  norm.forward(x);
  norm.predict(other);
  norm.backward(dy);
  norm.backward_input(dy);
  norm.zero_grad();
  CHECK(scope.count() == 0);
}

template <class Norm>
void check_predict_leaves_cache(Index n, Index batch) {
  using S = typename Norm::Scalar;
  Rng rng(22);
  Norm norm(n, n, {}, rng);
  simbelief::fill_uniform(norm.parameters(), rng, -1.0, 1.0);
  const Matrix<S> x = skewed_input<S>(n, batch, rng);
  const Matrix<S> other = skewed_input<S>(n, batch, rng);
  const Matrix<S> dy = random_matrix<S>(n, batch, rng);
  const Matrix<S> y = norm.forward(x);
  const Matrix<S> dx = norm.backward_input(dy);
  CHECK((norm.predict(x).array() == y.array()).all());
  norm.predict(other);
  CHECK((norm.backward_input(dy).array() == dx.array()).all());
  CHECK((norm.forward(x).array() == y.array()).all());
}

template <class Norm>
void check_deep_copy(Index n, Index batch) {
  using S = typename Norm::Scalar;
  Rng rng(23);
  Norm original(n, n, {}, rng);
  const Matrix<S> x = skewed_input<S>(n, batch, rng);
  const Matrix<S> y = original.forward(x);
  Norm copy = original;
  CHECK(copy.parameters().data() != original.parameters().data());
  copy.parameters().array() += S(0.5);
  copy.forward(x);
  copy.backward(Matrix<S>::Ones(n, batch));
  CHECK(original.gradients().cwiseAbs().maxCoeff() == S(0));
  CHECK((original.forward(x).array() == y.array()).all());
}

template <class Norm>
std::string config_error(Index in, Index out, typename Norm::Config config) {
  Rng rng(24);
  try {
    Norm norm(in, out, config, rng);
  } catch (const simbelief::ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST_CASE("LayerNorm gradients (double, central differences)") {
  check_norm_gradients<simbelief::LayerNormd>(5, 4, 1);
}

TEST_CASE("BatchNorm1d gradients through the batch statistics (double, central differences)") {
  check_norm_gradients<simbelief::BatchNorm1dd>(4, 6, 2);
}

TEST_CASE_TEMPLATE("LayerNorm normalises every column: mean 0, variance ~1; then applies gamma, beta", S, float,
                   double) {
  Rng rng(3);
  const Index n = 16, B = 5;
  simbelief::BasicLayerNorm<S> norm(n, n, {}, rng);
  const Matrix<S> x = skewed_input<S>(n, B, rng);
  const Matrix<S> y = norm.forward(x);
  const double tol = std::is_same_v<S, float> ? 1e-5 : 1e-12;
  for (Index j = 0; j < B; ++j) {
    const double mean = double(y.col(j).mean());
    const double var = double((y.col(j).array() - y.col(j).mean()).square().mean());
    CHECK(std::abs(mean) < tol);
    CHECK(std::abs(var - 1.0) < 1e-4);  // var / (var + eps), with var >> eps here
  }
  norm.parameters().head(n).setConstant(S(2));
  norm.parameters().tail(n).setConstant(S(-1));
  CHECK((norm.forward(x) - (S(2) * y.array() - S(1)).matrix()).cwiseAbs().maxCoeff() < 10 * tol);
}

TEST_CASE("LayerNorm matches the closed form on a hand example") {
  Rng rng(4);
  simbelief::LayerNormd norm(2, 2, {.eps = 1e-5}, rng);
  Eigen::MatrixXd x(2, 1);
  x << 1.0, 3.0;  // mean 2, biased variance 1
  const double expected = 1.0 / std::sqrt(1.0 + 1e-5);
  CHECK(std::abs(norm.forward(x)(0, 0) + expected) < 1e-15);
  CHECK(std::abs(norm.forward(x)(1, 0) - expected) < 1e-15);
}

TEST_CASE_TEMPLATE("BatchNorm1d normalises every feature over the batch: mean 0, variance ~1", S, float, double) {
  Rng rng(5);
  const Index n = 6, B = 32;
  simbelief::BasicBatchNorm1d<S> norm(n, n, {}, rng);
  const Matrix<S> x = skewed_input<S>(n, B, rng);
  const Matrix<S> y = norm.forward(x);
  const double tol = std::is_same_v<S, float> ? 1e-5 : 1e-12;
  for (Index i = 0; i < n; ++i) {
    const double mean = double(y.row(i).mean());
    const double var = double((y.row(i).array() - y.row(i).mean()).square().mean());
    CHECK(std::abs(mean) < tol);
    CHECK(std::abs(var - 1.0) < 1e-4);
  }
}

TEST_CASE("BatchNorm1d with a batch of one outputs beta and passes no gradient") {
  Rng rng(6);
  simbelief::BatchNorm1dd norm(3, 3, {}, rng);
  norm.parameters() << 2, 2, 2, 0.5, -0.5, 1.5;
  const Eigen::MatrixXd x = random_matrix<double>(3, 1, rng);
  CHECK((norm.forward(x) - norm.parameters().tail(3)).cwiseAbs().maxCoeff() == 0.0);
  CHECK(norm.backward(Eigen::MatrixXd::Ones(3, 1)).cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE_TEMPLATE("LayerNorm and BatchNorm1d allocate nothing after warm-up", S, float, double) {
  check_no_allocation<simbelief::BasicLayerNorm<S>>(64, 256);
  check_no_allocation<simbelief::BasicBatchNorm1d<S>>(64, 256);
}

TEST_CASE("predict equals forward and leaves the training cache alone") {
  check_predict_leaves_cache<simbelief::LayerNormd>(7, 5);
  check_predict_leaves_cache<simbelief::BatchNorm1dd>(7, 5);
}

TEST_CASE("LayerNorm and BatchNorm1d copies are deep") {
  check_deep_copy<simbelief::LayerNorm>(5, 4);
  check_deep_copy<simbelief::BatchNorm1d>(5, 4);
}

TEST_CASE("LayerNorm and BatchNorm1d reject invalid dimensions and configs") {
  const std::string ln = config_error<simbelief::LayerNorm>(3, 4, {});
  CHECK(ln.find("BasicLayerNorm") != std::string::npos);
  CHECK(ln.find("out must equal in = 3, got 4") != std::string::npos);
  const std::string bn = config_error<simbelief::BatchNorm1d>(5, 2, {});
  CHECK(bn.find("BasicBatchNorm1d") != std::string::npos);
  CHECK(bn.find("out must equal in = 5, got 2") != std::string::npos);
  CHECK(config_error<simbelief::LayerNorm>(0, 0, {}).find("BasicLayerNorm: in must be positive") != std::string::npos);
  CHECK(config_error<simbelief::BatchNorm1d>(0, 0, {}).find("BasicBatchNorm1d: in must be positive") !=
        std::string::npos);
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  for (const float eps : {0.0f, -1e-5f, nan, inf}) {
    CAPTURE(eps);
    CHECK(config_error<simbelief::LayerNorm>(3, 3, {.eps = eps}).find("BasicLayerNorm::Config: eps") !=
          std::string::npos);
    CHECK(config_error<simbelief::BatchNorm1d>(3, 3, {.eps = eps}).find("BasicBatchNorm1d::Config: eps") !=
          std::string::npos);
  }
}
