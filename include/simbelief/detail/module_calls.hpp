// SPDX-License-Identifier: MIT
/// @file
/// @brief Private: calls of a Module's optional capabilities (core/concepts.hpp), with the plain
/// call where a module lacks them, so that every component falls back the same way.
#pragma once
#include <simbelief/core/compute.hpp>

namespace simbelief::detail {

/// m.predict(x, compute) where the module has it (inference without touching the training cache),
/// else m.forward(x, compute).
template <class M, class X>
decltype(auto) predict_or_forward(M& m, const X& x, const Compute& compute) {
  if constexpr (requires { m.predict(x, compute); }) return m.predict(x, compute);
  else return m.forward(x, compute);
}

/// m.backward_parameters(dy, compute) where the module has it (parameter gradients only), else
/// m.backward(dy, compute).
template <class M, class D>
void backward_parameters_or_backward(M& m, const D& dy, const Compute& compute) {
  if constexpr (requires { m.backward_parameters(dy, compute); }) m.backward_parameters(dy, compute);
  else m.backward(dy, compute);
}

}  // namespace simbelief::detail
