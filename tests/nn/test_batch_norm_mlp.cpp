// SPDX-License-Identifier: MIT
// nn/batch_norm_mlp.hpp: gradient checks, equivalence with Linear -> BatchNorm1d -> activation
// composed by hand, batch-statistics predict, batch of one, allocation-free hot paths, config
// errors, serialization.
#include <doctest/doctest.h>
#include <simbelief/core/serialization.hpp>
#include <simbelief/nn/batch_norm.hpp>
#include <simbelief/nn/batch_norm_mlp.hpp>
#include <simbelief/nn/linear.hpp>

#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "env/config_error_check.hpp"
#include "support/allocation_counter.hpp"
#include "support/gradcheck.hpp"

namespace sb = simbelief;
using sb::test::check_gradient;

namespace bn_mlp_test {
// Inputs with per-feature offsets and scales, so the normalisation has work to do.
inline Eigen::MatrixXd skewed(sb::Index rows, sb::Index cols, sb::Rng& rng) {
  Eigen::MatrixXd x(rows, cols);
  sb::fill_uniform(x, rng, -2.0, 2.0);
  for (sb::Index i = 0; i < rows; ++i) x.row(i).array() = x.row(i).array() * double(1 + i) + double(3 - i);
  return x;
}

inline Eigen::Map<const Eigen::VectorXd> flat_const(const Eigen::MatrixXd& m) {
  return Eigen::Map<const Eigen::VectorXd>(m.data(), m.size());
}
}  // namespace bn_mlp_test

TEST_CASE("BatchNormMLP: gradients of inputs and parameters (double)") {
  for (sb::Activation hidden : {sb::Activation::elu, sb::Activation::tanh, sb::Activation::relu}) {
    CAPTURE(sb::activation_name(hidden));
    sb::Rng rng(31);
    sb::BatchNormMLPd net(6, 3, {.hidden = {8, 5}, .hidden_activation = hidden}, rng);
    // gamma and beta away from (1, 0) so their gradients are exercised fully
    for (sb::Index l = 0; l < 2; ++l) {
      Eigen::Map<Eigen::VectorXd> gamma = net.gamma_view(l), beta = net.beta_view(l);
      sb::fill_uniform(gamma, rng, 0.5, 1.5);
      sb::fill_uniform(beta, rng, -0.5, 0.5);
    }
    Eigen::MatrixXd x = bn_mlp_test::skewed(6, 9, rng);
    Eigen::MatrixXd c(3, 9);
    sb::fill_standard_normal(c, rng);
    auto loss = [&] { return (net.predict(x).array() * c.array()).sum(); };
    net.zero_grad();
    net.forward(x);
    const Eigen::MatrixXd dx = net.backward(c);
    const Eigen::VectorXd dtheta = net.gradients();
    CHECK(check_gradient(loss, sb::test::flat(x), bn_mlp_test::flat_const(dx)).relative_error < 1e-6);
    CHECK(check_gradient(loss, net.parameters(), dtheta).relative_error < 1e-6);
  }
}

TEST_CASE("BatchNormMLP: no hidden layers is a plain Linear with the output activation") {
  sb::Rng rng(3);
  sb::BatchNormMLPd net(4, 2, {.hidden = {}}, rng);
  CHECK(net.parameters().size() == 4 * 2 + 2);
  Eigen::MatrixXd x = bn_mlp_test::skewed(4, 5, rng);
  const Eigen::MatrixXd expected = ((net.weight_view(0) * x).colwise() + net.bias_view(0)).array().tanh().matrix();
  CHECK((net.forward(x) - expected).cwiseAbs().maxCoeff() < 1e-14);
}

TEST_CASE("BatchNormMLP: equals Linear -> BatchNorm1d -> ELU -> Linear -> tanh composed by hand") {
  sb::Rng rng(7);
  sb::BatchNormMLPd net(5, 2, {.hidden = {6}}, rng);
  Eigen::Map<Eigen::VectorXd> gamma = net.gamma_view(0), beta = net.beta_view(0);
  sb::fill_uniform(gamma, rng, 0.5, 1.5);
  sb::fill_uniform(beta, rng, -0.5, 0.5);
  sb::Lineard l0(5, 6, {}, rng), l1(6, 2, {.activation = sb::Activation::tanh}, rng);
  sb::BatchNorm1dd bn(6, 6, {}, rng);
  const sb::Index w0 = 5 * 6 + 6, w1 = 6 * 2 + 2;
  REQUIRE(net.parameters().size() == w0 + 12 + w1);
  l0.parameters() = net.parameters().head(w0);
  bn.parameters() = net.parameters().segment(w0, 12);
  l1.parameters() = net.parameters().tail(w1);

  const Eigen::MatrixXd x = bn_mlp_test::skewed(5, 7, rng);
  Eigen::MatrixXd dy(2, 7);
  sb::fill_standard_normal(dy, rng);
  Eigen::ArrayXXd ha = bn.forward(l0.forward(x)).array();
  sb::apply_activation(sb::Activation::elu, ha);
  const Eigen::MatrixXd h = ha.matrix();
  const Eigen::MatrixXd y_ref = l1.forward(h);
  CHECK((net.forward(x) - y_ref).cwiseAbs().maxCoeff() < 1e-13);
  CHECK((net.predict(x) - y_ref).cwiseAbs().maxCoeff() < 1e-13);  // batch statistics in predict too

  Eigen::MatrixXd dh = l1.backward(dy);
  Eigen::ArrayXXd dha = dh.array();
  sb::multiply_activation_derivative(sb::Activation::elu, dha, h.array());
  dh = dha.matrix();
  const Eigen::MatrixXd dx_ref = l0.backward(bn.backward(dh));
  net.zero_grad();
  CHECK((net.backward(dy) - dx_ref).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((net.gradients().head(w0) - l0.gradients()).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((net.gradients().segment(w0, 12) - bn.gradients()).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((net.gradients().tail(w1) - l1.gradients()).cwiseAbs().maxCoeff() < 1e-12);
  // the Linear bias in front of a BN has no effect: its gradient vanishes
  CHECK(net.gradients().segment(30, 6).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE_TEMPLATE("BatchNormMLP: predict equals forward; backward_input and backward_parameters split backward", S,
                   float, double) {
  sb::Rng rng(5);
  sb::BasicBatchNormMLP<S> net(4, 2, {}, rng);
  sb::Matrix<S> x(4, 10), dy(2, 10);
  sb::fill_standard_normal(x, rng);
  sb::fill_standard_normal(dy, rng);
  const sb::Matrix<S> y = net.forward(x);
  CHECK(net.predict(x) == y);
  net.zero_grad();
  const sb::Matrix<S> dx = net.backward(dy);
  const sb::Vector<S> g = net.gradients();
  net.zero_grad();
  sb::Matrix<S> other(4, 3);
  sb::fill_standard_normal(other, rng);
  net.predict(other);  // does not disturb the training cache
  CHECK(net.backward_input(dy) == dx);
  CHECK(net.gradients().isZero());
  net.backward_parameters(dy);
  CHECK(net.gradients() == g);
  net.backward(dy);  // accumulates
  CHECK(net.gradients().isApprox(S(2) * g));
}

TEST_CASE("BatchNormMLP: torch-default init, gamma 1, beta 0, per-feature invariance to the input's affine map") {
  sb::Rng rng(11);
  sb::BatchNormMLPd net(40, 3, {.hidden = {64, 64}}, rng);
  const double bound = 1.0 / std::sqrt(40.0);
  CHECK(net.weight_view(0).cwiseAbs().maxCoeff() <= bound);
  CHECK(net.weight_view(0).cwiseAbs().maxCoeff() > 0.9 * bound);
  CHECK(net.bias_view(0).cwiseAbs().maxCoeff() <= bound);
  CHECK(net.weight_view(2).cwiseAbs().maxCoeff() <= 1.0 / 8.0);
  CHECK((net.gamma_view(1).array() == 1.0).all());
  CHECK((net.beta_view(1).array() == 0.0).all());
  // Shifting the first layer's bias changes nothing after a batch normalisation.
  const Eigen::MatrixXd x = bn_mlp_test::skewed(40, 16, rng);
  const Eigen::MatrixXd y = net.predict(x);
  net.bias_view(0).array() += 3.0;
  CHECK((net.predict(x) - y).cwiseAbs().maxCoeff() < 1e-10);
}

TEST_CASE("BatchNormMLP: a batch of one normalises to beta and has zero input gradient") {
  sb::Rng rng(13);
  sb::BatchNormMLPd net(3, 2, {.hidden = {4}}, rng);
  Eigen::Map<Eigen::VectorXd> beta = net.beta_view(0);
  sb::fill_uniform(beta, rng, -1.0, 1.0);
  Eigen::MatrixXd x(3, 1);
  x << 0.3, -2.0, 5.0;
  Eigen::ArrayXXd ha = net.beta_view(0);
  sb::apply_activation(sb::Activation::elu, ha);
  const Eigen::MatrixXd h = ha.matrix();
  const Eigen::MatrixXd expected = ((net.weight_view(1) * h + net.bias_view(1)).array().tanh()).matrix();
  CHECK((net.forward(x) - expected).cwiseAbs().maxCoeff() < 1e-14);
  const Eigen::MatrixXd dy = Eigen::MatrixXd::Ones(2, 1);
  CHECK(net.backward(dy).cwiseAbs().maxCoeff() == 0.0);
  CHECK(std::isfinite(net.gradients().sum()));
}

TEST_CASE("BatchNormMLP: no allocation after warm-up at 4096 rows (float)") {
  sb::Rng rng(2);
  sb::BatchNormMLP net(120, 2, {}, rng);
  sb::Matrix<float> x = sb::Matrix<float>::Random(120, 4096), dy = sb::Matrix<float>::Random(2, 4096);
  net.forward(x);
  net.backward(dy);
  net.backward_input(dy);
  net.predict(x);
  sb::test::AllocationScope scope;
  for (int i = 0; i < 2; ++i) {
    net.forward(x);
    net.backward(dy);
    net.backward_input(dy);
    net.backward_parameters(dy);
    net.predict(x);
    net.zero_grad();
  }
  CHECK(scope.count() == 0);
}

TEST_CASE("BatchNormMLP: invalid configs throw ConfigError naming class, field and value") {
  sb::Rng rng(1);
  using sb::test::config_error_message;
  using sb::test::contains;
  const std::string hidden = config_error_message([&] { sb::BatchNormMLP(3, 2, {.hidden = {4, 0}}, rng); });
  CHECK(contains(hidden, "BasicBatchNormMLP::Config: hidden"));
  CHECK(contains(hidden, "got 0"));
  const std::string eps = config_error_message([&] { sb::BatchNormMLP(3, 2, {.eps = -1.0}, rng); });
  CHECK(contains(eps, "BasicBatchNormMLP::Config: eps"));
  CHECK(contains(eps, "got -1"));
  CHECK(contains(config_error_message([&] { sb::BatchNormMLP(3, 2, {.eps = std::nan("")}, rng); }), "eps"));
  const std::string in = config_error_message([&] { sb::BatchNormMLP(0, 2, {}, rng); });
  CHECK(contains(in, "BasicBatchNormMLP: in"));
  CHECK(contains(config_error_message([&] { sb::BatchNormMLP(3, -1, {}, rng); }), "got -1"));
}

TEST_CASE("BatchNormMLP: copies are deep; serialize round trip") {
  sb::Rng rng(9);
  sb::BatchNormMLPd a(5, 2, {.hidden = {7, 3}}, rng);
  sb::BatchNormMLPd copy = a;
  copy.parameters().setConstant(0.5);
  CHECK(a.parameters() != copy.parameters());
  std::stringstream ss;
  sb::OutputArchive out(ss);
  out("net", a);
  sb::BatchNormMLPd b(5, 2, {.hidden = {7, 3}}, rng);
  CHECK(b.parameters() != a.parameters());
  sb::InputArchive in(ss);
  in("net", b);
  CHECK(b.parameters() == a.parameters());
  const Eigen::MatrixXd x = bn_mlp_test::skewed(5, 6, rng);
  CHECK(b.predict(x) == a.predict(x));
  std::stringstream ss2;
  sb::OutputArchive out2(ss2);
  out2("net", a);
  sb::BatchNormMLPd wrong(5, 2, {.hidden = {8}}, rng);
  sb::InputArchive in2(ss2);
  CHECK_THROWS_AS(in2("net", wrong), sb::SerializationError);
}
