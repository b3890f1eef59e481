// SPDX-License-Identifier: MIT
// detail/dense.hpp: the fused dense-layer stores against separate passes, bit for bit.
#include <doctest/doctest.h>
#include <simbelief/core/random.hpp>
#include <simbelief/detail/dense.hpp>
#include <simbelief/detail/gemm.hpp>
#include <simbelief/detail/product_precision.hpp>
#include <simbelief/nn/activation.hpp>

#include <cstring>
#include <limits>
#include <vector>

namespace sb = simbelief;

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
  const sb::Compute compute = sb::detail::ComputeAccess::make(nullptr, precision);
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
          sb::detail::dense_forward<float>(wm, b.data(), x, act, fused, compute);
          separate.colwise() = b;
          sb::detail::gemm_accumulate(separate, wm, x, precision);
          Eigen::ArrayWrapper<sb::Matrix<float>> sa(separate);
          sb::apply_activation(act, sa);
          CHECK(std::memcmp(fused.data(), separate.data(), sizeof(float) * std::size_t(m * n)) == 0);
        }
        for (sb::Activation act : {sb::Activation::relu, sb::Activation::elu}) {
          CAPTURE(sb::activation_name(act));
          sb::Matrix<float> gated = sb::Matrix<float>::Constant(k, n, std::numeric_limits<float>::quiet_NaN()),
                            plain(k, n);
          CHECK(sb::detail::dense_backward_input<float>(wt, dz, gated, compute, &below, act));
          sb::detail::gemm_assign(plain, wt.transpose(), dz, precision);
          Eigen::ArrayWrapper<sb::Matrix<float>> pa(plain);
          sb::multiply_activation_derivative(act, pa, below.array());
          CHECK(std::memcmp(gated.data(), plain.data(), sizeof(float) * std::size_t(k * n)) == 0);
        }
        sb::Matrix<float> ungated;  // tanh is not fused: plain product, the caller multiplies
        CHECK_FALSE(sb::detail::dense_backward_input<float>(wt, dz, ungated, compute, &below, sb::Activation::tanh));
        sb::Matrix<float> plain(k, n);
        sb::detail::gemm_assign(plain, wt.transpose(), dz, precision);
        CHECK(ungated == plain);
        ++checked;
      }
  }
  CHECK(checked == 4 * 3 * 3 * int(precisions.size()));
}
