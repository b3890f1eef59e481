// SPDX-License-Identifier: MIT
/// @file
/// @brief Private kernels shared by BasicLinear and BasicMLP: y = act(W x + b) and its backward.
#pragma once
#include <simbelief/core/types.hpp>
#include <simbelief/detail/gemm.hpp>
#include <simbelief/nn/activation.hpp>

namespace simbelief::detail {

template <class S>
using ConstMap = Eigen::Map<const Matrix<S>>;
template <class S>
using MutableMap = Eigen::Map<Matrix<S>>;

/// y = act(W x + b) into a preallocated-on-demand buffer (resized only when the shape changes).
template <class S, class DX>
void dense_forward(const ConstMap<S>& weight, const S* bias, const Eigen::MatrixBase<DX>& x, Activation act,
                   Matrix<S>& y) {
  y.resize(weight.rows(), x.cols());
  const Eigen::Map<const Vector<S>> b(bias, weight.rows());
  // Start from the broadcast bias and accumulate the product: saves the zero-fill Eigen does for
  // `=` and a separate bias pass.
  y.colwise() = b;
  gemm_accumulate(y, weight, x);
  Eigen::ArrayWrapper<Matrix<S>> a(y);
  apply_activation(act, a);
}

/// Backward of dense_forward. `dz` holds dL/dy on entry and dL/dz (pre-activation) on exit.
/// Accumulates dW += dz x^T and db += sum_cols dz when `weight_grad` is non-null.
template <class S, class DX>
void dense_backward_parameters(Matrix<S>& dz, const Matrix<S>& y, const Eigen::MatrixBase<DX>& x, Activation act,
                               S* weight_grad, S* bias_grad) {
  Eigen::ArrayWrapper<Matrix<S>> dza(dz);
  multiply_activation_derivative(act, dza, y.array());
  if (weight_grad != nullptr) {
    MutableMap<S> dw(weight_grad, dz.rows(), x.rows());
    gemm_accumulate(dw, dz, x.transpose());
    Eigen::Map<Vector<S>> db(bias_grad, dz.rows());
    db.noalias() += dz.rowwise().sum();
  }
}

}  // namespace simbelief::detail

namespace simbelief::detail {
/// dx = W^T dz (heap-free; see gemm.hpp).
template <class S>
void dense_backward_input(const ConstMap<S>& weight, const Matrix<S>& dz, Matrix<S>& dx) {
  dx.resize(weight.cols(), dz.cols());
  gemm_assign(dx, weight.transpose(), dz);
}
}  // namespace simbelief::detail
