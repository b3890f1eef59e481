// SPDX-License-Identifier: MIT
// BasicGRU: hand values, a naive reference, BPTT gradient checks, step/sequence agreement, init,
// allocation-free hot paths, deep copies, config errors, serialization.
#include <doctest/doctest.h>
#include <simbelief/core/serialization.hpp>
#include <simbelief/nn/gru.hpp>

#include <cmath>
#include <sstream>
#include <string>

#include "support/allocation_counter.hpp"
#include "support/gradcheck.hpp"

namespace {
using simbelief::GRU;
using simbelief::GRUd;
using simbelief::Index;
using simbelief::Matrix;
using simbelief::Rng;
using simbelief::Vector;

template <class S>
Matrix<S> random_matrix(Index rows, Index cols, Rng& rng, double lo = -1.0, double hi = 1.0) {
  Matrix<S> m(rows, cols);
  simbelief::fill_uniform(m, rng, lo, hi);
  return m;
}

double sigmoid(double a) { return 1.0 / (1.0 + std::exp(-a)); }

// Straight transcription of the PyTorch GRU cell on the documented flat layout, element by element.
Eigen::VectorXd naive_cell(const Eigen::VectorXd& p, Index in, Index H, const Eigen::VectorXd& x,
                           const Eigen::VectorXd& h) {
  const Index whh = 3 * H * in, bih = 3 * H * (in + H), bhh = bih + 3 * H;
  auto input = [&](Index row) {
    double s = p[bih + row];
    for (Index k = 0; k < in; ++k) s += p[k * 3 * H + row] * x[k];
    return s;
  };
  auto hidden = [&](Index row) {
    double s = p[bhh + row];
    for (Index k = 0; k < H; ++k) s += p[whh + k * 3 * H + row] * h[k];
    return s;
  };
  Eigen::VectorXd out(H);
  for (Index j = 0; j < H; ++j) {
    const double r = sigmoid(input(j) + hidden(j));
    const double z = sigmoid(input(H + j) + hidden(H + j));
    const double n = std::tanh(input(2 * H + j) + r * hidden(2 * H + j));
    out[j] = (1 - z) * n + z * h[j];
  }
  return out;
}

Eigen::MatrixXd naive_sequence(const Eigen::VectorXd& p, Index in, Index H, const Eigen::MatrixXd& x, Index B,
                               const Eigen::MatrixXd& reset) {
  const Index T = x.cols() / B;
  Eigen::MatrixXd states = Eigen::MatrixXd::Zero(H, (T + 1) * B);
  for (Index t = 0; t < T; ++t)
    for (Index b = 0; b < B; ++b)
      states.col((t + 1) * B + b) = naive_cell(p, in, H, x.col(t * B + b), states.col(t * B + b) * reset(t, b));
  return states;
}

bool bitwise_equal(const Eigen::Ref<const Eigen::MatrixXf>& a, const Eigen::Ref<const Eigen::MatrixXf>& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() && (a.array() == b.array()).all();
}
bool bitwise_equal(const Eigen::Ref<const Eigen::MatrixXd>& a, const Eigen::Ref<const Eigen::MatrixXd>& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() && (a.array() == b.array()).all();
}
}  // namespace

TEST_CASE_TEMPLATE("GRU cell hand values (docs/algorithm.md §9 item 9)", S, float, double) {
  Rng rng(1);
  simbelief::BasicGRU<S> gru(1, 1, {}, rng);
  REQUIRE(gru.parameters().size() == 12);
  gru.parameters() << 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0;  // W_ih, W_hh all 1; biases 0
  const Matrix<S> x = Matrix<S>::Ones(1, 1);

  Matrix<S> state = gru.initial_state(1);
  CHECK(std::abs(double(gru.step(x, state)(0, 0)) - 0.204824) < 1e-6);  // (1 - sigma(1)) tanh(1)
  state.setOnes();
  CHECK(std::abs(double(gru.step(x, state)(0, 0)) - 0.994584) < 1e-6);  // r = z = sigma(2), n = tanh(1 + r)

  const Matrix<S>& states = gru.forward_sequence(x, 1);
  REQUIRE(states.cols() == 2);
  CHECK(states(0, 0) == S(0));
  CHECK(std::abs(double(states(0, 1)) - 0.204824) < 1e-6);
}

TEST_CASE("GRU matches a naive PyTorch-convention reference (random weights and biases, resets)") {
  Rng rng(2);
  const Index in = 3, H = 5, T = 6, B = 2;
  GRUd gru(in, H, {}, rng);
  simbelief::fill_uniform(gru.parameters(), rng, -0.8, 0.8);
  const Eigen::MatrixXd x = random_matrix<double>(in, T * B, rng);
  Eigen::MatrixXd reset = Eigen::MatrixXd::Ones(T, B);
  reset(3, 0) = 0;
  const Eigen::MatrixXd expected = naive_sequence(gru.parameters(), in, H, x, B, reset);
  CHECK((gru.forward_sequence(x, B, reset) - expected).cwiseAbs().maxCoeff() < 1e-12);

  GRU gru_float(in, H, {}, rng);
  gru_float.parameters() = gru.parameters().cast<float>();
  const Eigen::MatrixXf states = gru_float.forward_sequence(x.cast<float>(), B, reset.cast<float>());
  CHECK((states.cast<double>() - expected).cwiseAbs().maxCoeff() < 1e-5);
}

TEST_CASE("GRU gradients: BPTT over T=5, B=3 with reset(2, 1) = 0 (double, central differences)") {
  Rng rng(3);
  const Index in = 3, H = 4, T = 5, B = 3;
  GRUd gru(in, H, {}, rng);
  simbelief::fill_uniform(gru.parameters(), rng, -0.7, 0.7);  // nonzero biases: every term is exercised
  Eigen::MatrixXd x = random_matrix<double>(in, T * B, rng);
  Eigen::MatrixXd reset = Eigen::MatrixXd::Ones(T, B);
  reset(2, 1) = 0;
  const Eigen::MatrixXd weights = random_matrix<double>(H, (T + 1) * B, rng);  // includes the h_0 columns
  auto loss = [&] { return (gru.forward_sequence(x, B, reset).array() * weights.array()).sum(); };

  gru.zero_grad();
  gru.forward_sequence(x, B, reset);
  const Eigen::MatrixXd dx = gru.backward_sequence(weights);
  const Eigen::VectorXd grads = gru.gradients();

  const Eigen::VectorXd dx_flat = Eigen::Map<const Eigen::VectorXd>(dx.data(), dx.size());
  CHECK(simbelief::test::check_gradient(loss, simbelief::test::flat(x), dx_flat).relative_error < 1e-6);

  const Index w_hh = 3 * H * in, b_ih = 3 * H * (in + H), b_hh = b_ih + 3 * H;
  struct Block {
    const char* name;
    Index offset, size;
  };
  for (const Block& block : {Block{"W_ih", 0, w_hh}, Block{"W_hh", w_hh, b_ih - w_hh}, Block{"b_ih", b_ih, 3 * H},
                             Block{"b_hh", b_hh, 3 * H}}) {
    CAPTURE(block.name);
    const simbelief::test::GradCheckResult r = simbelief::test::check_gradient(
        loss, gru.parameters().segment(block.offset, block.size), grads.segment(block.offset, block.size));
    CHECK(r.relative_error < 1e-6);
  }

  // backward accumulates; zero_grad clears.
  gru.forward_sequence(x, B, reset);
  gru.backward_sequence(weights);
  CHECK((gru.gradients() - 2 * grads).cwiseAbs().maxCoeff() < 1e-12);
  gru.zero_grad();
  CHECK(gru.gradients().cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("GRU h_0 and the reset mask: h_0 = 0, no gradient through h_0, none across a reset") {
  Rng rng(4);
  const Index in = 3, H = 4, T = 5, B = 3;
  GRUd gru(in, H, {}, rng);
  simbelief::fill_uniform(gru.parameters(), rng, -0.7, 0.7);
  const Eigen::MatrixXd x = random_matrix<double>(in, T * B, rng);
  Eigen::MatrixXd reset = Eigen::MatrixXd::Ones(T, B);
  reset(2, 1) = 0;
  const Eigen::MatrixXd states = gru.forward_sequence(x, B, reset);
  CHECK(states.leftCols(B).cwiseAbs().maxCoeff() == 0.0);

  SUBCASE("dL/dh_0 reaches nothing") {
    Eigen::MatrixXd d_states = Eigen::MatrixXd::Zero(H, (T + 1) * B);
    d_states.leftCols(B) = random_matrix<double>(H, B, rng);
    gru.zero_grad();
    CHECK(gru.backward_sequence(d_states).cwiseAbs().maxCoeff() == 0.0);
    CHECK(gru.gradients().cwiseAbs().maxCoeff() == 0.0);
  }
  SUBCASE("states after the reset do not depend on inputs before it") {
    Eigen::MatrixXd d_states = Eigen::MatrixXd::Zero(H, (T + 1) * B);
    d_states.rightCols(3 * B) = random_matrix<double>(H, 3 * B, rng);  // h_3, h_4, h_5
    const Eigen::MatrixXd dx = gru.backward_sequence(d_states);
    for (Index t = 0; t < 2; ++t) {
      CHECK(dx.col(t * B + 1).cwiseAbs().maxCoeff() == 0.0);  // sequence 1 was reset before step 2
      CHECK(dx.col(t * B + 0).cwiseAbs().maxCoeff() > 0.0);   // sequence 0 was not
    }
  }
  SUBCASE("a reset restarts the sequence from h = 0") {
    Eigen::MatrixXd state = gru.initial_state(1);
    gru.step(x.col(2 * B + 1), state);
    CHECK((state - states.col(3 * B + 1)).cwiseAbs().maxCoeff() < 1e-14);
  }
}

TEST_CASE_TEMPLATE("GRU step-by-step acting reproduces forward_sequence bit for bit", S, float, double) {
  struct Shape {
    Index in, hidden, batch, steps;
  };
  Rng rng(5);
  for (const Shape& shape : {Shape{3, 5, 1, 4}, Shape{3, 5, 3, 6}, Shape{7, 33, 2, 5}, Shape{40, 128, 4, 3},
                             Shape{64, 128, 1, 3}}) {
    CAPTURE(shape.hidden);
    CAPTURE(shape.batch);
    const Index B = shape.batch, T = shape.steps;
    simbelief::BasicGRU<S> gru(shape.in, shape.hidden, {.init = simbelief::GRUInit::torch_default}, rng);
    const Matrix<S> x = random_matrix<S>(shape.in, T * B, rng, -2.0, 2.0);
    Matrix<S> reset = Matrix<S>::Ones(T, B);
    reset(T / 2, B - 1) = 0;
    const Matrix<S> states = gru.forward_sequence(x, B, reset);
    Matrix<S> state = gru.initial_state(B);
    for (Index t = 0; t < T; ++t) {
      for (Index b = 0; b < B; ++b) state.col(b) *= reset(t, b);
      const Matrix<S>& returned = gru.step(x.middleCols(t * B, B), state);
      CHECK(&returned == &state);
      CHECK(bitwise_equal(state, states.middleCols((t + 1) * B, B)));
    }
  }
}

TEST_CASE_TEMPLATE("GRU orthogonal init: orthonormal stacked weights, zero biases", S, float, double) {
  const double tol = std::is_same_v<S, float> ? 1e-5 : 1e-12;
  Rng rng(6);
  for (const Index in : {Index(5), Index(20)}) {  // 3H = 12 >= 5 (orthonormal columns), < 20 (rows)
    CAPTURE(in);
    const Index H = 4;
    simbelief::BasicGRU<S> gru(in, H, {}, rng);
    const Vector<S>& p = gru.parameters();
    const Matrix<S> w_ih = Eigen::Map<const Matrix<S>>(p.data(), 3 * H, in);
    const Matrix<S> w_hh = Eigen::Map<const Matrix<S>>(p.data() + 3 * H * in, 3 * H, H);
    const Matrix<S> gram_ih = 3 * H >= in ? Matrix<S>(w_ih.transpose() * w_ih) : Matrix<S>(w_ih * w_ih.transpose());
    CHECK((gram_ih - Matrix<S>::Identity(gram_ih.rows(), gram_ih.cols())).cwiseAbs().maxCoeff() < tol);
    CHECK((w_hh.transpose() * w_hh - Matrix<S>::Identity(H, H)).cwiseAbs().maxCoeff() < tol);
    CHECK(p.tail(6 * H).cwiseAbs().maxCoeff() == S(0));
  }
}

TEST_CASE("GRU torch-default init: every parameter in U(+-1/sqrt(H)); seeded init is reproducible") {
  Rng rng(7);
  const GRU gru(10, 16, {.init = simbelief::GRUInit::torch_default}, rng);
  const float bound = 1.0f / 4.0f;
  CHECK(gru.parameters().cwiseAbs().maxCoeff() <= bound);
  CHECK(gru.parameters().tail(6 * 16).cwiseAbs().maxCoeff() > 0.5f * bound);  // biases are drawn too
  Rng a(11), b(11);
  CHECK(GRU(10, 16, {}, a).parameters() == GRU(10, 16, {}, b).parameters());
}

TEST_CASE_TEMPLATE("GRU forward_sequence, backward_sequence and step allocate nothing after warm-up", S, float,
                   double) {
  Rng rng(8);
  const Index in = 40, H = 128, B = 32, T = 10;  // realistic widths: Eigen's GEMM would use the heap here
  simbelief::BasicGRU<S> gru(in, H, {}, rng);
  simbelief::BasicGRU<S> acting = gru;
  const Matrix<S> x = random_matrix<S>(in, T * B, rng);
  const Matrix<S> d_states = random_matrix<S>(H, (T + 1) * B, rng);
  Matrix<S> reset = Matrix<S>::Ones(T, B);
  reset(4, 7) = 0;
  Matrix<S> state = gru.initial_state(B);
  Matrix<S> single = acting.initial_state(1);
  const Matrix<S> x_single = x.col(0);

  gru.forward_sequence(x, B, reset);
  gru.backward_sequence(d_states);
  gru.step(x.leftCols(B), state);
  acting.step(x_single, single);

  simbelief::test::AllocationScope scope;
  gru.forward_sequence(x, B, reset);
  gru.backward_sequence(d_states);
  gru.forward_sequence(x, B);
  gru.backward_sequence(d_states);
  gru.step(x.leftCols(B), state);
  gru.step(x.middleCols(B, B), state);
  acting.step(x_single, single);
  gru.zero_grad();
  CHECK(scope.count() == 0);
}

TEST_CASE("GRU reads its parameters afresh: a swapped-in vector takes effect") {
  Rng rng(9);
  GRU a(4, 6, {}, rng);
  GRU b(4, 6, {.init = simbelief::GRUInit::torch_default}, rng);
  const Eigen::MatrixXf x = random_matrix<float>(4, 3 * 2, rng);
  a.forward_sequence(x, 2);  // warm the caches with the old parameters
  Eigen::VectorXf other = b.parameters();
  a.parameters().swap(other);
  CHECK(bitwise_equal(a.forward_sequence(x, 2), b.forward_sequence(x, 2)));
}

TEST_CASE("GRU copies are deep") {
  Rng rng(10);
  GRU original(4, 6, {}, rng);
  const Eigen::MatrixXf x = random_matrix<float>(4, 2 * 3, rng);
  const Eigen::MatrixXf before = original.forward_sequence(x, 3);
  GRU copy = original;
  CHECK(copy.parameters().data() != original.parameters().data());
  copy.parameters().array() += 0.5f;
  copy.forward_sequence(x, 3);
  copy.backward_sequence(Eigen::MatrixXf::Ones(6, 3 * 3));
  CHECK(original.gradients().cwiseAbs().maxCoeff() == 0.0f);
  CHECK(bitwise_equal(original.forward_sequence(x, 3), before));
  GRU assigned(4, 6, {}, rng);
  assigned = original;
  CHECK(bitwise_equal(assigned.forward_sequence(x, 3), before));
}

TEST_CASE("GRU rejects invalid dimensions and configs, naming the class and the field") {
  Rng rng(11);
  auto message = [&](Index in, Index out, GRU::Config config) -> std::string {
    try {
      GRU gru(in, out, config, rng);
    } catch (const simbelief::ConfigError& e) {
      return e.what();
    }
    return "";
  };
  const std::string bad_in = message(0, 8, {});
  CHECK(bad_in.find("BasicGRU") != std::string::npos);
  CHECK(bad_in.find("in must be positive, got 0") != std::string::npos);
  CHECK(message(3, -1, {}).find("out") != std::string::npos);
  const std::string bad_init = message(3, 8, {.init = static_cast<simbelief::GRUInit>(7)});
  CHECK(bad_init.find("BasicGRU::Config: init") != std::string::npos);
  CHECK(bad_init.find("got 7") != std::string::npos);
}

TEST_CASE("GRU serializes its parameters") {
  Rng rng(12);
  GRUd source(3, 5, {.init = simbelief::GRUInit::torch_default}, rng);
  std::stringstream stream;
  simbelief::OutputArchive out(stream);
  source.serialize(out);
  GRUd target(3, 5, {}, rng);
  simbelief::InputArchive in(stream);
  target.serialize(in);
  CHECK(target.parameters() == source.parameters());

  std::stringstream again;
  simbelief::OutputArchive out2(again);
  source.serialize(out2);
  GRUd wrong(3, 6, {}, rng);
  simbelief::InputArchive in2(again);
  CHECK_THROWS_AS(wrong.serialize(in2), simbelief::SerializationError);
}
