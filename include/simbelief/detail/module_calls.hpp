// SPDX-License-Identifier: MIT
/// @file
/// @brief Private: calls of a Module's optional capabilities (core/concepts.hpp), with the plain
/// call where a module lacks them, so that every component falls back the same way.
#pragma once

namespace simbelief::detail {

/// m.predict(x) where the module has it (inference without touching the training cache), else m.forward(x).
template <class M, class X>
decltype(auto) predict_or_forward(M& m, const X& x) {
  if constexpr (requires { m.predict(x); }) return m.predict(x);
  else return m.forward(x);
}

/// m.backward_parameters(dy) where the module has it (parameter gradients only), else m.backward(dy).
template <class M, class D>
void backward_parameters_or_backward(M& m, const D& dy) {
  if constexpr (requires { m.backward_parameters(dy); }) m.backward_parameters(dy);
  else m.backward(dy);
}

}  // namespace simbelief::detail
