// SPDX-License-Identifier: MIT
/// @file
/// @brief Activation enum with in-place application and derivatives expressed through the output.
#pragma once
#include <simbelief/core/types.hpp>

#include <string_view>

namespace simbelief {

/// Elementwise activations. Every derivative below is written in terms of the activation's
/// *output* y, so modules cache only post-activation values.
enum class Activation { identity, relu, elu, tanh, sigmoid };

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

/// dy <- dy * act'(x), where `y` = act(x) is the cached output. Both must be contiguous
/// (plain matrices or arrays of them).
/// relu: 1[y > 0]; elu: 1 if y > 0 else y + 1; tanh: 1 - y^2; sigmoid: y (1 - y).
template <class DerivedD, class DerivedY>
void multiply_activation_derivative(Activation a, Eigen::ArrayBase<DerivedD>& dy, const Eigen::ArrayBase<DerivedY>& y) {
  using S = typename DerivedD::Scalar;
  switch (a) {
    case Activation::identity: break;
    // Plain loops over contiguous storage: the compiler vectorises them into masked blends.
    case Activation::relu: {
      S* d = dy.derived().data();
      const S* o = y.derived().data();
      for (Index i = 0; i < dy.size(); ++i) d[i] = o[i] > S(0) ? d[i] : S(0);
      break;
    }
    case Activation::elu: {
      S* d = dy.derived().data();
      const S* o = y.derived().data();
      for (Index i = 0; i < dy.size(); ++i) d[i] = o[i] > S(0) ? d[i] : d[i] * (o[i] + S(1));
      break;
    }
    case Activation::tanh: dy = dy * (S(1) - y.square()); break;
    case Activation::sigmoid: dy = dy * y * (S(1) - y); break;
  }
}

}  // namespace simbelief
