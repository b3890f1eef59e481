// SPDX-License-Identifier: MIT
/// @file
/// @brief Diagonal Gaussians as pure elementwise functions: sampling, log-prob, entropy, KL, W2.
///
/// Parameters are matrices with one distribution per column (K x B). Functions that return a
/// per-element quantity write a K x B matrix; the caller chooses the reduction (the reference sums KL
/// over dimensions in the ELBO and averages it in the belief regulariser). Every value function has
/// a `_backward` partner that maps dL/d(output) to dL/d(parameters).
#pragma once
#include <simbelief/core/random.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/detail/exact_sqrt.hpp>

#include <cmath>
#include <numbers>

namespace simbelief {

/// z = mu + exp(0.5 logvar) * eps, eps ~ N(0, I) written to `eps` (reparameterised sample).
template <class S>
void sample_diagonal_gaussian(ConstMatrixRef<S> mean, ConstMatrixRef<S> logvar, Rng& rng, Matrix<S>& eps,
                              Matrix<S>& z) {
  eps.resize(mean.rows(), mean.cols());
  fill_standard_normal(eps, rng);
  z.resize(mean.rows(), mean.cols());
  z.array() = mean.array() + (S(0.5) * logvar.array()).exp() * eps.array();
}

/// z = mu + std * eps, eps ~ N(0, I) written to `eps`, for a precomputed std = exp(0.5 logvar): the
/// bits of sample_diagonal_gaussian when std holds the same exponentials.
template <class S>
void sample_diagonal_gaussian_from_std(ConstMatrixRef<S> mean, ConstMatrixRef<S> std, Rng& rng, Matrix<S>& eps,
                                       Matrix<S>& z) {
  eps.resize(mean.rows(), mean.cols());
  fill_standard_normal(eps, rng);
  z.resize(mean.rows(), mean.cols());
  z.array() = mean.array() + std.array() * eps.array();
}

/// Elementwise log N(x; mu, sigma^2) with sigma = exp(log_std).
template <class S>
void log_prob_diagonal_gaussian(ConstMatrixRef<S> x, ConstMatrixRef<S> mean, ConstMatrixRef<S> log_std, Matrix<S>& out) {
  const S half_log_2pi = S(0.5 * std::log(2.0 * std::numbers::pi));
  out.resize(x.rows(), x.cols());
  out.array() = S(-0.5) * ((x.array() - mean.array()) * (-log_std.array()).exp()).square() - log_std.array() - half_log_2pi;
}

/// Elementwise differential entropy 0.5 + 0.5 log(2 pi) + log_std.
template <class S>
void entropy_diagonal_gaussian(ConstMatrixRef<S> log_std, Matrix<S>& out) {
  const S c = S(0.5 + 0.5 * std::log(2.0 * std::numbers::pi));
  out.resize(log_std.rows(), log_std.cols());
  out.array() = log_std.array() + c;
}

/// Elementwise KL(N(mu_p, e^{lv_p}) || N(mu_q, e^{lv_q})) per dimension, parameterised by
/// log-variances: 0.5 [lv_q - lv_p - 1 + e^{lv_p - lv_q} + (mu_p - mu_q)^2 e^{-lv_q}].
template <class S>
void kl_diagonal_gaussian(ConstMatrixRef<S> mu_p, ConstMatrixRef<S> lv_p, ConstMatrixRef<S> mu_q,
                          ConstMatrixRef<S> lv_q, Matrix<S>& out) {
  out.resize(mu_p.rows(), mu_p.cols());
  out.array() = S(0.5) * (lv_q.array() - lv_p.array() - S(1) + (lv_p.array() - lv_q.array()).exp() +
                          (mu_p.array() - mu_q.array()).square() * (-lv_q.array()).exp());
}

/// Backward of kl_diagonal_gaussian: given dL/dKL (elementwise), *writes* the four partials.
template <class S>
void kl_diagonal_gaussian_backward(ConstMatrixRef<S> mu_p, ConstMatrixRef<S> lv_p, ConstMatrixRef<S> mu_q,
                                   ConstMatrixRef<S> lv_q, ConstMatrixRef<S> d_kl, Matrix<S>& d_mu_p,
                                   Matrix<S>& d_lv_p, Matrix<S>& d_mu_q, Matrix<S>& d_lv_q) {
  const Index k = mu_p.rows(), b = mu_p.cols();
  d_mu_p.resize(k, b);
  d_lv_p.resize(k, b);
  d_mu_q.resize(k, b);
  d_lv_q.resize(k, b);
  // ratio = e^{lv_p - lv_q}; scaled_diff = (mu_p - mu_q) e^{-lv_q}.
  d_mu_p.array() = d_kl.array() * (mu_p.array() - mu_q.array()) * (-lv_q.array()).exp();
  d_mu_q = -d_mu_p;
  d_lv_p.array() = d_kl.array() * S(0.5) * ((lv_p.array() - lv_q.array()).exp() - S(1));
  d_lv_q.array() = d_kl.array() * S(0.5) *
                   (S(1) - (lv_p.array() - lv_q.array()).exp() -
                    (mu_p.array() - mu_q.array()).square() * (-lv_q.array()).exp());
}

/// The p-side half of kl_diagonal_gaussian_backward (d_mu_p, d_lv_p; the same expressions, so the
/// same bits), for a q that is a constant (L_KL's b_r read from the buffer).
template <class S>
void kl_diagonal_gaussian_backward_first(ConstMatrixRef<S> mu_p, ConstMatrixRef<S> lv_p, ConstMatrixRef<S> mu_q,
                                         ConstMatrixRef<S> lv_q, ConstMatrixRef<S> d_kl, Matrix<S>& d_mu_p,
                                         Matrix<S>& d_lv_p) {
  d_mu_p.resize(mu_p.rows(), mu_p.cols());
  d_lv_p.resize(mu_p.rows(), mu_p.cols());
  d_mu_p.array() = d_kl.array() * (mu_p.array() - mu_q.array()) * (-lv_q.array()).exp();
  d_lv_p.array() = d_kl.array() * S(0.5) * ((lv_p.array() - lv_q.array()).exp() - S(1));
}

/// The reference's per-dimension 1-D Wasserstein-2 distance sqrt(dmu^2 + dsigma^2) (docs/algorithm.md §3.3, D3),
/// elementwise on K x B means and standard deviations.
template <class S>
void wasserstein2_per_dimension(ConstMatrixRef<S> mu1, ConstMatrixRef<S> std1, ConstMatrixRef<S> mu2,
                                ConstMatrixRef<S> std2, Matrix<S>& out) {
  out.resize(mu1.rows(), mu1.cols());
  out.array() = detail::exact_sqrt((mu1 - mu2).array().square() + (std1 - std2).array().square());
}

/// Closed-form W2 between diagonal Gaussians, per column: sqrt(||dmu||^2 + ||dsigma||^2) (1 x B).
template <class S>
void wasserstein2_diagonal(ConstMatrixRef<S> mu1, ConstMatrixRef<S> std1, ConstMatrixRef<S> mu2,
                           ConstMatrixRef<S> std2, Matrix<S>& out) {
  out.resize(1, mu1.cols());
  out = detail::exact_sqrt(((mu1 - mu2).array().square() + (std1 - std2).array().square()).colwise().sum()).matrix();
}

/// Backward of either W2 form. `w` is the forward output (K x B per-dimension, or 1 x B diagonal),
/// `d_w` its gradient of the same shape. Where w = 0 the (sub)gradient 0 is used. Writes d_mu1 and
/// d_std1; the partials for (mu2, std2) are their negatives.
template <class S>
void wasserstein2_backward(ConstMatrixRef<S> mu1, ConstMatrixRef<S> std1, ConstMatrixRef<S> mu2,
                           ConstMatrixRef<S> std2, ConstMatrixRef<S> w, ConstMatrixRef<S> d_w, Matrix<S>& d_mu1,
                           Matrix<S>& d_std1) {
  d_mu1.resize(mu1.rows(), mu1.cols());
  d_std1.resize(mu1.rows(), mu1.cols());
  for (Index j = 0; j < mu1.cols(); ++j)
    for (Index i = 0; i < mu1.rows(); ++i) {
      const Index wi = w.rows() == 1 ? 0 : i;
      const S wv = w(wi, j);
      const S scale = wv > S(0) ? d_w(wi, j) / wv : S(0);
      d_mu1(i, j) = scale * (mu1(i, j) - mu2(i, j));
      d_std1(i, j) = scale * (std1(i, j) - std2(i, j));
    }
}

/// Elementwise Gaussian negative log-likelihood without the constant, as the reference's latent
/// transition loss (docs/algorithm.md §3.2): 0.5 ((mean - target) / std)^2 + log std.
template <class S>
void gaussian_nll(ConstMatrixRef<S> mean, ConstMatrixRef<S> std, ConstMatrixRef<S> target, Matrix<S>& out) {
  out.resize(mean.rows(), mean.cols());
  out.array() = S(0.5) * ((mean - target).array() / std.array()).square() + std.array().log();
}

/// Backward of gaussian_nll: writes dL/dmean, dL/dstd and dL/dtarget (= -dL/dmean).
template <class S>
void gaussian_nll_backward(ConstMatrixRef<S> mean, ConstMatrixRef<S> std, ConstMatrixRef<S> target,
                           ConstMatrixRef<S> d_out, Matrix<S>& d_mean, Matrix<S>& d_std, Matrix<S>& d_target) {
  d_mean.resize(mean.rows(), mean.cols());
  d_std.resize(mean.rows(), mean.cols());
  d_mean.array() = d_out.array() * (mean - target).array() / std.array().square();
  d_std.array() = d_out.array() * (S(1) / std.array() - (mean - target).array().square() / std.array().cube());
  d_target = -d_mean;
}

/// The reference's bounded standard deviation head: lo + (hi - lo) * sigmoid(raw), in (lo, hi)
/// (docs/algorithm.md §1.5: lo = 1e-4, hi = 10).
template <class S>
S bounded_std(S raw, S lo = S(1e-4), S hi = S(10)) {
  const S s = raw >= S(0) ? S(1) / (S(1) + std::exp(-raw)) : std::exp(raw) / (S(1) + std::exp(raw));
  return lo + (hi - lo) * s;
}

}  // namespace simbelief
