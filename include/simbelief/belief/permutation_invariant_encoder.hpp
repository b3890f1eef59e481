// SPDX-License-Identifier: MIT
/// @file
/// @brief PermutationInvariantEncoder<Net>: PEARL's context encoder (Rakelly et al., 2019, Sec. 4.1,
/// eq. 3; docs/baselines.md, "PEARL"): one factor per context transition, multiplied per task.
#pragma once
#include <simbelief/core/compute.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/math.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/detail/module_calls.hpp>
#include <simbelief/distributions/product_of_gaussians.hpp>
#include <simbelief/nn/init.hpp>
#include <simbelief/nn/mlp.hpp>

#include <cmath>

namespace simbelief {

/// The posterior q(z | c_1..c_N) = prod_n N(mu_n, var_n) over a task's context transitions c_n,
/// with (mu_n, var_n) = (first K, softplus of the last K) outputs of `Net` on c_n alone, so that the
/// posterior does not depend on the order of the context (PEARL's information-bottleneck encoder).
/// The product has no prior factor; a task without context has the prior N(0, I).
///
/// infer() caches for backward(), which maps dL/dmean and dL/dvariance of the products back into the
/// net's parameter gradients (accumulated). posterior() is the same value without caches, for
/// acting. No allocation after the first call at a given shape.
/// @code{.bib} @inproceedings{rakelly2019pearl, title={Efficient Off-Policy Meta-Reinforcement Learning via Probabilistic Context Variables}, booktitle={ICML}, year={2019}} @endcode
/// @tparam Net models Module: c (d_c) -> 2K (PEARL: MLP [200, 200, 200], rlkit init)
/// @throws ConfigError on a non-positive dimension or an invalid Config
template <Module Net = MLP>
class PermutationInvariantEncoder {
 public:
  using Scalar = typename Net::Scalar;
  using S = Scalar;
  struct Config {
    typename Net::Config net = default_net();  ///< the per-transition net (PEARL: [200, 200, 200], rlkit init)
    Index latent_dim = 5;                      ///< K (PEARL: latent_size 5)
    double min_variance = 1e-7;                ///< each factor's variance is clamped to at least this
    /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("net", c.net);
      v("latent_dim", c.latent_dim);
      v("min_variance", c.min_variance);
    }
  };

  /// @param context_dim d_c, the width of one context transition (PEARL: [o, a, r], or with o')
  PermutationInvariantEncoder(Index context_dim, Config config, Rng& rng)
      : config_(validated(context_dim, std::move(config))),
        net_(context_dim, 2 * config_.latent_dim, config_.net, rng) {}

  /// The posteriors of `groups` tasks from their context, d_c x (groups * N), task g in columns
  /// g*N .. g*N+N-1: mean() and variance() become K x groups. Caches for backward().
  void infer(ConstMatrixRef<S> context, Index groups, const Compute& compute = Compute{}) {
    check(context, groups);
    groups_ = groups;
    const Matrix<S>& out = net_.forward(context, compute);
    factors(out);
    product_of_gaussians<S>(factor_mean_, factor_variance_, groups, mean_, variance_, S(config_.min_variance));
  }

  /// As infer(), without caches (acting); results in mean() and variance() all the same.
  void posterior(ConstMatrixRef<S> context, Index groups, const Compute& compute = Compute{}) {
    check(context, groups);
    const Matrix<S>& out = detail::predict_or_forward(net_, context, compute);
    factors(out);
    product_of_gaussians<S>(factor_mean_, factor_variance_, groups, mean_, variance_, S(config_.min_variance));
  }

  /// The prior N(0, I) for `groups` tasks without context.
  void prior(Index groups) {
    mean_.setZero(config_.latent_dim, groups);
    variance_.setOnes(config_.latent_dim, groups);
  }

  /// Accumulates the net's parameter gradients of a loss with dL/dmean and dL/dvariance (K x groups)
  /// at the last infer().
  void backward(ConstMatrixRef<S> d_mean, ConstMatrixRef<S> d_variance, const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(d_mean.rows() == config_.latent_dim && d_mean.cols() == groups_ && d_variance.cols() == groups_,
                     "PermutationInvariantEncoder::backward: K x groups of the last infer()");
    product_of_gaussians_backward<S>(factor_mean_, factor_variance_, mean_, variance_, d_mean, d_variance,
                                     d_factor_mean_, d_factor_variance_, S(config_.min_variance));
    const Index K = config_.latent_dim;
    d_out_.resize(2 * K, factor_mean_.cols());
    d_out_.topRows(K) = d_factor_mean_;
    // d softplus(x) / dx = sigmoid(x)
    d_out_.bottomRows(K) = d_factor_variance_.cwiseProduct(raw_variance_.unaryExpr([](S x) { return sigmoid(x); }));
    detail::backward_parameters_or_backward(net_, d_out_, compute);
  }

  const Matrix<S>& mean() const noexcept { return mean_; }          ///< K x groups
  const Matrix<S>& variance() const noexcept { return variance_; }  ///< K x groups
  Index latent_dim() const noexcept { return config_.latent_dim; }
  Index context_dim() const noexcept { return net_.input_dim(); }
  Net& net() noexcept { return net_; }
  const Net& net() const noexcept { return net_; }
  Vector<S>& parameters() { return net_.parameters(); }
  Vector<S>& gradients() { return net_.gradients(); }
  void zero_grad() { net_.zero_grad(); }
  const Config& config() const noexcept { return config_; }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("net", net_.parameters());
  }

 private:
  static typename Net::Config default_net() {
    typename Net::Config c{};
    if constexpr (requires { c.hidden = {200, 200, 200}; c.init = InitScheme::rlkit; }) {
      c.hidden = {200, 200, 200};
      c.init = InitScheme::rlkit;
    }
    return c;
  }
  static Config validated(Index context_dim, Config c) {
    detail::require(context_dim > 0, "PermutationInvariantEncoder", "context_dim", "must be > 0", context_dim);
    constexpr const char* where = "PermutationInvariantEncoder::Config";
    detail::require(c.latent_dim > 0, where, "latent_dim", "must be > 0", c.latent_dim);
    detail::require(std::isfinite(c.min_variance) && c.min_variance > 0, where, "min_variance",
                    "must be finite and > 0", c.min_variance);
    return c;
  }
  void check([[maybe_unused]] ConstMatrixRef<S> context, [[maybe_unused]] Index groups) const {
    SIMBELIEF_ASSERT(groups > 0 && context.rows() == net_.input_dim() && context.cols() % groups == 0 &&
                         context.cols() > 0,
                     "PermutationInvariantEncoder: context d_c x (groups * N), N >= 1");
  }
  void factors(const Matrix<S>& out) {
    const Index K = config_.latent_dim;
    factor_mean_ = out.topRows(K);
    raw_variance_ = out.bottomRows(K);
    factor_variance_ = raw_variance_.unaryExpr([](S x) { return softplus(x); });
  }

  Config config_;
  Net net_;
  Index groups_ = 0;
  Matrix<S> factor_mean_, raw_variance_, factor_variance_, mean_, variance_;
  Matrix<S> d_factor_mean_, d_factor_variance_, d_out_;
};

}  // namespace simbelief
