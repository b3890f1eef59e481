// SPDX-License-Identifier: MIT
// detail/gemm.hpp: gemm_accumulate / gemm_assign against double products, the same bits for every
// operand layout, cut and assumed cache size, and the bfloat16 product path.
#include <doctest/doctest.h>
#include <simbelief/core/random.hpp>
#include <simbelief/detail/gemm.hpp>
#include <simbelief/detail/lanes.hpp>
#include <simbelief/detail/product_precision.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <limits>
#include <type_traits>
#include <vector>

namespace sb = simbelief;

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
        sb::detail::gemm_accumulate(plain, a, b, sb::ProductPrecision::float32);
        sb::detail::gemm_accumulate(lhs_t, a_t.transpose(), b, sb::ProductPrecision::float32);
        sb::detail::gemm_accumulate(rhs_t, a, b_t.transpose(), sb::ProductPrecision::float32);
        sb::Matrix<float> big_a = sb::Matrix<float>::Zero(m + 5, k + 3), big_b = sb::Matrix<float>::Zero(k + 2, n + 4),
                          big_c = sb::Matrix<float>::Zero(m + 6, n + 1);
        big_a.block(2, 1, m, k) = a;
        big_b.block(1, 3, k, n) = b;
        big_c.block(3, 1, m, n) = c0;
        auto c_block = big_c.block(3, 1, m, n);
        sb::detail::gemm_accumulate(c_block, big_a.block(2, 1, m, k), big_b.block(1, 3, k, n),
                                    sb::ProductPrecision::float32);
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
            sb::detail::gemm_accumulate(column, a, b.col(j), sb::ProductPrecision::float32);
            CHECK(column == plain.col(j));
          }
        }
#endif
        // gemm_assign: the bits of a zero-filled destination plus the product (the sign of zero too),
        // whatever the destination held before.
        sb::Matrix<float> assigned = sb::Matrix<float>::Constant(m, n, std::numeric_limits<float>::quiet_NaN());
        sb::Matrix<float> zero_plus = sb::Matrix<float>::Zero(m, n);
        sb::detail::gemm_assign(assigned, a, b, sb::ProductPrecision::float32);
        sb::detail::gemm_accumulate(zero_plus, a, b, sb::ProductPrecision::float32);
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
          sb::detail::gemm_accumulate(c, a, b, sb::ProductPrecision::float32);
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
namespace gemm_test {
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
}  // namespace gemm_test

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
        const Eigen::MatrixXd ar = a.unaryExpr(&gemm_test::bfloat16_round).cast<double>(),
                              br = b.unaryExpr(&gemm_test::bfloat16_round).cast<double>();
        const Eigen::MatrixXd exact = c0.cast<double>() + ar * br;
        const Eigen::MatrixXd bound = c0.cast<double>().cwiseAbs() + ar.cwiseAbs() * br.cwiseAbs();
        sb::Matrix<float> plain = c0, lhs_t = c0, rhs_t = c0, both_t = c0, fp32 = c0;
        sb::detail::gemm_accumulate(fp32, a, b, sb::ProductPrecision::float32);
        {
          sb::detail::gemm_accumulate(plain, a, b, sb::ProductPrecision::bfloat16);
          sb::detail::gemm_accumulate(lhs_t, a_t.transpose(), b, sb::ProductPrecision::bfloat16);
          sb::detail::gemm_accumulate(rhs_t, a, b_t.transpose(), sb::ProductPrecision::bfloat16);
          sb::detail::gemm_accumulate(both_t, a_t.transpose(), b_t.transpose(), sb::ProductPrecision::bfloat16);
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
          auto left = halves.leftCols(n / 2);
          auto right = halves.rightCols(n - n / 2);
          sb::detail::gemm_accumulate(left, a, b.leftCols(n / 2), sb::ProductPrecision::bfloat16);
          sb::detail::gemm_accumulate(right, a, b.rightCols(n - n / 2), sb::ProductPrecision::bfloat16);
          CHECK(halves == plain);
        }
        ++checked;
      }
  CHECK(checked == 6 * 6 * 4);

  // NaN and infinity go through; a job on the lane gets the bits of the same product here.
  sb::Matrix<float> a = sb::Matrix<float>::Ones(8, 4), b = sb::Matrix<float>::Ones(4, 3), c = sb::Matrix<float>::Zero(8, 3);
  a(1, 2) = std::numeric_limits<float>::quiet_NaN();
  a(2, 0) = std::numeric_limits<float>::infinity();
  {
    sb::detail::gemm_accumulate(c, a, b, sb::ProductPrecision::bfloat16);
    sb::detail::WorkerLane lane;
    sb::Matrix<float> big_a(64, 300), big_b(300, 1024);
    sb::fill_standard_normal(big_a, rng);
    sb::fill_standard_normal(big_b, rng);
    sb::Matrix<float> here = sb::Matrix<float>::Zero(64, 1024), there = here;
    sb::detail::gemm_accumulate(here, big_a, big_b, sb::ProductPrecision::bfloat16);
    REQUIRE(lane.try_claim());
    auto job = [&] { sb::detail::gemm_accumulate(there, big_a, big_b, sb::ProductPrecision::bfloat16); };
    lane.post(job);
    lane.wait();
    CHECK(there == here);
  }
  CHECK(std::isnan(c(1, 0)));
  CHECK(std::isinf(c(2, 1)));
  CHECK(c(0, 0) == 4.0f);
}
#endif
