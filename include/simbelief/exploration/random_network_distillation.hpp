// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicRandomNetworkDistillation<S>: HyperX's hyper-state novelty bonus (docs/baselines.md,
/// "HyperX"), a fixed random prior network and a predictor trained to imitate it.
#pragma once
#include <simbelief/core/compute.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/nn/activation.hpp>
#include <simbelief/nn/linear.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/optim/adam.hpp>

#include <cmath>
#include <utility>
#include <vector>

namespace simbelief {

/// Random network distillation (Burda et al., 2019) on the hyper-state (s, b), as HyperX computes it:
/// - the prior f_bar is never trained: ReLU(Linear(d_s -> E) s) and ReLU(Linear(d_b -> E) b),
///   concatenated, then an MLP (ReLU hidden layers, linear output of width `output_dim`); torch's
///   default initialisation, then every weight and bias multiplied by `prior_weight_scale`;
/// - the predictor f: an MLP on [s; b] with the same hidden widths and output, torch's default
///   initialisation, trained by Adam;
/// - bonus(s, b) = (1/D) sum_k (f_bar(s, b)_k - f(s, b)_k)^2 per column (D = output_dim);
/// - update(s, b): one Adam step on the mean over the batch and the D outputs of that square error,
///   through the predictor only.
/// No allocation after the first call at a given batch size.
/// @code{.bib} @inproceedings{burda2019rnd, title={Exploration by Random Network Distillation}, booktitle={ICLR}, year={2019}} @endcode
/// @tparam S float or double
/// @throws ConfigError on a non-positive dimension or an invalid Config
template <class S>
class BasicRandomNetworkDistillation {
 public:
  using Scalar = S;
  struct Config {
    Index embedding = 64;                 ///< width of each prior input embedder (HyperX: 64)
    std::vector<Index> hidden{256, 256};  ///< hidden widths of the prior trunk and the predictor (rnd_prior_net_layers)
    Index output_dim = 128;               ///< D (rnd_output_dim)
    double prior_weight_scale = 10.0;     ///< the prior's weights and biases times this (rnd_init_weight_scale)
    AdamConfig optimizer{.lr = 1e-4};     ///< the predictor's (rnd_lr)
    /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("embedding", c.embedding);
      v("hidden", c.hidden);
      v("output_dim", c.output_dim);
      v("prior_weight_scale", c.prior_weight_scale);
      v("optimizer", c.optimizer);
    }
  };

  /// The prior's state embedder, its belief embedder and its trunk are drawn from `rng` in that
  /// order, then the predictor.
  BasicRandomNetworkDistillation(Index state_dim, Index belief_dim, Config config, Rng& rng)
      : config_(validated(state_dim, belief_dim, std::move(config))),
        state_dim_(state_dim),
        belief_dim_(belief_dim),
        embed_state_(state_dim, config_.embedding, {.activation = Activation::relu}, rng),
        embed_belief_(belief_dim, config_.embedding, {.activation = Activation::relu}, rng),
        trunk_(2 * config_.embedding, config_.output_dim, {.hidden = config_.hidden}, rng),
        predictor_(state_dim + belief_dim, config_.output_dim, {.hidden = config_.hidden}, rng),
        optimizer_(predictor_.parameters().size(), config_.optimizer) {
    const S scale = S(config_.prior_weight_scale);
    embed_state_.parameters() *= scale;
    embed_belief_.parameters() *= scale;
    trunk_.parameters() *= scale;
  }

  /// The bonus of each column of (state d_s x N, belief d_b x N): 1 x N.
  const Matrix<S>& bonus(ConstMatrixRef<S> state, ConstMatrixRef<S> belief, const Compute& compute = Compute{}) {
    const Matrix<S>& target = prior(state, belief, compute);
    stack(state, belief);
    diff_ = target - predictor_.predict(stacked_, compute);
    bonus_ = diff_.array().square().colwise().sum().matrix() / S(config_.output_dim);
    return bonus_;
  }

  /// The predictor's loss on the batch, mean over columns and outputs of the square error; sets
  /// (not accumulates) the predictor's gradients. The prior gets none.
  double loss_and_gradients(ConstMatrixRef<S> state, ConstMatrixRef<S> belief, const Compute& compute = Compute{}) {
    const Matrix<S>& target = prior(state, belief, compute);
    stack(state, belief);
    diff_ = target - predictor_.forward(stacked_, compute);
    const S n = S(diff_.size());
    const double loss = double(diff_.squaredNorm()) / double(n);
    diff_ *= S(-2) / n;  // dL/df
    predictor_.zero_grad();
    predictor_.backward_parameters(diff_, compute);
    return loss;
  }

  /// One Adam step of the predictor on the batch; returns the loss before the step.
  double update(ConstMatrixRef<S> state, ConstMatrixRef<S> belief, const Compute& compute = Compute{}) {
    const double loss = loss_and_gradients(state, belief, compute);
    optimizer_.step(predictor_.parameters(), predictor_.gradients());
    return loss;
  }

  /// The prior's output for the batch (D x N), valid until the next call.
  const Matrix<S>& prior(ConstMatrixRef<S> state, ConstMatrixRef<S> belief, const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(state.rows() == state_dim_ && belief.rows() == belief_dim_ && state.cols() == belief.cols(),
                     "RandomNetworkDistillation: state d_s x N and belief d_b x N");
    embedded_.resize(2 * config_.embedding, state.cols());
    embedded_.topRows(config_.embedding) = embed_state_.predict(state, compute);
    embedded_.bottomRows(config_.embedding) = embed_belief_.predict(belief, compute);
    return trunk_.predict(embedded_, compute);
  }

  BasicMLP<S>& predictor() noexcept { return predictor_; }
  const BasicLinear<S>& prior_state_embedding() const noexcept { return embed_state_; }
  const BasicLinear<S>& prior_belief_embedding() const noexcept { return embed_belief_; }
  const BasicMLP<S>& prior_trunk() const noexcept { return trunk_; }
  BasicLinear<S>& prior_state_embedding() noexcept { return embed_state_; }
  BasicLinear<S>& prior_belief_embedding() noexcept { return embed_belief_; }
  BasicMLP<S>& prior_trunk() noexcept { return trunk_; }
  const Config& config() const noexcept { return config_; }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("prior_state_embedding", embed_state_.parameters());
    ar("prior_belief_embedding", embed_belief_.parameters());
    ar("prior_trunk", trunk_.parameters());
    ar("predictor", predictor_.parameters());
    ar("optimizer", optimizer_);
  }

 private:
  static Config validated(Index state_dim, Index belief_dim, Config c) {
    constexpr const char* where = "RandomNetworkDistillation::Config";
    detail::require(state_dim > 0, "RandomNetworkDistillation", "state_dim", "must be > 0", state_dim);
    detail::require(belief_dim > 0, "RandomNetworkDistillation", "belief_dim", "must be > 0", belief_dim);
    detail::require(c.embedding > 0, where, "embedding", "must be > 0", c.embedding);
    for (Index h : c.hidden) detail::require(h > 0, where, "hidden", "widths must be > 0", h);
    detail::require(c.output_dim > 0, where, "output_dim", "must be > 0", c.output_dim);
    detail::require(std::isfinite(c.prior_weight_scale) && c.prior_weight_scale > 0, where, "prior_weight_scale",
                    "must be finite and > 0", c.prior_weight_scale);
    return c;
  }
  void stack(ConstMatrixRef<S> state, ConstMatrixRef<S> belief) {
    stacked_.resize(state_dim_ + belief_dim_, state.cols());
    stacked_.topRows(state_dim_) = state;
    stacked_.bottomRows(belief_dim_) = belief;
  }

  Config config_;
  Index state_dim_, belief_dim_;
  BasicLinear<S> embed_state_, embed_belief_;
  BasicMLP<S> trunk_, predictor_;
  BasicAdam<S> optimizer_;
  Matrix<S> embedded_, stacked_, diff_, bonus_;
};

using RandomNetworkDistillation = BasicRandomNetworkDistillation<float>;

}  // namespace simbelief
