// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicBatchNormMLP<S> (BatchNormMLP, BatchNormMLPd): Linear -> BatchNorm1d -> activation per
/// hidden layer and an output Linear, with one flat parameter vector (the reference's inverse-dynamics
/// model, docs/algorithm.md §1.7).
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/detail/dense.hpp>
#include <simbelief/detail/exact_sqrt.hpp>
#include <simbelief/nn/init.hpp>

#include <cmath>
#include <utility>
#include <vector>

namespace simbelief {

namespace detail {
/// Batch-statistics normalisation of each row of z (n x B), in place: z <- (z - mean) * inv_std with
/// the biased variance over the B columns (two passes: centre, then square).
template <class S>
void batch_normalise_rows(Matrix<S>& z, Vector<S>& inv_std, S eps) {
  inv_std = z.rowwise().mean();  // the mean, for now
  z.colwise() -= inv_std;
  inv_std = z.rowwise().squaredNorm() / S(z.cols());
  inv_std.array() = exact_rsqrt(inv_std.array() + eps);
  z.array().colwise() *= inv_std.array();
}

/// Backward of y = x_hat (.) gamma + beta through the batch statistics. `d` holds dL/dy on entry and
/// dL/dz (z = the normalised input) on exit. With sums over the batch, sd = sum(dy), sdx = sum(dy x_hat):
///   dgamma += sdx, dbeta += sd, dz = gamma inv_std (dy - sd / B - x_hat sdx / B).
/// `sum_d`, `sum_dx` and `scale` are scratch (a broadcast expression would be evaluated into a heap
/// temporary). Gradients are accumulated only when `grad_gamma` is non-null.
template <class S>
void batch_norm_backward_rows(Matrix<S>& d, const Matrix<S>& x_hat, const Vector<S>& inv_std, const S* gamma,
                              S* grad_gamma, S* grad_beta, Vector<S>& sum_d, Vector<S>& sum_dx, Vector<S>& scale) {
  const Index n = d.rows();
  const S inv_b = S(1) / S(d.cols());
  sum_d = d.rowwise().sum();
  sum_dx = (d.array() * x_hat.array()).matrix().rowwise().sum();
  if (grad_gamma != nullptr) {
    Eigen::Map<Vector<S>>(grad_gamma, n) += sum_dx;
    Eigen::Map<Vector<S>>(grad_beta, n) += sum_d;
  }
  sum_d *= inv_b;
  sum_dx *= inv_b;
  scale.resize(n);
  scale.array() = Eigen::Map<const Vector<S>>(gamma, n).array() * inv_std.array();
  d.array() = ((d.array().colwise() - sum_d.array()) - x_hat.array().colwise() * sum_dx.array()).colwise() *
              scale.array();
}
}  // namespace detail

/// Multi-layer perceptron with batch normalisation after every hidden Linear:
///
///   h_{l+1} = act_h(BN_l(W_l h_l + b_l)),   y = act_out(W_L h_L + b_L),
///
/// where BN_l normalises each feature with the mean and biased variance of the current batch and
/// applies a learnable affine map (gamma, beta), as nn.BatchNorm1d in training mode. The reference
/// never switches I_l to eval mode (docs/algorithm.md §1.7, B11), so there are no running statistics and `predict`
/// also uses the statistics of its own input; it only leaves the training cache alone. With a batch
/// of one every normalised value is 0 (y depends on beta only, dL/dx = 0).
///
/// Parameters are one flat vector, per hidden layer [W_l (col-major, out x in), b_l, gamma_l, beta_l],
/// then [W_L, b_L]. Linear layers use torch-default init, gamma = 1, beta = 0. The Linear bias in front
/// of a BN is redundant (its gradient is 0) but kept, as in the reference, so parameter counts match.
///
/// Besides the Module contract it offers `predict`, `backward_input` (dL/dx, no parameter gradients)
/// and `backward_parameters` (parameter gradients, no dL/dx of the first layer).
///
/// @code{.bib}
/// @inproceedings{ioffe2015batchnorm,
///   title = {Batch Normalization: Accelerating Deep Network Training by Reducing Internal Covariate Shift},
///   author = {Ioffe, Sergey and Szegedy, Christian}, booktitle = {ICML}, year = {2015}}
/// @endcode
/// @tparam S float or double
/// @throws ConfigError on non-positive dimensions or widths, or an eps that is not finite and > 0
template <class S>
class BasicBatchNormMLP {
 public:
  using Scalar = S;
  struct Config {
    std::vector<Index> hidden{64, 64};                  ///< hidden widths, each followed by BN (reference I_l: 64, 64)
    Activation hidden_activation = Activation::elu;     ///< after every BN (reference: ELU)
    Activation output_activation = Activation::tanh;    ///< after the last Linear (reference: tanh, actions in [-1, 1])
    double eps = 1e-5;                                  ///< added to the batch variance (PyTorch default), finite and > 0
    /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("hidden", c.hidden);
      v("hidden_activation", c.hidden_activation);
      v("output_activation", c.output_activation);
      v("eps", c.eps);
    }
  };

  BasicBatchNormMLP(Index in, Index out, Config config, Rng& rng) : config_(std::move(config)) {
    constexpr const char* where = "BasicBatchNormMLP::Config";
    detail::require(in > 0, "BasicBatchNormMLP", "in", "must be > 0", in);
    detail::require(out > 0, "BasicBatchNormMLP", "out", "must be > 0", out);
    for (Index h : config_.hidden) detail::require(h > 0, where, "hidden", "widths must be > 0", h);
    detail::require(std::isfinite(config_.eps) && config_.eps > 0, where, "eps", "must be finite and > 0",
                    config_.eps);
    dims_.push_back(in);
    for (Index h : config_.hidden) dims_.push_back(h);
    dims_.push_back(out);
    Index total = 0;
    for (Index l = 0; l < num_layers(); ++l) {
      offsets_.push_back(total);
      total += dims_[l + 1] * dims_[l] + dims_[l + 1] + (is_hidden(l) ? 2 * dims_[l + 1] : 0);
    }
    params_ = Vector<S>::Zero(total);
    grads_ = Vector<S>::Zero(total);
    for (Index l = 0; l < num_layers(); ++l) {
      detail::MutableMap<S> w(params_.data() + offsets_[l], dims_[l + 1], dims_[l]);
      Eigen::Map<Vector<S>> b(params_.data() + bias_offset(l), dims_[l + 1]);
      init_torch_default(w, b, rng);
      if (is_hidden(l)) Eigen::Map<Vector<S>>(params_.data() + gamma_offset(l), dims_[l + 1]).setOnes();
    }
    const std::size_t n = dims_.size();
    acts_.resize(n);
    preds_.resize(n);
    deltas_.resize(n);
    x_hat_.resize(n);
    inv_std_.resize(n);
  }

  /// Training forward with batch statistics; caches every layer for backward.
  const Matrix<S>& forward(ConstMatrixRef<S> x, const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(x.rows() == input_dim() && x.cols() > 0, "BasicBatchNormMLP::forward: wrong input shape");
    acts_[0].resize(x.rows(), x.cols());
    acts_[0] = x;
    for (Index l = 0; l < num_layers(); ++l) {
      if (is_hidden(l)) {
        detail::dense_forward<S>(weight(l), bias(l), acts_[l], Activation::identity, x_hat_[l], compute);
        detail::batch_normalise_rows(x_hat_[l], inv_std_[l], S(config_.eps));
        affine_activate(l, x_hat_[l], acts_[l + 1]);
      } else {
        detail::dense_forward<S>(weight(l), bias(l), acts_[l], config_.output_activation, acts_[l + 1], compute);
      }
    }
    return acts_.back();
  }

  /// Forward (with the batch statistics of x) into separate buffers; the training cache is untouched.
  const Matrix<S>& predict(ConstMatrixRef<S> x, const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(x.rows() == input_dim() && x.cols() > 0, "BasicBatchNormMLP::predict: wrong input shape");
    for (Index l = 0; l < num_layers(); ++l) {
      Matrix<S>& y = preds_[l + 1];
      if (l == 0) detail::dense_forward<S>(weight(l), bias(l), x, activation_before_norm(l), y, compute);
      else detail::dense_forward<S>(weight(l), bias(l), preds_[l], activation_before_norm(l), y, compute);
      if (is_hidden(l)) {
        detail::batch_normalise_rows(y, predict_inv_std_, S(config_.eps));
        affine_activate(l, y, y);
      }
    }
    return preds_.back();
  }

  /// dL/dx; accumulates dL/dtheta. Follows a forward on the same batch.
  const Matrix<S>& backward(ConstMatrixRef<S> dy, const Compute& compute = Compute{}) {
    return run_backward(dy, true, true, compute);
  }
  /// dL/dx only; parameter gradients untouched.
  const Matrix<S>& backward_input(ConstMatrixRef<S> dy, const Compute& compute = Compute{}) {
    return run_backward(dy, false, true, compute);
  }
  /// Parameter gradients only (skips the first layer's input gradient).
  void backward_parameters(ConstMatrixRef<S> dy, const Compute& compute = Compute{}) {
    run_backward(dy, true, false, compute);
  }

  void zero_grad() { grads_.setZero(); }
  Index input_dim() const { return dims_.front(); }
  Index output_dim() const { return dims_.back(); }
  Index num_layers() const { return static_cast<Index>(dims_.size()) - 1; }
  Vector<S>& parameters() { return params_; }
  const Vector<S>& parameters() const { return params_; }
  Vector<S>& gradients() { return grads_; }
  const Vector<S>& gradients() const { return grads_; }
  const Config& config() const noexcept { return config_; }

  /// Weight of Linear l (out x in) as a view into the parameter vector, valid until it is swapped.
  detail::MutableMap<S> weight_view(Index l) {
    return detail::MutableMap<S>(params_.data() + offsets_[l], dims_[l + 1], dims_[l]);
  }
  Eigen::Map<Vector<S>> bias_view(Index l) { return Eigen::Map<Vector<S>>(params_.data() + bias_offset(l), dims_[l + 1]); }
  /// BN scale and shift of hidden layer l < hidden.size().
  Eigen::Map<Vector<S>> gamma_view(Index l) {
    SIMBELIEF_ASSERT(is_hidden(l), "BasicBatchNormMLP::gamma_view: not a hidden layer");
    return Eigen::Map<Vector<S>>(params_.data() + gamma_offset(l), dims_[l + 1]);
  }
  Eigen::Map<Vector<S>> beta_view(Index l) {
    SIMBELIEF_ASSERT(is_hidden(l), "BasicBatchNormMLP::beta_view: not a hidden layer");
    return Eigen::Map<Vector<S>>(params_.data() + gamma_offset(l) + dims_[l + 1], dims_[l + 1]);
  }

  /// Dense FLOPs of forward (2 * rows * sum in*out); backward with parameter gradients costs twice that.
  double forward_flops(Index rows) const {
    double f = 0;
    for (std::size_t l = 0; l + 1 < dims_.size(); ++l) f += 2.0 * double(dims_[l]) * double(dims_[l + 1]);
    return f * double(rows);
  }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("parameters", params_);
  }

 private:
  const Matrix<S>& run_backward(ConstMatrixRef<S> dy, bool parameter_grads, bool input_grad, const Compute& compute) {
    SIMBELIEF_ASSERT(dy.rows() == output_dim() && dy.cols() == acts_.back().cols(),
                     "BasicBatchNormMLP::backward: dy must match the last forward");
    const Index L = num_layers();
    deltas_[L].resize(dy.rows(), dy.cols());
    deltas_[L] = dy;
    for (Index l = L - 1; l >= 0; --l) {
      Matrix<S>& d = deltas_[l + 1];  // dL/d(output of layer l) -> dL/d(pre-activation)
      Eigen::ArrayWrapper<Matrix<S>> da(d);
      multiply_activation_derivative(is_hidden(l) ? config_.hidden_activation : config_.output_activation, da,
                                     acts_[l + 1].array());
      S* gw = parameter_grads ? grads_.data() + offsets_[l] : nullptr;
      S* gb = parameter_grads ? grads_.data() + bias_offset(l) : nullptr;
      if (is_hidden(l)) {
        S* gg = parameter_grads ? grads_.data() + gamma_offset(l) : nullptr;
        detail::batch_norm_backward_rows(d, x_hat_[l], inv_std_[l], params_.data() + gamma_offset(l), gg,
                                         gg == nullptr ? nullptr : gg + dims_[l + 1], sum_d_, sum_dx_, scale_);
      }
      // d is now dL/d(W h + b); the activation derivative is already applied (identity here).
      detail::dense_backward_parameters<S>(d, d, acts_[l], Activation::identity, gw, gb, compute);
      if (l > 0 || input_grad) detail::dense_backward_input<S>(weight(l), d, deltas_[l], compute);
    }
    return deltas_[0];
  }

  /// y = act_h(x_hat (.) gamma + beta) for hidden layer l (y may alias x_hat).
  void affine_activate(Index l, const Matrix<S>& x_hat, Matrix<S>& y) const {
    const Eigen::Map<const Vector<S>> gamma(params_.data() + gamma_offset(l), dims_[l + 1]);
    const Eigen::Map<const Vector<S>> beta(params_.data() + gamma_offset(l) + dims_[l + 1], dims_[l + 1]);
    y.resize(x_hat.rows(), x_hat.cols());
    y.array() = (x_hat.array().colwise() * gamma.array()).colwise() + beta.array();
    Eigen::ArrayWrapper<Matrix<S>> a(y);
    apply_activation(config_.hidden_activation, a);
  }

  bool is_hidden(Index l) const { return l + 1 < num_layers(); }
  Activation activation_before_norm(Index l) const {
    return is_hidden(l) ? Activation::identity : config_.output_activation;
  }
  Index bias_offset(Index l) const { return offsets_[l] + dims_[l + 1] * dims_[l]; }
  Index gamma_offset(Index l) const { return bias_offset(l) + dims_[l + 1]; }
  detail::ConstMap<S> weight(Index l) const {
    return detail::ConstMap<S>(params_.data() + offsets_[l], dims_[l + 1], dims_[l]);
  }
  const S* bias(Index l) const { return params_.data() + bias_offset(l); }

  Config config_;
  std::vector<Index> dims_, offsets_;
  Vector<S> params_, grads_;
  std::vector<Matrix<S>> acts_, preds_, deltas_, x_hat_;  // training cache, predict buffers, backward
  std::vector<Vector<S>> inv_std_;                         // per hidden layer, n x 1
  Vector<S> predict_inv_std_, sum_d_, sum_dx_, scale_;
};

using BatchNormMLP = BasicBatchNormMLP<float>;
using BatchNormMLPd = BasicBatchNormMLP<double>;
static_assert(Module<BatchNormMLP>);
static_assert(Module<BatchNormMLPd>);

}  // namespace simbelief
