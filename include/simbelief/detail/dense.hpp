// SPDX-License-Identifier: MIT
/// @file
/// @brief Private kernels shared by BasicLinear and BasicMLP: y = act(W x + b) and its backward.
#pragma once
#include <simbelief/core/types.hpp>
#include <simbelief/detail/activation.hpp>
#include <simbelief/detail/gemm.hpp>
#include <simbelief/detail/lanes.hpp>

namespace simbelief::detail {

template <class S>
using ConstMap = Eigen::Map<const Matrix<S>>;
template <class S>
using MutableMap = Eigen::Map<Matrix<S>>;

/// y = act(W x + b) into a preallocated-on-demand buffer (resized only when the shape changes).
/// Large batches are cut into two column halves (lanes.hpp) that may run on two cores (where
/// `compute` has a lane); the cut is on the product's own block boundary, so the result is the same
/// bits either way.
template <class S, class DX>
void dense_forward(const ConstMap<S>& weight, const S* bias, const Eigen::MatrixBase<DX>& x, Activation act,
                   Matrix<S>& y, const Compute& compute) {
  const ProductPrecision precision = compute.products();
  y.resize(weight.rows(), x.cols());
  const Eigen::Map<const Vector<S>> b(bias, weight.rows());
  // Start from the broadcast bias and accumulate the product: saves the zero-fill Eigen does for
  // `=` and a separate bias pass.
  auto columns = [&](Index first, Index count) {
    auto y_part = y.middleCols(first, count);
    if constexpr (std::is_same_v<S, float>) {
      // Our own kernel starts from the bias and applies ReLU in its stores: y is written once. The
      // same bits as the three passes below (gemm.hpp, own_gemm::Epilogue).
      if (count > 1 &&
          own_gemm_product(y_part, weight, x.middleCols(first, count), true, precision,
                           {.bias = bias, .relu = act == Activation::relu})) {
        if (act != Activation::identity && act != Activation::relu) {
          Eigen::ArrayWrapper<decltype(y_part)> a(y_part);
          apply_activation(act, a);
        }
        return;
      }
    }
    y_part.colwise() = b;
    gemm_accumulate(y_part, weight, x.middleCols(first, count), precision);
    Eigen::ArrayWrapper<decltype(y_part)> a(y_part);
    apply_activation(act, a);
  };
  const Index n = x.cols(), cut = column_cut(n);
  if (cut == 0) {
    columns(0, n);
    return;
  }
  run_halves(compute, double(weight.rows()) * double(weight.cols()) * double(n),
             [&](int half) { half == 0 ? columns(0, cut) : columns(cut, n - cut); });
}

/// Backward of dense_forward. `dz` holds dL/dy on entry and dL/dz (pre-activation) on exit.
/// Accumulates dW += dz x^T and db += sum_cols dz when `weight_grad` is non-null.
template <class S, class DX>
void dense_backward_parameters(Matrix<S>& dz, const Matrix<S>& y, const Eigen::MatrixBase<DX>& x, Activation act,
                               S* weight_grad, S* bias_grad, const Compute& compute) {
  const ProductPrecision precision = compute.products();
  const Index m = dz.rows(), n = dz.cols(), cut = row_cut(m, n);
  // Output rows are independent (both the activation derivative and the weight gradient's sums), so
  // two row halves may run on two cores with the same bits.
  auto rows = [&](Index first, Index count) {
    auto dz_part = dz.middleRows(first, count);
    Eigen::ArrayWrapper<decltype(dz_part)> dza(dz_part);
    multiply_activation_derivative(act, dza, y.middleRows(first, count).array());
    if (weight_grad != nullptr) {
      MutableMap<S> dw(weight_grad, m, x.rows());
      auto dw_part = dw.middleRows(first, count);
      gemm_accumulate(dw_part, dz_part, x.transpose(), precision);
      Eigen::Map<Vector<S>> db(bias_grad, m);
      db.segment(first, count).noalias() += dz_part.rowwise().sum();
    }
  };
  if (cut == 0) {
    rows(0, m);
    return;
  }
  run_halves(compute, double(m) * double(x.rows()) * double(n),
             [&](int half) { half == 0 ? rows(0, cut) : rows(cut, m - cut); });
}

}  // namespace simbelief::detail

namespace simbelief::detail {
/// dx = W^T dz (heap-free; see gemm.hpp), in two column halves on large batches (see dense_forward).
///
/// With `below` (the output of the layer under this one, i.e. this layer's input x = act(.), and its
/// activation `below_act`), also multiplies dx by act'(.) as the layer below's
/// dense_backward_parameters would, inside the product's stores where our own kernel runs (else in a
/// separate pass). Only ReLU and ELU; returns whether it multiplied (if not, the caller does).
template <class S>
bool dense_backward_input(const ConstMap<S>& weight, const Matrix<S>& dz, Matrix<S>& dx, const Compute& compute,
                          const Matrix<S>* below = nullptr, Activation below_act = Activation::identity) {
  const ProductPrecision precision = compute.products();
  dx.resize(weight.cols(), dz.cols());
  const bool gate = below != nullptr && (below_act == Activation::relu || below_act == Activation::elu) &&
                    below->rows() == dx.rows() && below->cols() == dx.cols();
  auto columns = [&](Index first, Index count) {
    auto dx_part = dx.middleCols(first, count);
    if constexpr (std::is_same_v<S, float>) {
      if (gate && count > 1 &&
          own_gemm_product(dx_part, weight.transpose(), dz.middleCols(first, count), true, precision,
                           {.gate = below->data() + first * below->rows(),
                            .gate_ld = below->rows(), .gate_elu = below_act == Activation::elu}))
        return;
    }
    gemm_assign(dx_part, weight.transpose(), dz.middleCols(first, count), precision);
    if (gate) {  // our own kernel does not apply here: the separate pass, same bits
      Eigen::ArrayWrapper<decltype(dx_part)> d(dx_part);
      multiply_activation_derivative(below_act, d, below->middleCols(first, count).array());
    }
  };
  const Index n = dz.cols(), cut = column_cut(n);
  if (cut == 0) {
    columns(0, n);
    return gate;
  }
  run_halves(compute, double(weight.rows()) * double(weight.cols()) * double(n),
             [&](int half) { half == 0 ? columns(0, cut) : columns(cut, n - cut); });
  return gate;
}
}  // namespace simbelief::detail
