// SPDX-License-Identifier: MIT
/// @file
/// @brief Private: matrix products that never touch the heap, on our own AVX-512 float kernel where
/// the build has AVX-512F (own_gemm, gemm_kernel.hpp) and on Eigen's GEMM otherwise; on bfloat16
/// operands (bf16_gemm, gemm_bf16.hpp) where the caller's ProductPrecision asks for it and the
/// build has AVX512-BF16. This header holds the entry points that pick the path.
///
/// Eigen's GEMM takes its packing scratch from the heap once a block exceeds
/// EIGEN_STACK_ALLOCATION_LIMIT (128 KiB by default), which a 128-wide layer at batch 1024 (float)
/// or 256 (double) already does. Cutting the product into panels that fit the stack scratch keeps
/// hot paths allocation-free; the panels are as large as Eigen's own blocking would pick at these
/// sizes, so the speed is unchanged (measured in bench_mlp / bench_gru).
#pragma once
#include <simbelief/core/types.hpp>
#include <simbelief/detail/gemm_bf16.hpp>
#include <simbelief/detail/gemm_kernel.hpp>
#include <simbelief/detail/product_precision.hpp>

#include <algorithm>
#include <cmath>
#include <type_traits>

namespace simbelief {
namespace detail {
/// Whether the one-column products below round a * b + c once (std::fma, where the target has an
/// FMA instruction) or twice (no FMA instruction: the compiler cannot contract either).
#if defined(__FMA__) || defined(__FP_FAST_FMAF) || defined(__FP_FAST_FMA)
inline constexpr bool gemv_fused = true;
#else
inline constexpr bool gemv_fused = false;
#endif
template <class S>
inline S fused_multiply_add(S a, S b, S c) {
  if constexpr (gemv_fused) return std::fma(a, b, c);
  else return a * b + c;
}

/// Runs dst (+)= lhs * rhs on our own kernel (own_gemm, or bf16_gemm at bfloat16 precision) where it
/// applies: float, AVX-512F, operands with direct access, a column-major destination with contiguous
/// columns, at least 4 rows (fewer leave most of each 16-lane vector idle; Eigen is faster there) and
/// k >= 1, with `epilogue` fused into its stores. False otherwise. `precision` picks bf16_gemm
/// where this build has it (elsewhere every product is float32).
template <class Dst, class Lhs, class Rhs>
bool own_gemm_product([[maybe_unused]] Eigen::MatrixBase<Dst>& dst, [[maybe_unused]] const Eigen::MatrixBase<Lhs>& lhs,
                      [[maybe_unused]] const Eigen::MatrixBase<Rhs>& rhs, [[maybe_unused]] bool assign,
                      [[maybe_unused]] ProductPrecision precision,
                      [[maybe_unused]] const ProductEpilogue& epilogue = {}) {
#if defined(SIMBELIEF_DETAIL_OWN_GEMM)
  if constexpr (std::is_same_v<typename Dst::Scalar, float> && own_gemm::direct_access<Dst> &&
                own_gemm::direct_access<Lhs> && own_gemm::direct_access<Rhs> &&
                !std::remove_cvref_t<Dst>::IsRowMajor) {
    const Index m = lhs.rows(), k = lhs.cols(), n = rhs.cols();
    if (m >= 4 && n >= 1 && k >= 1 && dst.derived().innerStride() == 1) {
#if defined(SIMBELIEF_DETAIL_BF16_GEMM)
      if (precision == ProductPrecision::bfloat16) {
        bf16_gemm::accumulate(m, n, k, own_gemm::view_of(lhs.derived()), own_gemm::view_of(rhs.derived()),
                              dst.derived().data(), dst.derived().outerStride(), assign, epilogue);
        return true;
      }
#endif
      own_gemm::accumulate(m, n, k, own_gemm::view_of(lhs.derived()), own_gemm::view_of(rhs.derived()),
                           dst.derived().data(), dst.derived().outerStride(), assign, epilogue);
      return true;
    }
  }
#endif
  return false;
}

/// dst += lhs * rhs without touching the heap. Where our own float kernel applies (own_gemm_product)
/// it runs; otherwise Eigen's GEMM. Eigen's GEMM packs both operands into scratch panels
/// and takes them from the heap as soon as one exceeds EIGEN_STACK_ALLOCATION_LIMIT (128 KiB by
/// default: a 384 x 128 float weight already does), so the product is cut into blocks whose packed
/// panels stay under that limit. Each block is an ordinary Eigen product; the blocks only regroup
/// the sums. A single column takes an explicit loop of known rounding instead (see below).
/// Deterministic: equal shapes take equal paths, so equal inputs give bitwise-equal results.
template <class Dst, class Lhs, class Rhs>
void gemm_accumulate(Eigen::MatrixBase<Dst>& dst, const Eigen::MatrixBase<Lhs>& lhs,
                     const Eigen::MatrixBase<Rhs>& rhs, ProductPrecision precision) {
  using S = typename Dst::Scalar;
  const Index m = lhs.rows(), k = lhs.cols(), n = rhs.cols();
  if (m == 0 || n == 0 || k == 0) return;
  if (n == 1) {
    // One column (acting, batch 1): a fully specified order instead of Eigen's GEMV, whose scalar
    // row tails round as the compiler's FMA heuristics decide. Per block of 256 columns (the GEMM's
    // depth below), acc_i = fma(lhs_ij, rhs_j, acc_i) from 0 over j in order, then dst_i += acc_i:
    // the per-element order of our own kernel, so a single column gives the bits of a batch column at
    // any width where that kernel runs (and at widths a multiple of 128 with Eigen's). The exported
    // policy (export/policy_export.hpp) mirrors it.
    constexpr Index depth = product_depth;
    Eigen::Matrix<S, Eigen::Dynamic, 1, 0, 4096, 1> acc;  // on the stack for up to 4096 rows
    for (Index i0 = 0; i0 < m; i0 += 4096) {
      const Index rows = std::min<Index>(4096, m - i0);
      for (Index p = 0; p < k; p += depth) {
        acc.setZero(rows);
        for (Index j = p; j < std::min(k, p + depth); ++j) {
          const S x = rhs.coeff(j, 0);
          for (Index i = 0; i < rows; ++i) acc[i] = fused_multiply_add(lhs.coeff(i0 + i, j), x, acc[i]);
        }
        for (Index i = 0; i < rows; ++i) dst.coeffRef(i0 + i, 0) += acc[i];
      }
    }
    return;
  }
  if (own_gemm_product(dst, lhs, rhs, false, precision)) return;
  constexpr Index cap = Index(EIGEN_STACK_ALLOCATION_LIMIT / sizeof(S));  // elements per packed panel
  if constexpr (cap < 256) {
    dst.noalias() += lhs * rhs;  // stack scratch disabled by the user: nothing to gain by blocking
  } else {
    const Index kc = std::min<Index>(k, cap / 128);  // 256 floats or 128 doubles deep
    const Index mc = std::min<Index>(m, cap / kc), nc = std::min<Index>(n, cap / kc);
    for (Index j = 0; j < n; j += nc) {
      const Index nb = std::min(nc, n - j);
      for (Index p = 0; p < k; p += kc) {
        const Index kb = std::min(kc, k - p);
        for (Index i = 0; i < m; i += mc) {
          const Index mb = std::min(mc, m - i);
          dst.block(i, j, mb, nb).noalias() += lhs.block(i, p, mb, kb) * rhs.block(p, j, kb, nb);
        }
      }
    }
  }
}

/// dst = lhs * rhs without touching the heap (dst already has the right shape); see gemm_accumulate.
template <class Dst, class Lhs, class Rhs>
void gemm_assign(Eigen::MatrixBase<Dst>& dst, const Eigen::MatrixBase<Lhs>& lhs, const Eigen::MatrixBase<Rhs>& rhs,
                 ProductPrecision precision) {
  if (rhs.cols() > 1 && own_gemm_product(dst, lhs, rhs, true, precision)) return;  // writes every element, no zero-fill
  dst.setZero();
  gemm_accumulate(dst, lhs, rhs, precision);
}
}  // namespace detail
}  // namespace simbelief
