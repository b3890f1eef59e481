// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicGaussianMixtureBelief<S>: the mixture of the specific belief b_r and the latent
/// belief b_l that the policy and critics see (paper eq. 7; docs/algorithm.md §2, §3.5, D1), with the optional
/// distribution offset (paper eq. 9).
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/nn/mlp.hpp>

#include <algorithm>
#include <array>
#include <cmath>

namespace simbelief {

/// Where the distribution offset (delta_mu, delta_var) is applied.
enum class OffsetMode {
  none,     ///< the released code ("ablation without offset"): the offset net is trained but unused
  outside,  ///< mu_mix + delta_mu, log(v_mix + delta_var): the latest commented variant in the code
  inside,   ///< both components shifted (mu + delta_mu, v + delta_var) before moment matching
};

/// Names of the offset modes in configs (core/describe.hpp).
constexpr std::array<EnumName<OffsetMode>, 3> enum_names(OffsetMode) {
  return {{
      EnumName<OffsetMode>{OffsetMode::none, "none"},
      EnumName<OffsetMode>{OffsetMode::outside, "outside"},
      EnumName<OffsetMode>{OffsetMode::inside, "inside"},
  }};
}

/// The belief the agent conditions on: per latent dimension, the first two moments of the mixture
/// w_r N(mu_r, v_r) + w_l N(mu_l, v_l),
///   mu = w_r mu_r + w_l mu_l,  v = max(1e-6, w_r (v_r + mu_r^2) + w_l (v_l + mu_l^2) - mu^2),
/// fed as (mu, clamp(log v, -20, 2)). With an offset mode the offset network (128 -> 64 -> 64 ReLU,
/// heads delta_mu and delta_var = max(raw, 1e-6), docs/algorithm.md §1.3) reads the GRU state h and shifts the
/// mixture; the critic loss then trains it through `backward` (paper eq. 9). Independently of the
/// mode, `offset_loss_and_gradients` is the reference's L_off = mean KL(N(dmu, dvar) || b_r).
/// @code{.bib} @inproceedings{zhang2025simbelief, title={Learning Task Belief Similarity with Latent Dynamics for Meta-Reinforcement Learning}, booktitle={ICLR}, year={2025}} @endcode
/// @tparam S float or double
/// @throws ConfigError on negative or all-zero weights or invalid dimensions
template <class S>
class BasicGaussianMixtureBelief {
 public:
  using Scalar = S;
  struct Config {
    double weight_specific = 0.5;  ///< w_r (normalised with w_l), >= 0
    double weight_latent = 0.5;    ///< w_l, >= 0 (w_r = 1, w_l = 0 is the latent-off ablation)
    OffsetMode offset = OffsetMode::none;  ///< none = the released code
    std::vector<Index> offset_hidden{64, 64};  ///< offset trunk widths (reference 64, 64)
    double min_variance = 1e-6;    ///< floor of the mixture variance and of delta_var
    double min_log_variance = -20; ///< clamp of the fed log-variance
    double max_log_variance = 2;
    /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("weight_specific", c.weight_specific);
      v("weight_latent", c.weight_latent);
      v("offset", c.offset);
      v("offset_hidden", c.offset_hidden);
      v("min_variance", c.min_variance);
      v("min_log_variance", c.min_log_variance);
      v("max_log_variance", c.max_log_variance);
    }
  };

  /// @param latent_dim K; @param hidden_dim the GRU width read by the offset network
  BasicGaussianMixtureBelief(Index latent_dim, Index hidden_dim, Config config, Rng& rng)
      : config_(validated(std::move(config), latent_dim, hidden_dim)), k_(latent_dim),
        offset_net_(hidden_dim, 2 * latent_dim, {.hidden = config_.offset_hidden}, rng) {
    const double total = config_.weight_specific + config_.weight_latent;
    w_r_ = S(config_.weight_specific / total);
    w_l_ = S(config_.weight_latent / total);
  }

  /// Mixture moments (K x N) from b_r, b_l and, with an offset mode, the GRU states h (H x N).
  /// Caches what `backward` needs (including the offset network's forward).
  void combine(ConstMatrixRef<S> mu_r, ConstMatrixRef<S> lv_r, ConstMatrixRef<S> mu_l, ConstMatrixRef<S> lv_l,
               ConstMatrixRef<S> h, const Compute& compute = Compute{}) {
    store(mu_r, lv_r, mu_l, lv_l);
    if (config_.offset != OffsetMode::none) offset_from(offset_net_.forward(h, compute));
    evaluate();
  }
  /// As combine, without caching for backward (acting, targets).
  void predict(ConstMatrixRef<S> mu_r, ConstMatrixRef<S> lv_r, ConstMatrixRef<S> mu_l, ConstMatrixRef<S> lv_l,
               ConstMatrixRef<S> h, const Compute& compute = Compute{}) {
    store(mu_r, lv_r, mu_l, lv_l);
    if (config_.offset != OffsetMode::none) offset_from(offset_net_.predict(h, compute));
    evaluate();
  }
  const Matrix<S>& mean() const noexcept { return mu_; }
  const Matrix<S>& log_variance() const noexcept { return lv_; }

  /// Given dL/dmean and dL/dlog_variance of the last `combine`, writes the partials for both
  /// beliefs (d_mu_r() ...) and, with an offset mode, accumulates the offset network's gradients.
  void backward(ConstMatrixRef<S> d_mean, ConstMatrixRef<S> d_log_variance, const Compute& compute = Compute{}) {
    const Index n = mu_r_.size();
    d_mu_r_.resize(k_, mu_r_.cols());
    d_lv_r_.resize(k_, mu_r_.cols());
    d_mu_l_.resize(k_, mu_r_.cols());
    d_lv_l_.resize(k_, mu_r_.cols());
    d_offset_.setZero(2 * k_, mu_r_.cols());
    const bool inside = config_.offset == OffsetMode::inside, outside = config_.offset == OffsetMode::outside;
    const S min_var = S(config_.min_variance);
    for (Index i = 0; i < n; ++i) {
      const Index row = i % k_, col = i / k_;
      const S dm = dmu_.size() ? dmu_.data()[i] : S(0), dv = dvar_.size() ? dvar_.data()[i] : S(0);
      const S vr = std::exp(lv_r_.data()[i]), vl = std::exp(lv_l_.data()[i]);
      const S ar = mu_r_.data()[i] + (inside ? dm : S(0)), al = mu_l_.data()[i] + (inside ? dm : S(0));
      const S sr = vr + (inside ? dv : S(0)), sl = vl + (inside ? dv : S(0));
      const S m = mixture_mean(ar, al);
      const S raw = mixture_raw_variance(ar, sr, al, sl, m);
      const S v = std::max(min_var, raw);
      const S v_out = outside ? v + dv : v;
      const S log_v = std::log(v_out);
      const bool clamped = log_v < S(config_.min_log_variance) || log_v > S(config_.max_log_variance);
      const S g_vout = clamped ? S(0) : d_log_variance.data()[i] / v_out;
      const S g_m = d_mean.data()[i];
      const S g_raw = raw < min_var ? S(0) : g_vout;
      // d raw / d a_c = 2 w_c (a_c - m); d raw / d s_c = w_c.
      const S g_ar = w_r_ * g_m + S(2) * w_r_ * g_raw * (ar - m), g_al = w_l_ * g_m + S(2) * w_l_ * g_raw * (al - m);
      const S g_sr = w_r_ * g_raw, g_sl = w_l_ * g_raw;
      d_mu_r_.data()[i] = g_ar;
      d_mu_l_.data()[i] = g_al;
      d_lv_r_.data()[i] = g_sr * vr;
      d_lv_l_.data()[i] = g_sl * vl;
      S g_dm = 0, g_dv = 0;
      if (outside) {
        g_dm = g_m;
        g_dv = g_vout;
      } else if (inside) {
        g_dm = g_ar + g_al;
        g_dv = g_sr + g_sl;
      }
      d_offset_(row, col) = g_dm;
      d_offset_(k_ + row, col) = dvar_active_.size() && dvar_active_.data()[i] ? g_dv : S(0);
    }
    if (config_.offset != OffsetMode::none) offset_net_.backward(d_offset_, compute);
  }
  const Matrix<S>& d_mu_r() const noexcept { return d_mu_r_; }
  const Matrix<S>& d_lv_r() const noexcept { return d_lv_r_; }
  const Matrix<S>& d_mu_l() const noexcept { return d_mu_l_; }
  const Matrix<S>& d_lv_l() const noexcept { return d_lv_l_; }

  /// The reference's offset regulariser L_off = mean over rows and K of KL(N(dmu, dvar) || b_r),
  /// log dvar clamped to [-20, 2], b_r constant (docs/algorithm.md §3.5). Accumulates the offset network's
  /// gradients; returns the loss.
  double offset_loss_and_gradients(ConstMatrixRef<S> h, ConstMatrixRef<S> mu_r, ConstMatrixRef<S> lv_r,
                                   const Compute& compute = Compute{}) {
    offset_from(offset_net_.forward(h, compute));
    const Index n = dmu_.size();
    d_offset_.setZero(2 * k_, dmu_.cols());
    double loss = 0;
    const S scale = S(1) / S(n);
    for (Index i = 0; i < n; ++i) {
      const Index row = i % k_, col = i / k_;
      const S raw_log = std::log(dvar_.data()[i]);
      const S ld = std::clamp(raw_log, S(-20), S(2));
      const S dm = dmu_.data()[i] - mu_r.data()[i];
      const S inv_vr = std::exp(-lv_r.data()[i]);
      const S ratio = std::exp(ld - lv_r.data()[i]);
      loss += double(S(0.5) * (lv_r.data()[i] - ld - S(1) + ratio + dm * dm * inv_vr));
      d_offset_(row, col) = scale * dm * inv_vr;
      const S g_ld = scale * S(0.5) * (ratio - S(1));
      const bool pass = raw_log >= S(-20) && raw_log <= S(2) && dvar_active_.data()[i];
      d_offset_(k_ + row, col) = pass ? g_ld / dvar_.data()[i] : S(0);
    }
    offset_net_.backward(d_offset_, compute);
    return loss / double(n);
  }

  /// The offset network (trained by L_off, and by L_Q through `backward` when an offset mode is on).
  BasicMLP<S>& offset_network() noexcept { return offset_net_; }
  const BasicMLP<S>& offset_network() const noexcept { return offset_net_; }
  const Matrix<S>& offset_mean() const noexcept { return dmu_; }
  const Matrix<S>& offset_variance() const noexcept { return dvar_; }
  const Config& config() const noexcept { return config_; }
  Index latent_dim() const noexcept { return k_; }

  std::size_t num_parameter_blocks() const { return 1; }
  Vector<S>& parameters(std::size_t) { return offset_net_.parameters(); }
  Vector<S>& gradients(std::size_t) { return offset_net_.gradients(); }
  void zero_grad() { offset_net_.zero_grad(); }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("offset_network", offset_net_);
  }

 private:
  static Config validated(Config c, Index latent_dim, Index hidden_dim) {
    constexpr const char* where = "GaussianMixtureBelief::Config";
    detail::require(latent_dim > 0, "GaussianMixtureBelief", "latent_dim", "must be > 0", latent_dim);
    detail::require(hidden_dim > 0, "GaussianMixtureBelief", "hidden_dim", "must be > 0", hidden_dim);
    detail::require(c.weight_specific >= 0 && std::isfinite(c.weight_specific), where, "weight_specific",
                    "must be finite and >= 0", c.weight_specific);
    detail::require(c.weight_latent >= 0 && std::isfinite(c.weight_latent), where, "weight_latent",
                    "must be finite and >= 0", c.weight_latent);
    detail::require(c.weight_specific + c.weight_latent > 0, where, "weight_latent",
                    "must make weight_specific + weight_latent > 0", c.weight_latent);
    detail::require(detail::finite_positive(c.min_variance), where, "min_variance", "must be finite and > 0",
                    c.min_variance);
    detail::require(c.min_log_variance < c.max_log_variance, where, "max_log_variance",
                    "must exceed min_log_variance", c.max_log_variance);
    return c;
  }
  void store(ConstMatrixRef<S> mu_r, ConstMatrixRef<S> lv_r, ConstMatrixRef<S> mu_l, ConstMatrixRef<S> lv_l) {
    mu_r_ = mu_r;
    lv_r_ = lv_r;
    mu_l_ = mu_l;
    lv_l_ = lv_l;
  }
  void offset_from(const Matrix<S>& out) {
    dmu_ = out.topRows(k_);
    dvar_.resize(k_, out.cols());
    dvar_active_.resize(k_, out.cols());
    for (Index i = 0; i < dvar_.size(); ++i) {
      const S raw = out.bottomRows(k_)(i % k_, i / k_);
      dvar_active_.data()[i] = raw > S(config_.min_variance);
      dvar_.data()[i] = std::max(raw, S(config_.min_variance));
    }
  }
  // The moments with every rounding spelled out (std::fma), so that no compiler's contraction choice
  // changes them and an exported policy (export/policy_export.hpp) reproduces them bit for bit.
  S mixture_mean(S ar, S al) const { return std::fma(w_r_, ar, w_l_ * al); }
  S mixture_raw_variance(S ar, S sr, S al, S sl, S m) const {
    return std::fma(-m, m, std::fma(w_r_, std::fma(ar, ar, sr), w_l_ * std::fma(al, al, sl)));
  }
  void evaluate() {
    const bool inside = config_.offset == OffsetMode::inside, outside = config_.offset == OffsetMode::outside;
    if (config_.offset == OffsetMode::none) {
      dmu_.resize(0, 0);
      dvar_.resize(0, 0);
    }
    mu_.resize(k_, mu_r_.cols());
    lv_.resize(k_, mu_r_.cols());
    const S min_var = S(config_.min_variance);
    for (Index i = 0; i < mu_.size(); ++i) {
      const S dm = dmu_.size() ? dmu_.data()[i] : S(0), dv = dvar_.size() ? dvar_.data()[i] : S(0);
      const S ar = mu_r_.data()[i] + (inside ? dm : S(0)), al = mu_l_.data()[i] + (inside ? dm : S(0));
      const S sr = std::exp(lv_r_.data()[i]) + (inside ? dv : S(0)), sl = std::exp(lv_l_.data()[i]) + (inside ? dv : S(0));
      const S m = mixture_mean(ar, al);
      const S v = std::max(min_var, mixture_raw_variance(ar, sr, al, sl, m));
      mu_.data()[i] = outside ? m + dm : m;
      lv_.data()[i] = std::clamp(std::log(outside ? v + dv : v), S(config_.min_log_variance), S(config_.max_log_variance));
    }
  }

  Config config_;
  Index k_;
  S w_r_ = S(0.5), w_l_ = S(0.5);
  BasicMLP<S> offset_net_;
  Matrix<S> mu_r_, lv_r_, mu_l_, lv_l_, mu_, lv_, dmu_, dvar_;
  Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic> dvar_active_;
  Matrix<S> d_mu_r_, d_lv_r_, d_mu_l_, d_lv_l_, d_offset_;
};

using GaussianMixtureBelief = BasicGaussianMixtureBelief<float>;
using GaussianMixtureBeliefd = BasicGaussianMixtureBelief<double>;
static_assert(ParameterBlocks<GaussianMixtureBelief>);

}  // namespace simbelief
