// SPDX-License-Identifier: MIT
/// @file
/// @brief The product of diagonal Gaussian factors, group by group, and its backward pass: PEARL's
/// posterior over a task from its context transitions (Rakelly et al., 2019, Sec. 4.1).
#pragma once
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>

#include <algorithm>

namespace simbelief {

/// For each of `groups` groups of N = cols / groups factors N(mu_n, var_n) (columns g*N .. g*N+N-1
/// of `means` and `variances`, K x (groups*N)), the normalised product
///   var = 1 / sum_n (1 / max(var_n, min_variance)),  mean = var * sum_n mu_n / max(var_n, min_variance),
/// written as K x groups. No prior factor is included (PEARL's code multiplies the context factors
/// only). No allocation once `mean` and `variance` have their shape.
template <class S>
void product_of_gaussians(ConstMatrixRef<S> means, ConstMatrixRef<S> variances, Index groups, Matrix<S>& mean,
                          Matrix<S>& variance, S min_variance = S(1e-7)) {
  SIMBELIEF_ASSERT(groups > 0 && means.cols() % groups == 0 && means.rows() == variances.rows() &&
                       means.cols() == variances.cols(),
                   "product_of_gaussians: means and variances K x (groups * N)");
  const Index K = means.rows(), N = means.cols() / groups;
  mean.resize(K, groups);
  variance.resize(K, groups);
  for (Index g = 0; g < groups; ++g)
    for (Index k = 0; k < K; ++k) {
      S precision = 0, weighted = 0;
      for (Index n = g * N; n < (g + 1) * N; ++n) {
        const S p = S(1) / std::max(variances(k, n), min_variance);
        precision += p;
        weighted += means(k, n) * p;
      }
      variance(k, g) = S(1) / precision;
      mean(k, g) = weighted / precision;
    }
}

/// The gradients of a loss with respect to each factor's mean and variance, given dL/dmean and
/// dL/dvariance of the product (K x groups) and the product itself (from product_of_gaussians):
///   dL/dmu_n  = dL/dmean * var p_n,
///   dL/dvar_n = (dL/dvar * var^2 p_n^2 + dL/dmean * var p_n^2 (mean - mu_n))  where var_n > min_variance, else 0,
/// with p_n = 1 / max(var_n, min_variance). Written to d_means and d_variances (K x groups*N).
template <class S>
void product_of_gaussians_backward(ConstMatrixRef<S> means, ConstMatrixRef<S> variances, ConstMatrixRef<S> mean,
                                   ConstMatrixRef<S> variance, ConstMatrixRef<S> d_mean, ConstMatrixRef<S> d_variance,
                                   Matrix<S>& d_means, Matrix<S>& d_variances, S min_variance = S(1e-7)) {
  const Index K = means.rows(), groups = mean.cols(), N = means.cols() / groups;
  SIMBELIEF_ASSERT(mean.rows() == K && d_mean.rows() == K && d_mean.cols() == groups &&
                       d_variance.cols() == groups && means.cols() == groups * N,
                   "product_of_gaussians_backward: shapes of the forward pass");
  d_means.resize(K, means.cols());
  d_variances.resize(K, means.cols());
  for (Index g = 0; g < groups; ++g)
    for (Index k = 0; k < K; ++k) {
      const S v = variance(k, g), m = mean(k, g), gm = d_mean(k, g), gv = d_variance(k, g);
      for (Index n = g * N; n < (g + 1) * N; ++n) {
        const bool clamped = !(variances(k, n) > min_variance);
        const S p = S(1) / std::max(variances(k, n), min_variance);
        d_means(k, n) = gm * v * p;
        d_variances(k, n) = clamped ? S(0) : (gv * v * v + gm * v * (m - means(k, n))) * p * p;
      }
    }
}

}  // namespace simbelief
