// SPDX-License-Identifier: MIT
/// @file
/// @brief Basic types: Index, Rng, Matrix<S>, Vector<S>, ConstMatrixRef<S>, Dims, ProductPrecision.
///
/// Layout rule used everywhere in simbelief: **one sample per column**. A batch of B observations of
/// dimension d is a d x B matrix; a row vector of B values (rewards, log-probs) is a 1 x B matrix.
#pragma once
#include <simbelief/core/describe.hpp>

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <random>

namespace simbelief {

using Index = Eigen::Index;
/// The only source of randomness. Passed by reference; nothing in the library seeds itself.
using Rng = std::mt19937_64;

template <class S>
using Matrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
template <class S>
using Vector = Eigen::Matrix<S, Eigen::Dynamic, 1>;
template <class S>
using RowVector = Eigen::Matrix<S, 1, Eigen::Dynamic>;
template <class S>
using ConstMatrixRef = Eigen::Ref<const Matrix<S>>;
template <class S>
using MatrixRef = Eigen::Ref<Matrix<S>>;

/// Dimensions supplied by a parent component to its children.
struct Dims {
  Index obs = 0;  ///< observation (network input) dimension
  Index act = 0;  ///< action dimension
};

/// Precision of the dense products (the layers' matrix products) inside training updates.
enum class ProductPrecision {
  float32,   ///< float operands and sums: the reference code's arithmetic (default)
  bfloat16,  ///< operands rounded to bfloat16 (8 significant bits), sums in float, as mixed-precision
             ///< training does: up to 1.7x the product throughput on CPUs with AVX512-BF16 (bench_mlp).
             ///< Weights, gradients, optimizer state and every element-wise pass stay float, and so do
             ///< products of one column or fewer than 4 rows (acting, the critics' 1-row heads).
};

/// Names of the product precisions in configs (core/describe.hpp).
constexpr std::array<EnumName<ProductPrecision>, 2> enum_names(ProductPrecision) {
  return {{
      EnumName<ProductPrecision>{ProductPrecision::float32, "float32"},
      EnumName<ProductPrecision>{ProductPrecision::bfloat16, "bfloat16"},
  }};
}

}  // namespace simbelief
