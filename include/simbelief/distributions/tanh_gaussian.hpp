// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicTanhGaussian<S>: tanh-squashed reparameterised Gaussian with its log-det correction.
#pragma once
#include <simbelief/core/random.hpp>
#include <simbelief/core/types.hpp>

#include <cmath>
#include <numbers>

namespace simbelief {

/// a = tanh(u), u = mean + sigma * eps, sigma = exp(clamp(log_std, -20, 2)), with
/// log pi(a) = sum_d [log N(u_d; mean_d, sigma_d) - log(1 - tanh(u_d)^2 + 1e-6)]
/// (Haarnoja et al. 2018, appendix C; the 1e-6 inside the log is the reference's, rlkit's).
/// Holds only buffers (no parameters); no allocation after the first call on a given shape.
/// @tparam S float or double
template <class S>
class BasicTanhGaussian {
 public:
  using Scalar = S;
  static constexpr S log_std_min = S(-20);
  static constexpr S log_std_max = S(2);
  static constexpr S log_det_epsilon = S(1e-6);

  /// Draws eps ~ N(0, I) and evaluates.
  void sample(ConstMatrixRef<S> mean, ConstMatrixRef<S> raw_log_std, Rng& rng) {
    eps_.resize(mean.rows(), mean.cols());
    fill_standard_normal(eps_, rng);
    evaluate_cached_noise(mean, raw_log_std);
  }

  /// Evaluates with caller-supplied noise (tests and exact replays).
  void evaluate(ConstMatrixRef<S> mean, ConstMatrixRef<S> raw_log_std, ConstMatrixRef<S> eps) {
    eps_.resize(eps.rows(), eps.cols());
    eps_ = eps;
    evaluate_cached_noise(mean, raw_log_std);
  }

  const Matrix<S>& action() const noexcept { return action_; }
  const Matrix<S>& log_prob() const noexcept { return log_prob_; }  ///< 1 x B
  const Matrix<S>& pre_tanh() const noexcept { return u_; }
  const Matrix<S>& noise() const noexcept { return eps_; }

  /// Given dL/da (A x B) and dL/dlog_pi (1 x B), writes dL/dmean and dL/draw_log_std (zero where
  /// the clamp is active, as torch.clamp's gradient).
  void backward(ConstMatrixRef<S> d_action, ConstMatrixRef<S> d_log_prob, Matrix<S>& d_mean, Matrix<S>& d_raw_log_std) const {
    const Index a = action_.rows(), b = action_.cols();
    d_mean.resize(a, b);
    d_raw_log_std.resize(a, b);
    for (Index j = 0; j < b; ++j) {
      const S dlp = d_log_prob(0, j);
      for (Index i = 0; i < a; ++i) {
        const S y = action_(i, j);
        const S one_minus = S(1) - y * y;
        // d(-log(1 - tanh(u)^2 + eps))/du = 2 y (1 - y^2) / (1 - y^2 + eps)
        const S du = d_action(i, j) * one_minus + dlp * S(2) * y * one_minus / (one_minus + log_det_epsilon);
        d_mean(i, j) = du;
        // The Gaussian term contributes -1 to dlogpi/dlog_std (u - mean = sigma eps is reparameterised).
        const S dls = du * std_(i, j) * eps_(i, j) - dlp;
        d_raw_log_std(i, j) = in_range_(i, j) ? dls : S(0);
      }
    }
  }

  /// Deterministic action tanh(mean) with the reference's guards: NaN/Inf -> 0 first, then entries
  /// that are exactly 0 become 1e-6.
  static void deterministic(ConstMatrixRef<S> mean, Matrix<S>& out) {
    out.resize(mean.rows(), mean.cols());
    for (Index i = 0; i < mean.size(); ++i) {
      const S m = mean.data()[i];
      S y = std::isfinite(m) ? std::tanh(m) : (std::isnan(m) ? S(0) : (m > 0 ? S(1) : S(-1)));
      if (y == S(0)) y = S(1e-6);
      out.data()[i] = y;
    }
  }

 private:
  void evaluate_cached_noise(ConstMatrixRef<S> mean, ConstMatrixRef<S> raw_log_std) {
    const Index a = mean.rows(), b = mean.cols();
    const S half_log_2pi = S(0.5 * std::log(2.0 * std::numbers::pi));
    u_.resize(a, b);
    action_.resize(a, b);
    std_.resize(a, b);
    in_range_.resize(a, b);
    log_prob_.resize(1, b);
    for (Index j = 0; j < b; ++j) {
      S lp = 0;
      for (Index i = 0; i < a; ++i) {
        const S raw = raw_log_std(i, j);
        const S ls = std::min(std::max(raw, log_std_min), log_std_max);
        in_range_(i, j) = raw >= log_std_min && raw <= log_std_max;
        const S sigma = std::exp(ls);
        const S e = eps_(i, j);
        const S u = mean(i, j) + sigma * e;
        const S y = std::tanh(u);
        u_(i, j) = u;
        action_(i, j) = y;
        std_(i, j) = sigma;
        lp += S(-0.5) * e * e - ls - half_log_2pi - std::log(S(1) - y * y + log_det_epsilon);
      }
      log_prob_(0, j) = lp;
    }
  }

  Matrix<S> eps_, u_, action_, std_, log_prob_;
  Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic> in_range_;
};

using TanhGaussian = BasicTanhGaussian<float>;
using TanhGaussiand = BasicTanhGaussian<double>;

}  // namespace simbelief
