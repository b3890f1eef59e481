// SPDX-License-Identifier: MIT
/// @file
/// @brief Private kernels shared by BasicLinear and BasicMLP: y = act(W x + b) and its backward.
#pragma once
#include <simbelief/core/types.hpp>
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
  y.noalias() = weight * x;
  const Eigen::Map<const Vector<S>> b(bias, weight.rows());
  // One pass per column: bias add and activation fused while the column is hot in cache.
  for (Index j = 0; j < y.cols(); ++j) {
    Eigen::Map<Vector<S>> col(y.col(j).data(), y.rows());
    col += b;
    Eigen::ArrayWrapper<Eigen::Map<Vector<S>>> a(col);
    apply_activation(act, a);
  }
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
    dw.noalias() += dz * x.transpose();
    Eigen::Map<Vector<S>> db(bias_grad, dz.rows());
    db.noalias() += dz.rowwise().sum();
  }
}

}  // namespace simbelief::detail
