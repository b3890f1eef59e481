// SPDX-License-Identifier: MIT
/// @file
/// @brief Operations on flat parameter / gradient vectors: Polyak soft_update and gradient clipping.
#pragma once
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>

#include <algorithm>
#include <cmath>

namespace simbelief {

/// Polyak averaging theta' <- (1 - tau) theta' + tau theta (tau = 1 copies).
template <class S>
void soft_update(Vector<S>& target, const Vector<S>& source, S tau) {
  SIMBELIEF_ASSERT(target.size() == source.size(), "soft_update: size mismatch");
  target = (S(1) - tau) * target + tau * source;
}

/// Clamps every element of `gradients` to [-limit, limit] (torch clip_grad_value_).
template <class S>
void clip_by_value(Vector<S>& gradients, S limit) {
  gradients = gradients.cwiseMax(-limit).cwiseMin(limit);
}

/// Rescales `gradients` so its L2 norm is at most max_norm (torch clip_grad_norm_: scale
/// max_norm / (norm + 1e-6) when that is below 1). Returns the norm before clipping.
template <class S>
S clip_by_global_norm(Vector<S>& gradients, S max_norm) {
  const S norm = gradients.norm();
  const S coefficient = max_norm / (norm + S(1e-6));
  if (coefficient < S(1)) gradients *= coefficient;
  return norm;
}

}  // namespace simbelief
