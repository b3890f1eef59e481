// SPDX-License-Identifier: MIT
/// @file
/// @brief Activation enum with in-place application and derivatives expressed through the output.
///
/// Included as nn/activation.hpp (the public spelling); it lives here, below nn/, because the
/// private layer kernels (detail/dense.hpp) apply activations and detail/ depends only on core/.
#pragma once
#include <simbelief/core/describe.hpp>
#include <simbelief/core/types.hpp>

#include <array>
#include <string_view>

namespace simbelief {

/// Elementwise activations. Every derivative below is written in terms of the activation's
/// *output* y, so modules cache only post-activation values.
enum class Activation { identity, relu, elu, tanh, sigmoid };

/// Names of the activations in configs (core/describe.hpp).
constexpr std::array<EnumName<Activation>, 5> enum_names(Activation) {
  return {{
      EnumName<Activation>{Activation::identity, "identity"},
      EnumName<Activation>{Activation::relu, "relu"},
      EnumName<Activation>{Activation::elu, "elu"},
      EnumName<Activation>{Activation::tanh, "tanh"},
      EnumName<Activation>{Activation::sigmoid, "sigmoid"},
  }};
}

/// Human-readable name, used in error messages and config dumps.
constexpr std::string_view activation_name(Activation a) {
  switch (a) {
    case Activation::identity: return "identity";
    case Activation::relu: return "relu";
    case Activation::elu: return "elu";
    case Activation::tanh: return "tanh";
    case Activation::sigmoid: return "sigmoid";
  }
  return "?";
}

/// y <- act(y), in place.
template <class Derived>
void apply_activation(Activation a, Eigen::ArrayBase<Derived>& y) {
  using S = typename Derived::Scalar;
  switch (a) {
    case Activation::identity: break;
    case Activation::relu: y = y.max(S(0)); break;
    // max(y, 0) + exp(min(y, 0)) - 1 equals ELU exactly and vectorises (Eigen 3.4's select does not).
    case Activation::elu: y = y.max(S(0)) + (y.min(S(0)).exp() - S(1)); break;  // alpha = 1
    case Activation::tanh: y = y.tanh(); break;
    case Activation::sigmoid: y = S(1) / (S(1) + (-y).exp()); break;
  }
}

namespace detail {
/// d <- f(d, o) elementwise over two column-major arrays of equal shape whose columns are contiguous
/// (plain matrices, their column or row blocks, maps): one tight loop per column, or one over
/// everything when both are fully contiguous. The compiler vectorises the loops into masked blends.
template <class DerivedD, class DerivedY, class F>
void zip_columns(Eigen::ArrayBase<DerivedD>& dy, const Eigen::ArrayBase<DerivedY>& y, F f) {
  static_assert(int(DerivedD::InnerStrideAtCompileTime) == 1 && int(DerivedY::InnerStrideAtCompileTime) == 1,
                "zip_columns needs contiguous columns");
  static_assert(!(int(DerivedD::Flags) & Eigen::RowMajorBit) || DerivedD::RowsAtCompileTime == 1,
                "zip_columns needs column-major storage");
  using S = typename DerivedD::Scalar;
  auto& d_expr = dy.derived();
  const auto& y_expr = y.derived();
  eigen_assert(d_expr.rows() == y_expr.rows() && d_expr.cols() == y_expr.cols());
  const Index rows = d_expr.rows(), cols = d_expr.cols();
  S* d = d_expr.data();
  const S* o = y_expr.data();
  const Index d_stride = cols > 1 ? d_expr.outerStride() : rows, o_stride = cols > 1 ? y_expr.outerStride() : rows;
  if (d_stride == rows && o_stride == rows) {
    for (Index i = 0; i < rows * cols; ++i) d[i] = f(d[i], o[i]);
    return;
  }
  for (Index j = 0; j < cols; ++j, d += d_stride, o += o_stride)
    for (Index i = 0; i < rows; ++i) d[i] = f(d[i], o[i]);
}
}  // namespace detail

/// dy <- dy * act'(x), where `y` = act(x) is the cached output. Column-major with contiguous
/// columns (plain matrices, column or row blocks of them: the kernels cut weight gradients by rows).
/// relu: 1[y > 0]; elu: 1 if y > 0 else y + 1; tanh: 1 - y^2; sigmoid: y (1 - y).
template <class DerivedD, class DerivedY>
void multiply_activation_derivative(Activation a, Eigen::ArrayBase<DerivedD>& dy, const Eigen::ArrayBase<DerivedY>& y) {
  using S = typename DerivedD::Scalar;
  switch (a) {
    case Activation::identity: break;
    case Activation::relu: detail::zip_columns(dy, y, [](S d, S o) { return o > S(0) ? d : S(0); }); break;
    case Activation::elu: detail::zip_columns(dy, y, [](S d, S o) { return o > S(0) ? d : d * (o + S(1)); }); break;
    case Activation::tanh: dy = dy * (S(1) - y.square()); break;
    case Activation::sigmoid: dy = dy * y * (S(1) - y); break;
  }
}

}  // namespace simbelief
