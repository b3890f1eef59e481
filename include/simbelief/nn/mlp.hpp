// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicMLP<S>: a stack of dense layers with one flat parameter vector.
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/detail/dense.hpp>
#include <simbelief/nn/init.hpp>

#include <vector>

namespace simbelief {

/// Multi-layer perceptron y = act_out(W_L ... act_h(W_1 x + b_1) ... + b_L).
///
/// Parameters are stored flat, layer by layer, as [W_l (column-major, out x in), b_l]. Views are
/// built on demand from offsets, so copies are deep and the parameter vector may be swapped with
/// another of equal size between calls (target networks use this).
///
/// Besides the Module contract it offers `predict` (inference buffers, training cache untouched),
/// `backward_input` (dL/dx without parameter gradients: a frozen critic in the actor step) and
/// `backward_parameters` (parameter gradients without the first layer's dL/dx).
/// @tparam S float or double
/// @throws ConfigError on non-positive widths or an invalid init bound
template <class S>
class BasicMLP {
 public:
  using Scalar = S;
  struct Config {
    std::vector<Index> hidden{128, 128};            ///< hidden widths (may be empty: one Linear)
    Activation hidden_activation = Activation::relu; ///< after every hidden layer
    Activation output_activation = Activation::identity;  ///< after the last layer
    InitScheme init = InitScheme::torch_default;     ///< scheme of the hidden layers (and the last, see below)
    double last_layer_init = 0.0;  ///< if > 0: last weight and bias ~ U(+-last_layer_init) (rlkit: 3e-3 critic, 1e-3 policy)
    /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("hidden", c.hidden);
      v("hidden_activation", c.hidden_activation);
      v("output_activation", c.output_activation);
      v("init", c.init);
      v("last_layer_init", c.last_layer_init);
    }
  };

  BasicMLP(Index in, Index out, Config config, Rng& rng) : config_(std::move(config)) {
    constexpr const char* where = "BasicMLP::Config";
    detail::require(in > 0, "BasicMLP", "in", "must be > 0", in);
    detail::require(out > 0, "BasicMLP", "out", "must be > 0", out);
    for (Index h : config_.hidden) detail::require(h > 0, where, "hidden", "widths must be > 0", h);
    detail::require(config_.last_layer_init >= 0 && std::isfinite(config_.last_layer_init), where,
                    "last_layer_init", "must be finite and >= 0", config_.last_layer_init);
    dims_.push_back(in);
    for (Index h : config_.hidden) dims_.push_back(h);
    dims_.push_back(out);
    Index total = 0;
    for (std::size_t l = 0; l + 1 < dims_.size(); ++l) {
      offsets_.push_back(total);
      total += dims_[l + 1] * dims_[l] + dims_[l + 1];
    }
    params_ = Vector<S>::Zero(total);
    grads_ = Vector<S>::Zero(total);
    for (Index l = 0; l < num_layers(); ++l) {
      detail::MutableMap<S> w(params_.data() + offsets_[l], dims_[l + 1], dims_[l]);
      Eigen::Map<Vector<S>> b(params_.data() + offsets_[l] + dims_[l + 1] * dims_[l], dims_[l + 1]);
      const bool last = l + 1 == num_layers();
      if (last && config_.last_layer_init > 0) init_uniform(w, b, config_.last_layer_init, rng);
      else if (config_.init == InitScheme::rlkit) init_rlkit_hidden(w, b, rng);
      else init_torch_default(w, b, rng);
    }
    acts_.resize(dims_.size());
    preds_.resize(dims_.size());
    deltas_.resize(dims_.size());
  }

  /// Training forward: caches every layer's output for backward.
  const Matrix<S>& forward(ConstMatrixRef<S> x, const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(x.rows() == input_dim(), "BasicMLP::forward: wrong input rows");
    acts_[0].resize(x.rows(), x.cols());
    acts_[0] = x;
    for (Index l = 0; l < num_layers(); ++l)
      detail::dense_forward<S>(weight(l), bias(l), acts_[l], activation(l), acts_[l + 1], compute);
    return acts_.back();
  }

  /// Inference forward into separate buffers; the training cache is left untouched.
  const Matrix<S>& predict(ConstMatrixRef<S> x, const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(x.rows() == input_dim(), "BasicMLP::predict: wrong input rows");
    detail::dense_forward<S>(weight(0), bias(0), x, activation(0), preds_[1], compute);
    for (Index l = 1; l < num_layers(); ++l)
      detail::dense_forward<S>(weight(l), bias(l), preds_[l], activation(l), preds_[l + 1], compute);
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
  /// Rows [row_begin, row_begin + row_count) of dL/dx only (e.g. the action rows of a critic's
  /// input), without parameter gradients; the first layer's product shrinks to those rows.
  const Matrix<S>& backward_input_rows(ConstMatrixRef<S> dy, Index row_begin, Index row_count,
                                       const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(row_begin >= 0 && row_count > 0 && row_begin + row_count <= input_dim(),
                     "BasicMLP::backward_input_rows: row range");
    run_backward(dy, false, false, compute);
    const detail::ConstMap<S> w0 = weight(0);
    input_rows_.resize(row_count, dy.cols());
    detail::gemm_assign(input_rows_, w0.middleCols(row_begin, row_count).transpose(), deltas_[1], compute.products());
    return input_rows_;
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

  /// Weight of layer l (out x in) as a view into the parameter vector, valid until it is swapped.
  detail::MutableMap<S> weight_view(Index l) {
    return detail::MutableMap<S>(params_.data() + offsets_[l], dims_[l + 1], dims_[l]);
  }
  Eigen::Map<Vector<S>> bias_view(Index l) {
    return Eigen::Map<Vector<S>>(params_.data() + offsets_[l] + dims_[l + 1] * dims_[l], dims_[l + 1]);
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
    SIMBELIEF_ASSERT(dy.rows() == output_dim() && dy.cols() == acts_.back().cols(), "BasicMLP::backward: shape");
    const Index L = num_layers();
    deltas_[L].resize(dy.rows(), dy.cols());
    deltas_[L] = dy;
    bool multiplied = false;  // deltas_[l + 1] already holds dL/d(pre-activation)
    for (Index l = L - 1; l >= 0; --l) {
      S* gw = parameter_grads ? grads_.data() + offsets_[l] : nullptr;
      S* gb = parameter_grads ? gw + dims_[l + 1] * dims_[l] : nullptr;
      detail::dense_backward_parameters<S>(deltas_[l + 1], acts_[l + 1], acts_[l],
                                           multiplied ? Activation::identity : activation(l), gw, gb, compute);
      multiplied = false;
      if (l > 0) {
        // The layer below's activation derivative goes into this product's stores (dense.hpp).
        multiplied = detail::dense_backward_input<S>(weight(l), deltas_[l + 1], deltas_[l], compute, &acts_[l],
                                                  activation(l - 1));
      } else if (input_grad) {
        detail::dense_backward_input<S>(weight(l), deltas_[l + 1], deltas_[l], compute);
      }
    }
    return deltas_[0];
  }

  detail::ConstMap<S> weight(Index l) const {
    return detail::ConstMap<S>(params_.data() + offsets_[l], dims_[l + 1], dims_[l]);
  }
  const S* bias(Index l) const { return params_.data() + offsets_[l] + dims_[l + 1] * dims_[l]; }
  Activation activation(Index l) const {
    return l + 1 == num_layers() ? config_.output_activation : config_.hidden_activation;
  }

  Config config_;
  std::vector<Index> dims_, offsets_;
  Vector<S> params_, grads_;
  std::vector<Matrix<S>> acts_, preds_, deltas_;
  Matrix<S> input_rows_;
};

using MLP = BasicMLP<float>;
using MLPd = BasicMLP<double>;
static_assert(Module<MLP>);
static_assert(Module<MLPd>);

}  // namespace simbelief
