// SPDX-License-Identifier: MIT
/// @file
/// @brief Two-component Gaussian mixture reduced to its first two moments (docs/algorithm.md §2, paper eq. 7).
#pragma once
#include <simbelief/core/types.hpp>

#include <algorithm>
#include <cmath>

namespace simbelief {

/// Bounds used by the moment-matched mixture.
template <class S>
struct MixtureBounds {
  S min_variance = S(1e-6);   ///< v_mix is floored here before the log
  S min_log_variance = S(-20);
  S max_log_variance = S(2);
};

/// Per dimension, with v = exp(logvar):
///   mu = w1 mu1 + w2 mu2,  v = max(min_var, w1 (v1 + mu1^2) + w2 (v2 + mu2^2) - mu^2),
///   logvar = clamp(log v, min_lv, max_lv).
/// Inputs and outputs are K x B. This is how the reference feeds the mixture of b_r and b_l to the
/// policy and critics (as mean and log-variance, not as a sample).
template <class S>
void moment_match_mixture(S w1, ConstMatrixRef<S> mu1, ConstMatrixRef<S> lv1, S w2, ConstMatrixRef<S> mu2,
                          ConstMatrixRef<S> lv2, Matrix<S>& mu, Matrix<S>& lv, MixtureBounds<S> bounds = {}) {
  mu.resize(mu1.rows(), mu1.cols());
  lv.resize(mu1.rows(), mu1.cols());
  for (Index i = 0; i < mu1.size(); ++i) {
    const S m1 = mu1.data()[i], m2 = mu2.data()[i];
    const S m = w1 * m1 + w2 * m2;
    const S second = w1 * (std::exp(lv1.data()[i]) + m1 * m1) + w2 * (std::exp(lv2.data()[i]) + m2 * m2);
    const S v = std::max(bounds.min_variance, second - m * m);
    mu.data()[i] = m;
    lv.data()[i] = std::clamp(std::log(v), bounds.min_log_variance, bounds.max_log_variance);
  }
}

/// Backward of moment_match_mixture: given dL/dmu and dL/dlogvar of the mixture, *writes* the
/// partials for both components. The floor and the clamp pass no gradient where they are active.
template <class S>
void moment_match_mixture_backward(S w1, ConstMatrixRef<S> mu1, ConstMatrixRef<S> lv1, S w2, ConstMatrixRef<S> mu2,
                                   ConstMatrixRef<S> lv2, ConstMatrixRef<S> d_mu, ConstMatrixRef<S> d_lv,
                                   Matrix<S>& d_mu1, Matrix<S>& d_lv1, Matrix<S>& d_mu2, Matrix<S>& d_lv2,
                                   MixtureBounds<S> bounds = {}) {
  const Index k = mu1.rows(), b = mu1.cols();
  d_mu1.resize(k, b);
  d_lv1.resize(k, b);
  d_mu2.resize(k, b);
  d_lv2.resize(k, b);
  for (Index i = 0; i < mu1.size(); ++i) {
    const S m1 = mu1.data()[i], m2 = mu2.data()[i];
    const S v1 = std::exp(lv1.data()[i]), v2 = std::exp(lv2.data()[i]);
    const S m = w1 * m1 + w2 * m2;
    const S raw = w1 * (v1 + m1 * m1) + w2 * (v2 + m2 * m2) - m * m;
    const S v = std::max(bounds.min_variance, raw);
    const S log_v = std::log(v);
    const bool clamp_active = log_v < bounds.min_log_variance || log_v > bounds.max_log_variance;
    const S d_raw = (clamp_active || raw < bounds.min_variance) ? S(0) : d_lv.data()[i] / v;
    const S dm = d_mu.data()[i];
    // d raw/d mu_c = 2 w_c mu_c - 2 mu w_c = 2 w_c (mu_c - mu); d raw/d lv_c = w_c v_c.
    d_mu1.data()[i] = w1 * dm + d_raw * S(2) * w1 * (m1 - m);
    d_mu2.data()[i] = w2 * dm + d_raw * S(2) * w2 * (m2 - m);
    d_lv1.data()[i] = d_raw * w1 * v1;
    d_lv2.data()[i] = d_raw * w2 * v2;
  }
}

}  // namespace simbelief
