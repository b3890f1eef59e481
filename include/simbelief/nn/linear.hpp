// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicLinear<S>: y = act(W x + b), a single dense layer as a Module.
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/detail/dense.hpp>
#include <simbelief/nn/init.hpp>

namespace simbelief {

/// A dense layer y = act(W x + b) with W (out x in), stored flat as [W (column-major), b].
/// @tparam S float or double
/// @throws ConfigError on non-positive dimensions or an invalid init bound
template <class S>
class BasicLinear {
 public:
  using Scalar = S;
  struct Config {
    Activation activation = Activation::identity;  ///< applied to the output
    InitScheme init = InitScheme::torch_default;   ///< torch_default: U(+-1/sqrt(in)); rlkit: hidden-layer rule
    double uniform_init = 0.0;                     ///< if > 0, overrides `init`: weight and bias ~ U(+-uniform_init)
  };

  BasicLinear(Index in, Index out, Config config, Rng& rng) : config_(config), in_(in), out_(out) {
    detail::require(in > 0, "BasicLinear", "in", "must be > 0", in);
    detail::require(out > 0, "BasicLinear", "out", "must be > 0", out);
    detail::require(config.uniform_init >= 0 && std::isfinite(config.uniform_init), "BasicLinear::Config",
                    "uniform_init", "must be finite and >= 0", config.uniform_init);
    params_ = Vector<S>::Zero(out * in + out);
    grads_ = Vector<S>::Zero(params_.size());
    detail::MutableMap<S> w(params_.data(), out, in);
    Eigen::Map<Vector<S>> b(params_.data() + out * in, out);
    if (config.uniform_init > 0) init_uniform(w, b, config.uniform_init, rng);
    else if (config.init == InitScheme::rlkit) init_rlkit_hidden(w, b, rng);
    else init_torch_default(w, b, rng);
  }

  const Matrix<S>& forward(ConstMatrixRef<S> x, const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(x.rows() == in_, "BasicLinear::forward: wrong input rows");
    input_.resize(x.rows(), x.cols());
    input_ = x;
    detail::dense_forward<S>(weight(), bias(), input_, config_.activation, output_, compute);
    return output_;
  }
  const Matrix<S>& predict(ConstMatrixRef<S> x, const Compute& compute = Compute{}) {
    detail::dense_forward<S>(weight(), bias(), x, config_.activation, predict_, compute);
    return predict_;
  }
  const Matrix<S>& backward(ConstMatrixRef<S> dy, const Compute& compute = Compute{}) {
    dz_.resize(dy.rows(), dy.cols());
    dz_ = dy;
    detail::dense_backward_parameters<S>(dz_, output_, input_, config_.activation, grads_.data(),
                                         grads_.data() + out_ * in_, compute);
    detail::dense_backward_input<S>(weight(), dz_, dx_, compute);
    return dx_;
  }

  void zero_grad() { grads_.setZero(); }
  Index input_dim() const { return in_; }
  Index output_dim() const { return out_; }
  Vector<S>& parameters() { return params_; }
  const Vector<S>& parameters() const { return params_; }
  Vector<S>& gradients() { return grads_; }
  const Config& config() const noexcept { return config_; }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("parameters", params_);
  }

 private:
  detail::ConstMap<S> weight() const { return detail::ConstMap<S>(params_.data(), out_, in_); }
  const S* bias() const { return params_.data() + out_ * in_; }

  Config config_;
  Index in_, out_;
  Vector<S> params_, grads_;
  Matrix<S> input_, output_, predict_, dz_, dx_;
};

using Linear = BasicLinear<float>;
using Lineard = BasicLinear<double>;
static_assert(Module<Linear>);
static_assert(Module<Lineard>);

}  // namespace simbelief
