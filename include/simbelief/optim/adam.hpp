// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicAdam<S>: Adam with PyTorch's update rule and coupled (L2) weight decay.
#pragma once
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/detail/exact_sqrt.hpp>

#include <cmath>
#include <cstdint>

namespace simbelief {

/// Adam hyperparameters (PyTorch defaults). Declared at namespace scope so `= {}` defaults work in
/// non-template classes.
struct AdamConfig {
  double lr = 3e-4;            ///< learning rate, > 0 (the reference's encoder/invdyn/g rate)
  double beta1 = 0.9;          ///< first-moment decay, in [0, 1)
  double beta2 = 0.999;        ///< second-moment decay, in [0, 1)
  double eps = 1e-8;           ///< added to sqrt(v_hat), > 0
  double weight_decay = 0.0;   ///< coupled L2 (g += wd * theta, PyTorch Adam, not AdamW), >= 0
  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, AdamConfig>
  friend void describe(V& v, Self& c) {
    v("lr", c.lr);
    v("beta1", c.beta1);
    v("beta2", c.beta2);
    v("eps", c.eps);
    v("weight_decay", c.weight_decay);
  }
};

/// Adam (Kingma & Ba, 2015) exactly as torch.optim.Adam computes it:
/// m <- b1 m + (1-b1) g;  v <- b2 v + (1-b2) g^2;  theta <- theta - lr/(1-b1^t) * m / (sqrt(v)/sqrt(1-b2^t) + eps).
/// @code{.bib} @inproceedings{kingma2015adam, title={Adam: A Method for Stochastic Optimization}, year={2015}} @endcode
/// @tparam S float or double
/// @throws ConfigError on an invalid AdamConfig
template <class S>
class BasicAdam {
 public:
  using Scalar = S;
  using Config = AdamConfig;

  BasicAdam() = default;
  BasicAdam(Index num_parameters, AdamConfig config) : config_(config) {
    constexpr const char* where = "Adam::Config";
    detail::require(detail::finite_positive(config.lr), where, "lr", "must be finite and > 0", config.lr);
    detail::require(config.beta1 >= 0 && config.beta1 < 1, where, "beta1", "must be in [0, 1)", config.beta1);
    detail::require(config.beta2 >= 0 && config.beta2 < 1, where, "beta2", "must be in [0, 1)", config.beta2);
    detail::require(detail::finite_positive(config.eps), where, "eps", "must be finite and > 0", config.eps);
    detail::require(config.weight_decay >= 0 && std::isfinite(config.weight_decay), where, "weight_decay",
                    "must be finite and >= 0", config.weight_decay);
    m_ = Vector<S>::Zero(num_parameters);
    v_ = Vector<S>::Zero(num_parameters);
  }

  /// One Adam step on `parameters` with `gradients` (same size as at construction). No allocation.
  void step(Vector<S>& parameters, const Vector<S>& gradients) {
    SIMBELIEF_ASSERT(parameters.size() == m_.size() && gradients.size() == m_.size(), "Adam: size mismatch");
    ++steps_;
    const S b1 = S(config_.beta1), b2 = S(config_.beta2);
    const double bias1 = 1.0 - std::pow(config_.beta1, double(steps_));
    const double bias2 = 1.0 - std::pow(config_.beta2, double(steps_));
    const S step_size = S(config_.lr * lr_scale_ / bias1);
    const S inv_sqrt_bias2 = S(1.0 / std::sqrt(bias2));
    const S eps = S(config_.eps);
    const S wd = S(config_.weight_decay);
    // Whole-array expressions so Eigen vectorises each pass (the sqrt correctly rounded, exact_sqrt.hpp).
    if (wd != S(0)) {
      m_.array() += (S(1) - b1) * (gradients.array() + wd * parameters.array() - m_.array());
      v_.array() = b2 * v_.array() + (S(1) - b2) * (gradients.array() + wd * parameters.array()).square();
    } else {
      m_.array() += (S(1) - b1) * (gradients.array() - m_.array());
      v_.array() = b2 * v_.array() + (S(1) - b2) * gradients.array().square();
    }
    parameters.array() -= step_size * m_.array() / (detail::exact_sqrt(v_.array()) * inv_sqrt_bias2 + eps);
  }

  const AdamConfig& config() const noexcept { return config_; }
  std::int64_t steps() const noexcept { return steps_; }

  /// Multiplies `lr` by `scale` (finite, > 0) from the next step on: the hook for a learning-rate
  /// schedule. Not stored by serialize(): a schedule sets it again from its own clock on resume.
  void set_lr_scale(double scale) {
    detail::require(detail::finite_positive(scale), "Adam", "lr_scale", "must be finite and > 0", scale);
    lr_scale_ = scale;
  }
  double lr_scale() const noexcept { return lr_scale_; }
  const Vector<S>& first_moment() const noexcept { return m_; }
  const Vector<S>& second_moment() const noexcept { return v_; }

  /// Largest step count a checkpoint may hold: beyond 2^53 a double no longer counts steps exactly
  /// (and the bias corrections are 1 long before), so larger values can only come from a bad file.
  static constexpr std::int64_t max_steps = std::int64_t(1) << 53;

  template <class Archive>
  void serialize(Archive& ar) {
    std::int64_t steps = steps_;  // checked before anything is kept
    ar("steps", steps);
    if (steps < 0 || steps > max_steps)
      throw SerializationError("Adam: step count " + std::to_string(steps) + " is outside [0, 2^53]");
    ar("m", m_);
    ar("v", v_);
    steps_ = steps;
  }

 private:
  AdamConfig config_{};
  Vector<S> m_, v_;
  std::int64_t steps_ = 0;
  double lr_scale_ = 1.0;
};

using Adam = BasicAdam<float>;
using Adamd = BasicAdam<double>;

}  // namespace simbelief
