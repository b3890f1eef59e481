// SPDX-License-Identifier: MIT
// nn/linear.hpp, nn/mlp.hpp, nn/activation.hpp, nn/init.hpp, nn/parameters.hpp.
#include <doctest/doctest.h>
#include <simbelief/nn/linear.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/nn/parameters.hpp>
#include <simbelief/detail/lanes.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <limits>
#include <stdexcept>
#include <thread>
#include <tuple>
#include <type_traits>
#include <vector>

#include "support/allocation_counter.hpp"
#include "support/gradcheck.hpp"

namespace sb = simbelief;
using sb::test::check_gradient;

namespace mlp_test {
// L = sum(C .* f(x)) for a fixed random C: a generic scalar loss whose dL/dy is C.
template <class Net>
double linear_functional(Net& net, const Eigen::MatrixXd& x, const Eigen::MatrixXd& c) {
  return (net.predict(x).array() * c.array()).sum();
}

template <class Net>
void check_module_gradients(Net& net, Eigen::MatrixXd x, sb::Rng& rng) {
  Eigen::MatrixXd c(net.output_dim(), x.cols());
  sb::fill_standard_normal(c, rng);
  net.zero_grad();
  net.forward(x);
  const Eigen::MatrixXd dx = net.backward(c);
  const Eigen::VectorXd dtheta = net.gradients();
  auto loss = [&] { return linear_functional(net, x, c); };
  const auto input = check_gradient(loss, sb::test::flat(x), Eigen::Map<const Eigen::VectorXd>(dx.data(), dx.size()));
  CHECK(input.relative_error < 1e-6);
  const auto params = check_gradient(loss, net.parameters(), dtheta);
  CHECK(params.relative_error < 1e-6);
}
}  // namespace mlp_test

TEST_CASE("Linear: gradients of inputs and parameters for every activation (double)") {
  for (sb::Activation act : {sb::Activation::identity, sb::Activation::relu, sb::Activation::elu,
                             sb::Activation::tanh, sb::Activation::sigmoid}) {
    CAPTURE(sb::activation_name(act));
    sb::Rng rng(17);
    sb::Lineard layer(5, 4, {.activation = act}, rng);
    Eigen::MatrixXd x(5, 7);
    sb::fill_standard_normal(x, rng);
    mlp_test::check_module_gradients(layer, x, rng);
  }
}

TEST_CASE("activations: hand values (ELU(-1), spec §9 item 9) and derivatives from outputs") {
  Eigen::ArrayXd y(3);
  y << -1.0, 0.0, 2.0;
  sb::apply_activation(sb::Activation::elu, y);
  CHECK(y[0] == doctest::Approx(-0.632121).epsilon(1e-6));
  CHECK(y[2] == doctest::Approx(2.0));
  Eigen::ArrayXd z(2);
  z << 0.0, 1.0;
  sb::apply_activation(sb::Activation::sigmoid, z);
  CHECK(z[0] == doctest::Approx(0.5));
  CHECK(z[1] == doctest::Approx(0.731059).epsilon(1e-6));
}

TEST_CASE("MLP: gradients through hidden layers, both hidden activations, output tanh (double)") {
  for (sb::Activation hidden : {sb::Activation::relu, sb::Activation::elu, sb::Activation::tanh}) {
    CAPTURE(sb::activation_name(hidden));
    sb::Rng rng(23);
    sb::MLPd net(6, 3, {.hidden = {8, 5}, .hidden_activation = hidden, .output_activation = sb::Activation::tanh}, rng);
    Eigen::MatrixXd x(6, 9);
    sb::fill_standard_normal(x, rng);
    mlp_test::check_module_gradients(net, x, rng);
  }
}

TEST_CASE_TEMPLATE("MLP: predict equals forward; backward_input and backward_parameters split backward", S, float, double) {
  sb::Rng rng(5);
  sb::BasicMLP<S> net(4, 2, {.hidden = {16, 16}}, rng);
  sb::Matrix<S> x(4, 10), dy(2, 10);
  sb::fill_standard_normal(x, rng);
  sb::fill_standard_normal(dy, rng);
  const sb::Matrix<S> y = net.forward(x);
  CHECK(net.predict(x) == y);
  net.zero_grad();
  const sb::Matrix<S> dx = net.backward(dy);
  const sb::Vector<S> g = net.gradients();
  net.zero_grad();
  const sb::Matrix<S> dx_only = net.backward_input(dy);
  CHECK(dx_only == dx);
  CHECK(net.gradients().isZero());
  net.backward_parameters(dy);
  CHECK(net.gradients() == g);
  net.backward(dy);  // accumulates
  CHECK(net.gradients().isApprox(S(2) * g));
}

TEST_CASE("MLP: copies are deep and the parameter vector may be swapped in") {
  sb::Rng rng(8);
  sb::MLP a(3, 2, {.hidden = {4}}, rng);
  sb::MLP b = a;
  b.parameters().setConstant(0.25f);
  CHECK(a.parameters() != b.parameters());
  sb::Matrix<float> x = sb::Matrix<float>::Random(3, 5);
  const sb::Matrix<float> ya = a.predict(x);
  sb::Vector<float> other = b.parameters();
  std::swap(a.parameters(), other);
  CHECK(a.predict(x) == b.predict(x));
  std::swap(a.parameters(), other);
  CHECK(a.predict(x) == ya);
}

TEST_CASE("MLP: no allocation after the first call on a batch shape") {
  // With bfloat16 products too (where the build has them): their packing scratch grows on the first
  // call, then stays.
  std::vector<sb::ProductPrecision> precisions{sb::ProductPrecision::float32};
  if constexpr (sb::detail::bf16_products_available) precisions.push_back(sb::ProductPrecision::bfloat16);
  for (const sb::ProductPrecision precision : precisions) {
    CAPTURE(int(precision));
    const sb::detail::ProductPrecisionScope products(precision);
    sb::Rng rng(2);
    sb::MLP net(23, 2, {.hidden = {128, 128}}, rng);
    sb::Matrix<float> x = sb::Matrix<float>::Random(23, 256), dy = sb::Matrix<float>::Random(2, 256);
    net.forward(x);
    net.backward(dy);
    net.predict(x);
    net.backward_input(dy);
    sb::test::AllocationScope scope;
    for (int i = 0; i < 3; ++i) {
      net.forward(x);
      net.backward(dy);
      net.backward_input(dy);
      net.backward_parameters(dy);
      net.predict(x);
    }
    CHECK(scope.count() == 0);
  }
}

TEST_CASE("init: rlkit ranges (spec §9 item 14), torch default, orthogonal") {
  sb::Rng rng(4);
  sb::MLP critic(25, 1, {.hidden = {128, 128}, .init = sb::InitScheme::rlkit, .last_layer_init = 3e-3}, rng);
  const float hidden_bound = 1.0f / std::sqrt(128.0f);
  CHECK(critic.weight_view(0).cwiseAbs().maxCoeff() <= hidden_bound);
  CHECK(critic.weight_view(0).cwiseAbs().maxCoeff() > 0.9f * hidden_bound);  // fills the range
  CHECK((critic.bias_view(0).array() == 0.1f).all());
  CHECK(critic.weight_view(2).cwiseAbs().maxCoeff() <= 3e-3f);
  CHECK(critic.bias_view(2).cwiseAbs().maxCoeff() <= 3e-3f);
  sb::MLP policy(23, 4, {.hidden = {128, 128}, .init = sb::InitScheme::rlkit, .last_layer_init = 1e-3}, rng);
  CHECK(policy.weight_view(2).cwiseAbs().maxCoeff() <= 1e-3f);
  sb::MLP torch_default(40, 64, {.hidden = {}}, rng);
  const float b = 1.0f / std::sqrt(40.0f);
  CHECK(torch_default.weight_view(0).cwiseAbs().maxCoeff() <= b);
  CHECK(torch_default.bias_view(0).cwiseAbs().maxCoeff() <= b);
  CHECK(torch_default.weight_view(0).cwiseAbs().maxCoeff() > 0.9f * b);
  Eigen::MatrixXd tall(384, 40), wide(6, 20);
  sb::init_orthogonal(tall, rng);
  sb::init_orthogonal(wide, rng);
  CHECK((tall.transpose() * tall).isApprox(Eigen::MatrixXd::Identity(40, 40), 1e-10));
  CHECK((wide * wide.transpose()).isApprox(Eigen::MatrixXd::Identity(6, 6), 1e-10));
}

TEST_CASE("parameters: Polyak (spec §9 item 13) and gradient clipping (item 15)") {
  sb::Vector<double> target = sb::Vector<double>::Ones(3), source = sb::Vector<double>::Zero(3);
  sb::soft_update(target, source, 0.005);
  CHECK(target[0] == doctest::Approx(0.995));
  for (int k = 1; k < 10; ++k) sb::soft_update(target, source, 0.005);
  CHECK(target[1] == doctest::Approx(std::pow(0.995, 10)));
  const sb::Vector<double> sevens = sb::Vector<double>::Constant(3, 7.0);
  sb::soft_update(target, sevens, 1.0);
  CHECK(target == sb::Vector<double>::Constant(3, 7.0));
  sb::Vector<double> g(3);
  g << 25.0, -30.0, 4.0;
  sb::clip_by_value(g, 18.0);
  CHECK(g[0] == 18.0);
  CHECK(g[1] == -18.0);
  CHECK(g[2] == 4.0);
  sb::Vector<double> h(2);
  h << 3.0, 4.0;
  CHECK(sb::clip_by_global_norm(h, 1.0) == doctest::Approx(5.0));
  CHECK(h[0] == doctest::Approx(0.6).epsilon(1e-6));
  CHECK(h[1] == doctest::Approx(0.8).epsilon(1e-6));
  sb::Vector<double> small(2);
  small << 0.3, 0.4;
  sb::clip_by_global_norm(small, 1.0);
  CHECK(small[0] == 0.3);  // below the limit: untouched
}

TEST_CASE("MLP: products cut over two lanes give the same bits as one thread, with no allocation") {
  sb::Rng rng(11);
  sb::MLP net(23, 3, {.hidden = {128, 64}, .hidden_activation = sb::Activation::elu}, rng);
  for (sb::Index batch : {sb::Index(300), sb::Index(1000), sb::Index(4096)}) {
    CAPTURE(batch);
    sb::Matrix<float> x(23, batch), dy(3, batch);
    sb::fill_standard_normal(x, rng);
    sb::fill_standard_normal(dy, rng);
    auto run = [&](sb::detail::WorkerLane* lane) {
      sb::detail::LaneScope scope(lane);
      net.zero_grad();
      sb::Matrix<float> y = net.forward(x);
      sb::Matrix<float> dx = net.backward(dy);
      sb::Matrix<float> p = net.predict(x);
      return std::tuple{y, dx, p, sb::Vector<float>(net.gradients())};
    };
    const auto [y1, dx1, p1, g1] = run(nullptr);
    sb::detail::WorkerLane lane;
    const auto [y2, dx2, p2, g2] = run(&lane);
    CHECK(y1 == y2);
    CHECK(dx1 == dx2);
    CHECK(p1 == p2);
    CHECK(g1 == g2);
  }
  sb::Matrix<float> x = sb::Matrix<float>::Random(23, 4096), dy = sb::Matrix<float>::Random(3, 4096);
  sb::detail::WorkerLane lane;
  sb::detail::LaneScope scope(&lane);
  net.forward(x);
  net.backward(dy);
  sb::test::AllocationScope allocations;
  for (int i = 0; i < 3; ++i) {
    net.forward(x);
    net.backward(dy);
  }
  CHECK(allocations.count() == 0);
}

TEST_CASE("MLP: a batch large enough to be cut gives what its uncut column chunks give") {
  // Regression: the row-cut weight gradient once applied relu/elu derivatives to a row block as if
  // it were contiguous, corrupting every gradient at batches >= 512 with hidden widths >= 64.
  for (const auto act : {sb::Activation::relu, sb::Activation::elu, sb::Activation::tanh}) {
    CAPTURE(sb::activation_name(act));
    sb::Rng rng(12);
    sb::MLP net(23, 3, {.hidden = {128, 64}, .hidden_activation = act}, rng);
    const sb::Index batch = 1024, chunk = 256;  // 1024 is cut (columns and gradient rows), 256 is not
    sb::Matrix<float> x(23, batch), dy(3, batch);
    sb::fill_standard_normal(x, rng);
    sb::fill_standard_normal(dy, rng);
    net.zero_grad();
    const sb::Matrix<float> y = net.forward(x);
    const sb::Matrix<float> dx = net.backward(dy);
    const sb::Vector<float> g = net.gradients();
    sb::Matrix<float> y_chunks(3, batch), dx_chunks(23, batch);
    sb::Vector<float> g_chunks = sb::Vector<float>::Zero(g.size());
    for (sb::Index c = 0; c < batch; c += chunk) {
      net.zero_grad();
      const sb::Matrix<float> xc = x.middleCols(c, chunk), dyc = dy.middleCols(c, chunk);
      y_chunks.middleCols(c, chunk) = net.forward(xc);
      dx_chunks.middleCols(c, chunk) = net.backward(dyc);
      g_chunks += net.gradients();
    }
    CHECK(y == y_chunks);
    CHECK(dx == dx_chunks);
    // The weight gradients sum the batch in another grouping: equal up to float rounding.
    CHECK((g - g_chunks).cwiseAbs().maxCoeff() <= 1e-5f * (1.0f + g.cwiseAbs().maxCoeff()));
  }
}

TEST_CASE("multiply_activation_derivative on a row block matches the whole matrix's rows") {
  sb::Rng rng(13);
  sb::Matrix<float> y(70, 9), d(70, 9);
  sb::fill_standard_normal(y, rng);
  sb::fill_standard_normal(d, rng);
  for (const auto act : {sb::Activation::relu, sb::Activation::elu, sb::Activation::tanh, sb::Activation::sigmoid}) {
    CAPTURE(sb::activation_name(act));
    sb::Matrix<float> whole = d, part = d;
    Eigen::ArrayWrapper<sb::Matrix<float>> w(whole);
    sb::multiply_activation_derivative(act, w, y.array());
    auto rows = part.middleRows(20, 33);
    Eigen::ArrayWrapper<decltype(rows)> p(rows);
    sb::multiply_activation_derivative(act, p, y.middleRows(20, 33).array());
    CHECK(part.middleRows(20, 33) == whole.middleRows(20, 33));
    CHECK(part.topRows(20) == d.topRows(20));        // rows outside the block untouched
    CHECK(part.bottomRows(17) == d.bottomRows(17));
  }
}

TEST_CASE("WorkerLane: runs, takes back unstarted jobs, and reports what a job throws") {
  sb::detail::WorkerLane lane;
  int value = 0;
  auto job = [&] { value += 1; };
  for (int i = 0; i < 100; ++i) {
    while (!lane.try_claim()) std::this_thread::yield();  // it frees itself just after wait() returns
    lane.post(job);
    if (lane.try_cancel()) job();
    else lane.wait();
    while (!lane.try_claim()) std::this_thread::yield();  // the lane frees itself after a cancelled job too
    lane.post(job);
    lane.wait();
  }
  CHECK(value == 200);
  auto bad = [] { throw std::runtime_error("job failed"); };
  while (!lane.try_claim()) std::this_thread::yield();
  lane.post(bad);
  CHECK_THROWS_WITH(lane.wait(), "job failed");
}

TEST_CASE("run_beside_gated: the gate orders side_second after main_first; a throw skips side_second") {
  for (const bool with_lane : {true, false}) {
    CAPTURE(with_lane);
    sb::detail::WorkerLane lane;
    sb::detail::LaneScope scope(with_lane ? &lane : nullptr);
    for (int round = 0; round < 50; ++round) {
      std::atomic<int> clock{0};
      int main_first_at = -1, side_second_at = -1, side_first_runs = 0, main_second_runs = 0;
      sb::detail::run_beside_gated([&] { ++side_first_runs; },
                                   [&] { side_second_at = clock.fetch_add(1); },
                                   [&] {
                                     if (round % 2 == 0) std::this_thread::sleep_for(std::chrono::microseconds(200));
                                     main_first_at = clock.fetch_add(1);
                                   },
                                   [&] { ++main_second_runs; });
      CHECK(side_first_runs == 1);
      CHECK(main_second_runs == 1);
      CHECK(main_first_at >= 0);
      CHECK(side_second_at > main_first_at);
    }
    int side_second_runs = 0, main_second_runs = 0;
    CHECK_THROWS_WITH(sb::detail::run_beside_gated([] {}, [&] { ++side_second_runs; },
                                                   [] { throw std::runtime_error("main_first failed"); },
                                                   [&] { ++main_second_runs; }),
                      "main_first failed");
    CHECK(side_second_runs == 0);
    CHECK(main_second_runs == 0);
  }
}

TEST_CASE("gemm_accumulate: float products of every operand layout against double, and a batch column's bits alone") {
  // The float path runs our own AVX-512 kernel where the build has AVX-512F and m >= 4 (Eigen's GEMM
  // elsewhere); both must agree with a double product. Our kernel must also give the same bits for
  // every operand layout, and every column the bits of the one-column path (the rounding the
  // exported policy mirrors) at any width, including the row and column tails.
  sb::Rng rng(21);
  int checked = 0;
  for (sb::Index m : {1, 3, 4, 10, 16, 17, 31, 32, 33, 50, 128})
    for (sb::Index k : {1, 7, 64, 255, 256, 257, 600})
      for (sb::Index n : {2, 11, 12, 13, 40}) {
        CAPTURE(m);
        CAPTURE(k);
        CAPTURE(n);
        sb::Matrix<float> a(m, k), b(k, n), c0(m, n);
        sb::fill_standard_normal(a, rng);
        sb::fill_standard_normal(b, rng);
        sb::fill_standard_normal(c0, rng);
        const sb::Matrix<float> a_t = a.transpose(), b_t = b.transpose();
        const Eigen::MatrixXd exact = c0.cast<double>() + a.cast<double>() * b.cast<double>();
        const double tolerance = 1e-5 * double(k + 1) * (1.0 + exact.cwiseAbs().maxCoeff());
        // Plain, transposed-A (packed), transposed-B (row-major broadcasts) and blocks of bigger matrices.
        sb::Matrix<float> plain = c0, lhs_t = c0, rhs_t = c0, blocks = c0;
        sb::detail::gemm_accumulate(plain, a, b);
        sb::detail::gemm_accumulate(lhs_t, a_t.transpose(), b);
        sb::detail::gemm_accumulate(rhs_t, a, b_t.transpose());
        sb::Matrix<float> big_a = sb::Matrix<float>::Zero(m + 5, k + 3), big_b = sb::Matrix<float>::Zero(k + 2, n + 4),
                          big_c = sb::Matrix<float>::Zero(m + 6, n + 1);
        big_a.block(2, 1, m, k) = a;
        big_b.block(1, 3, k, n) = b;
        big_c.block(3, 1, m, n) = c0;
        auto c_block = big_c.block(3, 1, m, n);
        sb::detail::gemm_accumulate(c_block, big_a.block(2, 1, m, k), big_b.block(1, 3, k, n));
        blocks = c_block;
        CHECK((plain.cast<double>() - exact).cwiseAbs().maxCoeff() <= tolerance);
        CHECK((lhs_t.cast<double>() - exact).cwiseAbs().maxCoeff() <= tolerance);
        CHECK((rhs_t.cast<double>() - exact).cwiseAbs().maxCoeff() <= tolerance);
        CHECK((blocks.cast<double>() - exact).cwiseAbs().maxCoeff() <= tolerance);
        CHECK(big_c.topRows(3).isZero(0));  // nothing written outside the destination block
        CHECK(big_c.bottomRows(3).isZero(0));
        CHECK(big_c.col(0).isZero(0));
#if defined(SIMBELIEF_DETAIL_OWN_GEMM)
        if (m >= 4) {  // our kernel: one rounding per element, whatever the layout or the width
          CHECK(lhs_t == plain);
          CHECK(rhs_t == plain);
          CHECK(blocks == plain);
          for (sb::Index j = 0; j < n; ++j) {
            sb::Vector<float> column = c0.col(j);
            sb::detail::gemm_accumulate(column, a, b.col(j));
            CHECK(column == plain.col(j));
          }
        }
#endif
        // gemm_assign: the bits of a zero-filled destination plus the product (the sign of zero too),
        // whatever the destination held before.
        sb::Matrix<float> assigned = sb::Matrix<float>::Constant(m, n, std::numeric_limits<float>::quiet_NaN());
        sb::Matrix<float> zero_plus = sb::Matrix<float>::Zero(m, n);
        sb::detail::gemm_assign(assigned, a, b);
        sb::detail::gemm_accumulate(zero_plus, a, b);
        CHECK(std::memcmp(assigned.data(), zero_plus.data(), sizeof(float) * std::size_t(m * n)) == 0);
        ++checked;
      }
  CHECK(checked == 11 * 7 * 5);
}

TEST_CASE("gemm_accumulate: the same bits whatever cache sizes Eigen assumes") {
  // Where Eigen's GEMM runs (float products with m < 4 rows, every double product), it chooses its
  // depth blocking from the L1/L2/L3 sizes it reads from the CPU, and a different depth block sums in
  // a different order: a plain Eigen product of 2 x 4096 by 4096 x 64 floats gives different bits
  // for L1 = 16, 32, 48 and 64 KiB. gemm_accumulate cuts the depth into blocks of at most 256 floats
  // (128 doubles) itself, which Eigen does not split further at any of these sizes, so results must
  // not depend on the machine's caches.
  const std::ptrdiff_t l1 = Eigen::l1CacheSize(), l2 = Eigen::l2CacheSize(), l3 = Eigen::l3CacheSize();
  sb::Rng rng(29);
  auto bits_for_every_cache = [&](const auto& a, const auto& b) {
    using M = std::remove_cvref_t<decltype(a)>;
    std::vector<M> results;
    for (std::ptrdiff_t l1_size : {16 << 10, 32 << 10, 48 << 10, 64 << 10})
      for (std::ptrdiff_t l2_size : {256 << 10, 2048 << 10})
        for (std::ptrdiff_t l3_size : {std::ptrdiff_t(8) << 20, std::ptrdiff_t(64) << 20}) {
          Eigen::setCpuCacheSizes(l1_size, l2_size, l3_size);
          M c = M::Zero(a.rows(), b.cols());
          sb::detail::gemm_accumulate(c, a, b);
          results.push_back(c);
        }
    Eigen::setCpuCacheSizes(l1, l2, l3);
    return std::all_of(results.begin(), results.end(), [&](const M& c) {
      return std::memcmp(c.data(), results.front().data(), sizeof(typename M::Scalar) * std::size_t(c.size())) == 0;
    });
  };
  auto check_shapes = [&]<class T>(std::initializer_list<sb::Index> rows, std::initializer_list<sb::Index> depths) {
    for (sb::Index m : rows)
      for (sb::Index k : depths) {
        CAPTURE(m);
        CAPTURE(k);
        sb::Matrix<T> a(m, k), b(k, 64);
        sb::fill_standard_normal(a, rng);
        sb::fill_standard_normal(b, rng);
        CHECK(bits_for_every_cache(a, b));
      }
  };
  check_shapes.operator()<float>({1, 2, 3}, {256, 1000, 4096});
  check_shapes.operator()<double>({2, 32}, {1000, 4096});
  // The premise: Eigen's own product of the same float operands does depend on the assumed L1.
  sb::Matrix<float> a(2, 4096), b(4096, 64);
  sb::fill_standard_normal(a, rng);
  sb::fill_standard_normal(b, rng);
  Eigen::setCpuCacheSizes(16 << 10, l2, l3);
  const sb::Matrix<float> small_l1 = a * b;
  Eigen::setCpuCacheSizes(64 << 10, l2, l3);
  const sb::Matrix<float> large_l1 = a * b;
  Eigen::setCpuCacheSizes(l1, l2, l3);
  CHECK(small_l1 != large_l1);
}

#if defined(SIMBELIEF_DETAIL_BF16_GEMM)
namespace mlp_test {
// The bfloat16 rounding of x as the instruction does it: round to nearest even, denormals to a
// signed zero, NaN kept quiet (written out by hand so that the test does not use the kernel's code).
float bfloat16_round(float x) {
  std::uint32_t u;
  std::memcpy(&u, &x, 4);
  if ((u & 0x7F800000u) == 0) u &= 0x80000000u;
  else if ((u & 0x7FFFFFFFu) > 0x7F800000u) u |= 0x00400000u;
  else u += 0x7FFFu + ((u >> 16) & 1u);
  u &= 0xFFFF0000u;
  std::memcpy(&x, &u, 4);
  return x;
}
}  // namespace mlp_test

TEST_CASE("gemm_accumulate with bfloat16 products: bfloat16 operands summed in float, the same bits for every layout, "
          "lane and cut") {
  // Against the double product of the bfloat16-rounded operands, within float summation error
  // (k + 4 roundings of 2^-24 of the sum of |terms|); every operand layout (each packs differently)
  // and every column cut must give the same bits, because each element is summed in one fixed order.
  sb::Rng rng(23);
  int checked = 0;
  for (sb::Index m : {4, 10, 16, 17, 33, 128})
    for (sb::Index k : {1, 2, 7, 256, 257, 600})
      for (sb::Index n : {2, 13, 40, 200}) {
        CAPTURE(m);
        CAPTURE(k);
        CAPTURE(n);
        sb::Matrix<float> a(m, k), b(k, n), c0(m, n);
        sb::fill_standard_normal(a, rng);
        sb::fill_standard_normal(b, rng);
        sb::fill_standard_normal(c0, rng);
        a(0, 0) = 1e-39f;  // a float denormal: the instruction reads it as 0
        const sb::Matrix<float> a_t = a.transpose(), b_t = b.transpose();
        const Eigen::MatrixXd ar = a.unaryExpr(&mlp_test::bfloat16_round).cast<double>(),
                              br = b.unaryExpr(&mlp_test::bfloat16_round).cast<double>();
        const Eigen::MatrixXd exact = c0.cast<double>() + ar * br;
        const Eigen::MatrixXd bound = c0.cast<double>().cwiseAbs() + ar.cwiseAbs() * br.cwiseAbs();
        sb::Matrix<float> plain = c0, lhs_t = c0, rhs_t = c0, both_t = c0, fp32 = c0;
        sb::detail::gemm_accumulate(fp32, a, b);
        {
          const sb::detail::ProductPrecisionScope scope(sb::ProductPrecision::bfloat16);
          sb::detail::gemm_accumulate(plain, a, b);
          sb::detail::gemm_accumulate(lhs_t, a_t.transpose(), b);
          sb::detail::gemm_accumulate(rhs_t, a, b_t.transpose());
          sb::detail::gemm_accumulate(both_t, a_t.transpose(), b_t.transpose());
        }
        const double worst = ((plain.cast<double>() - exact).cwiseAbs().array() /
                              (double(k + 4) * 0x1p-24 * bound.array() + 1e-300)).maxCoeff();
        CHECK(worst <= 1.0);
        CHECK(lhs_t == plain);
        CHECK(rhs_t == plain);
        CHECK(both_t == plain);
        if (k >= 7) CHECK(fp32 != plain);  // the precision was applied
        if (n >= 40) {  // two column halves, one after the other: the bits of the whole
          sb::Matrix<float> halves = c0;
          const sb::detail::ProductPrecisionScope scope(sb::ProductPrecision::bfloat16);
          auto left = halves.leftCols(n / 2);
          auto right = halves.rightCols(n - n / 2);
          sb::detail::gemm_accumulate(left, a, b.leftCols(n / 2));
          sb::detail::gemm_accumulate(right, a, b.rightCols(n - n / 2));
          CHECK(halves == plain);
        }
        ++checked;
      }
  CHECK(checked == 6 * 6 * 4);

  // NaN and infinity go through; the precision scope is per thread and the lane takes it with each job.
  sb::Matrix<float> a = sb::Matrix<float>::Ones(8, 4), b = sb::Matrix<float>::Ones(4, 3), c = sb::Matrix<float>::Zero(8, 3);
  a(1, 2) = std::numeric_limits<float>::quiet_NaN();
  a(2, 0) = std::numeric_limits<float>::infinity();
  {
    const sb::detail::ProductPrecisionScope scope(sb::ProductPrecision::bfloat16);
    sb::detail::gemm_accumulate(c, a, b);
    sb::detail::WorkerLane lane;
    sb::Matrix<float> big_a(64, 300), big_b(300, 1024);
    sb::fill_standard_normal(big_a, rng);
    sb::fill_standard_normal(big_b, rng);
    sb::Matrix<float> here = sb::Matrix<float>::Zero(64, 1024), there = here;
    sb::detail::gemm_accumulate(here, big_a, big_b);
    REQUIRE(lane.try_claim());
    auto job = [&] { sb::detail::gemm_accumulate(there, big_a, big_b); };
    lane.post(job);
    lane.wait();
    CHECK(there == here);
  }
  CHECK(std::isnan(c(1, 0)));
  CHECK(std::isinf(c(2, 1)));
  CHECK(c(0, 0) == 4.0f);
  CHECK(sb::detail::thread_product_precision() == sb::ProductPrecision::float32);
}
#endif

TEST_CASE("dense_forward / dense_backward_input: the fused bias, ReLU and derivative stores give the bits of separate passes") {
  // dense.hpp fuses the bias fill, ReLU and the layer below's ReLU/ELU derivative into our own
  // kernel's stores; each must equal the unfused sequence bit for bit, at row and column tails,
  // several blocks deep, in two column halves (n >= 512), and for -0 and NaN inputs.
  // The same holds for the bfloat16 kernel's stores (ProductPrecision::bfloat16, where the build has it).
  std::vector<sb::ProductPrecision> precisions{sb::ProductPrecision::float32};
  if constexpr (sb::detail::bf16_products_available) precisions.push_back(sb::ProductPrecision::bfloat16);
  int checked = 0;
  for (const sb::ProductPrecision precision : precisions) {
  CAPTURE(int(precision));
  const sb::detail::ProductPrecisionScope scope(precision);
  sb::Rng rng(33);
  for (sb::Index m : {5, 16, 37, 64})
    for (sb::Index k : {3, 128, 300})
      for (sb::Index n : {2, 13, 700}) {
        CAPTURE(m);
        CAPTURE(k);
        CAPTURE(n);
        sb::Matrix<float> w(m, k), x(k, n), dz(m, n), below(k, n);
        sb::Vector<float> b(m);
        sb::fill_standard_normal(w, rng);
        sb::fill_standard_normal(x, rng);
        sb::fill_standard_normal(dz, rng);
        sb::fill_standard_normal(below, rng);
        sb::fill_standard_normal(b, rng);
        below = below.array().max(-0.5f);  // the ELU output range; some exact zeros and -0 below
        below(0, 0) = -0.0f;
        below(k - 1, n - 1) = 0.0f;
        b(0) = -0.0f;
        x(0, n - 1) = std::numeric_limits<float>::quiet_NaN();  // a NaN column through every pass
        const sb::detail::ConstMap<float> wm(w.data(), m, k);
        const sb::detail::ConstMap<float> wt(w.data(), m, k);
        for (sb::Activation act : {sb::Activation::identity, sb::Activation::relu, sb::Activation::elu,
                                   sb::Activation::tanh}) {
          CAPTURE(sb::activation_name(act));
          sb::Matrix<float> fused, separate(m, n);
          sb::detail::dense_forward<float>(wm, b.data(), x, act, fused);
          separate.colwise() = b;
          sb::detail::gemm_accumulate(separate, wm, x);
          Eigen::ArrayWrapper<sb::Matrix<float>> sa(separate);
          sb::apply_activation(act, sa);
          CHECK(std::memcmp(fused.data(), separate.data(), sizeof(float) * std::size_t(m * n)) == 0);
        }
        for (sb::Activation act : {sb::Activation::relu, sb::Activation::elu}) {
          CAPTURE(sb::activation_name(act));
          sb::Matrix<float> gated = sb::Matrix<float>::Constant(k, n, std::numeric_limits<float>::quiet_NaN()),
                            plain(k, n);
          CHECK(sb::detail::dense_backward_input<float>(wt, dz, gated, &below, act));
          sb::detail::gemm_assign(plain, wt.transpose(), dz);
          Eigen::ArrayWrapper<sb::Matrix<float>> pa(plain);
          sb::multiply_activation_derivative(act, pa, below.array());
          CHECK(std::memcmp(gated.data(), plain.data(), sizeof(float) * std::size_t(k * n)) == 0);
        }
        sb::Matrix<float> ungated;  // tanh is not fused: plain product, the caller multiplies
        CHECK_FALSE(sb::detail::dense_backward_input<float>(wt, dz, ungated, &below, sb::Activation::tanh));
        sb::Matrix<float> plain(k, n);
        sb::detail::gemm_assign(plain, wt.transpose(), dz);
        CHECK(ungated == plain);
        ++checked;
      }
  }
  CHECK(checked == 4 * 3 * 3 * int(precisions.size()));
}
