// SPDX-License-Identifier: MIT
/// @file
/// @brief Small numerically careful scalar kernels: huber, softplus, sigmoid, log_sum_exp, max_keeping_nan.
#pragma once
#include <algorithm>
#include <cmath>

namespace simbelief {

/// PyTorch smooth_l1 with beta = 1: 0.5 x^2 if |x| < 1 else |x| - 0.5.
template <class S>
S huber(S x) {
  const S a = std::abs(x);
  return a < S(1) ? S(0.5) * x * x : a - S(0.5);
}
/// d huber / dx.
template <class S>
S huber_derivative(S x) {
  return std::abs(x) < S(1) ? x : (x > S(0) ? S(1) : S(-1));
}

template <class S>
S sigmoid(S x) {
  return x >= S(0) ? S(1) / (S(1) + std::exp(-x)) : std::exp(x) / (S(1) + std::exp(x));
}

template <class S>
S softplus(S x) {
  return x > S(20) ? x : std::log1p(std::exp(x));
}

template <class S>
S log_sum_exp(S a, S b) {
  const S m = std::max(a, b);
  return m + std::log(std::exp(a - m) + std::exp(b - m));
}

namespace detail {
/// max(a, b) that lets a NaN through (std::max drops it when it is the second argument): for
/// maxima of statistics, where a NaN must stay visible.
inline double max_keeping_nan(double a, double b) { return (b > a || std::isnan(b)) && !std::isnan(a) ? b : a; }
}  // namespace detail

}  // namespace simbelief
