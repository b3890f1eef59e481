// SPDX-License-Identifier: MIT
// nn/dense_block.hpp and nn/causal_attention.hpp: SNAIL's blocks (MetaCURE's encoder): the causal
// convolution and attention hand values of docs/baselines.md ("MetaCURE"), causality, and every
// gradient by central differences in double.
#include <doctest/doctest.h>
#include <simbelief/nn/causal_attention.hpp>
#include <simbelief/nn/dense_block.hpp>

#include "support/gradcheck.hpp"

#include <cmath>

namespace sb = simbelief;

TEST_CASE("DenseBlock: the causal convolution of kernel 2 (hand values), gating, causality") {
  sb::Rng rng(1);
  for (const sb::Index dilation : {1, 2}) {
    sb::BasicDenseBlock<double> block(1, dilation, 1, rng);
    // Weights 2F x 2C = rows (a, g) x columns (x_{t-d}, x_t): W_0 = 1, W_1 = 2 for a; b = 0.
    auto& p = block.convolution().parameters();
    p.setZero();
    Eigen::Map<Eigen::MatrixXd> w(p.data(), 2, 2);
    w(0, 0) = 1, w(0, 1) = 2;
    Eigen::MatrixXd x(1, 3);
    x << 1, 2, 3;
    const Eigen::MatrixXd& out = block.forward(x, 1);
    const Eigen::RowVector3d expected = dilation == 1 ? Eigen::RowVector3d(2, 5, 8) : Eigen::RowVector3d(2, 4, 7);
    CHECK((block.preactivation().row(0) - expected).norm() < 1e-12);
    CHECK(out.row(0) == x.row(0));  // the input passes through
    // g = 0: tanh(a) * sigmoid(0)
    for (int t = 0; t < 3; ++t) CHECK(out(1, t) == doctest::Approx(std::tanh(expected(t)) * 0.5).epsilon(1e-12));
  }
  // Changing x_2 never changes y_0 or y_1; with two sequences the shift stays within each.
  sb::BasicDenseBlock<double> block(2, 2, 3, rng);
  Eigen::MatrixXd x = Eigen::MatrixXd::Random(2, 5 * 2);
  const Eigen::MatrixXd before = block.forward(x, 2);
  x.col(2 * 2 + 1).setConstant(7);  // step 2 of sequence 1
  const Eigen::MatrixXd& after = block.forward(x, 2);
  for (int t = 0; t < 5; ++t) {
    CHECK(after.col(t * 2) == before.col(t * 2));
    CHECK((after.col(t * 2 + 1) == before.col(t * 2 + 1)) == (t != 2 && t != 4));  // dilation 2: steps 2 and 4
  }
}

TEST_CASE("DenseBlock: parameter and input gradients (central differences)") {
  sb::Rng rng(2);
  sb::BasicDenseBlock<double> block(3, 2, 4, rng);
  const sb::Index B = 2, T = 5;
  Eigen::MatrixXd x = Eigen::MatrixXd::Random(3, T * B);
  const Eigen::MatrixXd w = Eigen::MatrixXd::Random(7, T * B);
  auto loss = [&] { return (w.array() * block.forward(x, B).array()).sum(); };
  loss();
  block.zero_grad();
  const Eigen::MatrixXd dx = block.backward(w);
  const Eigen::VectorXd dp = block.gradients();
  CHECK(sb::test::check_gradient(loss, block.parameters(), dp).relative_error < 1e-7);
  const Eigen::VectorXd dx_flat = Eigen::Map<const Eigen::VectorXd>(dx.data(), dx.size());
  CHECK(sb::test::check_gradient(loss, sb::test::flat(x), dx_flat).relative_error < 1e-7);
}

TEST_CASE("CausalAttention: softmax over the past (hand values), the sqrt(D) scale, causality") {
  sb::Rng rng(3);
  sb::BasicCausalAttention<double> att(1, 1, rng);
  for (auto* m : {&att.query(), &att.key(), &att.value()}) m->parameters() << 1, 0;  // identity maps
  Eigen::MatrixXd x(1, 2);
  x << 1, 2;
  const Eigen::MatrixXd& out = att.forward(x, 1);
  CHECK(out(1, 0) == 1.0);  // step 0 reads v_0 exactly
  const double expected = (std::exp(2.0) * 1 + std::exp(4.0) * 2) / (std::exp(2.0) + std::exp(4.0));
  CHECK(out(1, 1) == doctest::Approx(expected).epsilon(1e-12));
  CHECK(expected == doctest::Approx(1.880797).epsilon(1e-6));
  // D = 32: the logits are divided by sqrt(32).
  sb::BasicCausalAttention<double> wide(1, 32, rng);
  for (auto* m : {&wide.query(), &wide.key(), &wide.value()}) {
    m->parameters().setZero();
    m->parameters().head(32).setOnes();  // every row of the 32 x 1 weight reads x
  }
  const Eigen::MatrixXd& w_out = wide.forward(x, 1);
  // q_1 . k_j = 32 x_1 x_j: logits 32 * 2 * (1, 2) / sqrt(32)
  const double l0 = 32.0 * 2 / std::sqrt(32.0), l1 = 32.0 * 4 / std::sqrt(32.0);
  const double scaled = (std::exp(l0) * 1 + std::exp(l1) * 2) / (std::exp(l0) + std::exp(l1));
  CHECK(w_out(1 + 5, 1) == doctest::Approx(scaled).epsilon(1e-12));
  // A later input never changes an earlier readout, nor another sequence's.
  sb::BasicCausalAttention<double> a2(3, 4, rng);
  Eigen::MatrixXd xs = Eigen::MatrixXd::Random(3, 4 * 2);
  const Eigen::MatrixXd before = a2.forward(xs, 2);
  xs.col(2 * 2).setConstant(5);  // step 2 of sequence 0
  const Eigen::MatrixXd& after = a2.forward(xs, 2);
  for (int t = 0; t < 4; ++t) {
    CHECK((after.col(t * 2) == before.col(t * 2)) == (t < 2));
    CHECK(after.col(t * 2 + 1) == before.col(t * 2 + 1));
  }
  CHECK((a2.weights().leftCols(4).rowwise().sum().array() - 1).abs().maxCoeff() < 1e-12);
}

TEST_CASE("CausalAttention: parameter and input gradients (central differences)") {
  sb::Rng rng(4);
  sb::BasicCausalAttention<double> att(3, 4, rng);
  const sb::Index B = 2, T = 5;
  Eigen::MatrixXd x = Eigen::MatrixXd::Random(3, T * B);
  const Eigen::MatrixXd w = Eigen::MatrixXd::Random(7, T * B);
  auto loss = [&] { return (w.array() * att.forward(x, B).array()).sum(); };
  loss();
  for (auto* m : {&att.query(), &att.key(), &att.value()}) m->zero_grad();
  const Eigen::MatrixXd dx = att.backward(w);
  for (auto* m : {&att.query(), &att.key(), &att.value()}) {
    const Eigen::VectorXd dp = m->gradients();
    CHECK(sb::test::check_gradient(loss, m->parameters(), dp).relative_error < 1e-7);
  }
  const Eigen::VectorXd dx_flat = Eigen::Map<const Eigen::VectorXd>(dx.data(), dx.size());
  CHECK(sb::test::check_gradient(loss, sb::test::flat(x), dx_flat).relative_error < 1e-7);
}
