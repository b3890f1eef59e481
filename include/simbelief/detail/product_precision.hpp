// SPDX-License-Identifier: MIT
/// @file
/// @brief Private: the precision of the float products run on this thread (ProductPrecision),
/// set for a scope by the trainer and carried onto the second lane with each job (lanes.hpp).
#pragma once
#include <simbelief/core/types.hpp>

#include <utility>

namespace simbelief::detail {
/// Whether this build can run float products on bfloat16 operands: our own AVX-512 kernel is on
/// (gemm.hpp) and the target has AVX512-BF16 (e.g. -march=native on AMD Zen 4/5 or Intel Sapphire Rapids).
#if defined(__AVX512F__) && defined(__AVX512BF16__) && defined(__AVX512VL__) && !defined(SIMBELIEF_EIGEN_GEMM)
#define SIMBELIEF_DETAIL_BF16_GEMM 1
inline constexpr bool bf16_products_available = true;
#else
inline constexpr bool bf16_products_available = false;
#endif

/// The precision of the float products that this thread runs (float32 unless a scope says otherwise).
inline ProductPrecision& thread_product_precision() noexcept {
  thread_local ProductPrecision precision = ProductPrecision::float32;
  return precision;
}

/// Sets this thread's product precision for the scope's lifetime.
class ProductPrecisionScope {
 public:
  explicit ProductPrecisionScope(ProductPrecision precision) noexcept
      : previous_(std::exchange(thread_product_precision(), precision)) {}
  ~ProductPrecisionScope() { thread_product_precision() = previous_; }
  ProductPrecisionScope(const ProductPrecisionScope&) = delete;
  ProductPrecisionScope& operator=(const ProductPrecisionScope&) = delete;

 private:
  ProductPrecision previous_;
};
}  // namespace simbelief::detail
