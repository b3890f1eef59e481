// SPDX-License-Identifier: MIT
/// @file
/// @brief TanhGaussianPolicy<Net>: a network producing (mean, log_std) and a tanh-squashed sample.
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/detail/module_calls.hpp>
#include <simbelief/distributions/tanh_gaussian.hpp>

namespace simbelief {

/// pi(a|x) = tanh(N(mean(x), diag sigma(x)^2)), with [mean; log_std] = Net(x) (2A outputs) and
/// log_std clamped to [-20, 2] (docs/algorithm.md §1.9). For the reference's init use an MLP with
/// `init = InitScheme::rlkit, last_layer_init = 1e-3`.
/// @tparam Net models Module (e.g. MLP); its input is the observation, its output 2 * action_dim
template <Module Net>
class TanhGaussianPolicy {
 public:
  using Scalar = typename Net::Scalar;
  using S = Scalar;
  struct Config {
    typename Net::Config net{};  ///< the network's own Config (widths, activations, init)
    /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("net", c.net);
    }
  };

  TanhGaussianPolicy(Dims dims, Config config, Rng& rng)
      : config_(config), obs_dim_(dims.obs), act_dim_(dims.act), net_(make_net(dims, config.net, rng)) {}

  /// a ~ pi(.|obs) with the training cache kept for backward.
  const PolicySample<S>& sample(ConstMatrixRef<S> obs, Rng& rng, const Compute& compute = Compute{}) {
    const Matrix<S>& out = net_.forward(obs, compute);
    squash_.sample(out.topRows(act_dim_), out.bottomRows(act_dim_), rng);
    sample_.action = squash_.action();
    sample_.log_prob = squash_.log_prob();
    return sample_;
  }

  /// a ~ pi(.|obs) without touching the training cache (bootstrap targets, acting).
  const PolicySample<S>& sample_detached(ConstMatrixRef<S> obs, Rng& rng, const Compute& compute = Compute{}) {
    const Matrix<S>& out = predict(obs, compute);
    detached_squash_.sample(out.topRows(act_dim_), out.bottomRows(act_dim_), rng);
    detached_.action = detached_squash_.action();
    detached_.log_prob = detached_squash_.log_prob();
    return detached_;
  }

  /// Accumulates parameter gradients from dL/da and dL/dlog_pi of the last `sample`; returns dL/dobs.
  const Matrix<S>& backward(ConstMatrixRef<S> d_action, ConstMatrixRef<S> d_log_prob,
                            const Compute& compute = Compute{}) {
    squash_.backward(d_action, d_log_prob, d_mean_, d_log_std_);
    d_out_.resize(2 * act_dim_, d_mean_.cols());
    d_out_.topRows(act_dim_) = d_mean_;
    d_out_.bottomRows(act_dim_) = d_log_std_;
    return net_.backward(d_out_, compute);
  }

  /// As backward, but computes no dL/dobs (saves the first layer's input product when the
  /// observation carries no gradient, as in plain SAC).
  void backward_parameters(ConstMatrixRef<S> d_action, ConstMatrixRef<S> d_log_prob,
                           const Compute& compute = Compute{}) {
    squash_.backward(d_action, d_log_prob, d_mean_, d_log_std_);
    d_out_.resize(2 * act_dim_, d_mean_.cols());
    d_out_.topRows(act_dim_) = d_mean_;
    d_out_.bottomRows(act_dim_) = d_log_std_;
    detail::backward_parameters_or_backward(net_, d_out_, compute);
  }

  /// Deterministic action tanh(mean(obs)), used in evaluation.
  const Matrix<S>& mean_action(ConstMatrixRef<S> obs, const Compute& compute = Compute{}) {
    const Matrix<S>& out = predict(obs, compute);
    BasicTanhGaussian<S>::deterministic(out.topRows(act_dim_), mean_action_);
    return mean_action_;
  }

  void zero_grad() { net_.zero_grad(); }
  Vector<S>& parameters() { return net_.parameters(); }
  Vector<S>& gradients() { return net_.gradients(); }
  Index action_dim() const { return act_dim_; }
  Index observation_dim() const { return obs_dim_; }
  Net& net() noexcept { return net_; }
  const Net& net() const noexcept { return net_; }
  const Config& config() const noexcept { return config_; }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("parameters", net_.parameters());
  }

 private:
  static Net make_net(Dims dims, typename Net::Config net_config, Rng& rng) {
    detail::require(dims.obs > 0, "TanhGaussianPolicy", "dims.obs", "must be > 0", dims.obs);
    detail::require(dims.act > 0, "TanhGaussianPolicy", "dims.act", "must be > 0", dims.act);
    return Net(dims.obs, 2 * dims.act, std::move(net_config), rng);
  }
  const Matrix<S>& predict(ConstMatrixRef<S> obs, const Compute& compute) {
    return detail::predict_or_forward(net_, obs, compute);
  }

  Config config_;
  Index obs_dim_, act_dim_;
  Net net_;
  BasicTanhGaussian<S> squash_, detached_squash_;
  PolicySample<S> sample_, detached_;
  Matrix<S> d_mean_, d_log_std_, d_out_, mean_action_;
};

}  // namespace simbelief
