// SPDX-License-Identifier: MIT
/// @file
/// @brief Private: whether this build can run float products on bfloat16 operands (the precision
/// itself travels with each call's Compute, core/compute.hpp).
#pragma once
#include <simbelief/core/types.hpp>

namespace simbelief::detail {
/// Whether this build can run float products on bfloat16 operands: our own AVX-512 kernel is on
/// (gemm.hpp) and the target has AVX512-BF16 (e.g. -march=native on AMD Zen 4/5 or Intel Sapphire Rapids).
#if defined(__AVX512F__) && defined(__AVX512BF16__) && defined(__AVX512VL__) && !defined(SIMBELIEF_EIGEN_GEMM)
#define SIMBELIEF_DETAIL_BF16_GEMM 1
inline constexpr bool bf16_products_available = true;
#else
inline constexpr bool bf16_products_available = false;
#endif

}  // namespace simbelief::detail
