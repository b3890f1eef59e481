// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicLayerNorm<S> (LayerNorm, LayerNormd): per-sample normalisation over the features with a
/// learnable affine map, as nn.LayerNorm(n) in the reference's transition model (docs/algorithm.md §1.5).
#pragma once
#include <simbelief/core/compute.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/detail/exact_sqrt.hpp>

#include <Eigen/Core>
#include <string>
#include <utility>

namespace simbelief {

/// Layer normalisation (Ba et al. 2016) of each column (one sample) over its n features:
///
///   y = (x - mean(x)) / sqrt(var(x) + eps) (.) gamma + beta,
///
/// with the biased variance (divide by n), as PyTorch. gamma = 1 and beta = 0 at construction.
/// Parameters are one flat vector [gamma (n) | beta (n)].
///
/// @code{.bib}
/// @article{ba2016layernorm,
///   title = {Layer Normalization}, author = {Ba, Jimmy Lei and Kiros, Jamie Ryan and Hinton, Geoffrey E.},
///   journal = {arXiv preprint arXiv:1607.06450}, year = {2016}}
/// @endcode
/// @tparam S scalar type, float or double
/// @throws ConfigError from the constructor when in != out, in <= 0 or eps is not finite and positive
template <class S>
class BasicLayerNorm {
 public:
  using Scalar = S;

  struct Config {
    S eps = S(1e-5);  ///< added to the variance; PyTorch's default 1e-5, must be finite and > 0
  };

  /// @param in feature count n, @param out must equal in. The Rng is not used (gamma = 1, beta = 0).
  BasicLayerNorm(Index in, Index out, Config config, Rng& /*rng*/) : features_(in), config_(std::move(config)) {
    detail::require(in > 0, "BasicLayerNorm", "in", "must be positive", in);
    detail::require(out == in, "BasicLayerNorm", "out", ("must equal in = " + std::to_string(in)).c_str(), out);
    detail::require(detail::finite_positive(config_.eps), "BasicLayerNorm::Config", "eps", "must be finite and > 0",
                    config_.eps);
    params_.resize(2 * features_);
    params_.head(features_).setOnes();
    params_.tail(features_).setZero();
    grads_.setZero(2 * features_);
  }

  /// Normalises each column of x (n x B) and caches for backward. @returns y, n x B.
  const Matrix<S>& forward(ConstMatrixRef<S> x, const Compute& = Compute{}) {
    normalise(x, x_hat_, inv_std_);
    affine(x_hat_, out_);
    return out_;
  }

  /// forward without touching the training cache (separate buffers).
  const Matrix<S>& predict(ConstMatrixRef<S> x, const Compute& = Compute{}) {
    normalise(x, predict_out_, predict_inv_std_);
    affine(predict_out_, predict_out_);
    return predict_out_;
  }

  /// Accumulates dL/dgamma and dL/dbeta for the last forward and returns dL/dx (n x B).
  const Matrix<S>& backward(ConstMatrixRef<S> dy, const Compute& = Compute{}) {
    SIMBELIEF_ASSERT(dy.rows() == x_hat_.rows() && dy.cols() == x_hat_.cols(),
                     "BasicLayerNorm::backward: dy must match the last forward");
    grads_.head(features_) += (dy.array() * x_hat_.array()).matrix().rowwise().sum();
    grads_.tail(features_) += dy.rowwise().sum();
    return backward_input(dy);
  }

  /// dL/dx for the last forward without touching the parameter gradients.
  const Matrix<S>& backward_input(ConstMatrixRef<S> dy, const Compute& = Compute{}) {
    SIMBELIEF_ASSERT(dy.rows() == x_hat_.rows() && dy.cols() == x_hat_.cols(),
                     "BasicLayerNorm::backward_input: dy must match the last forward");
    // With g = dy (.) gamma and column means over the features:
    // dx = inv_std (g - mean(g) - x_hat (.) mean(g (.) x_hat)).
    d_x_hat_.resize(dy.rows(), dy.cols());
    d_x_hat_.array() = dy.array().colwise() * gamma().array();
    mean_g_ = d_x_hat_.colwise().mean();
    mean_g_x_hat_ = (d_x_hat_.array() * x_hat_.array()).matrix().colwise().mean();
    dx_.resize(dy.rows(), dy.cols());
    dx_.array() = d_x_hat_.array().rowwise() - mean_g_.array();
    dx_.array() -= x_hat_.array().rowwise() * mean_g_x_hat_.array();
    dx_.array().rowwise() *= inv_std_.array();
    return dx_;
  }

  void zero_grad() { grads_.setZero(); }

  Index input_dim() const { return features_; }
  Index output_dim() const { return features_; }
  const Config& config() const noexcept { return config_; }

  /// Flat parameters [gamma | beta]; may be updated or swapped for a vector of the same size.
  Vector<S>& parameters() { return params_; }
  const Vector<S>& parameters() const { return params_; }
  Vector<S>& gradients() { return grads_; }
  const Vector<S>& gradients() const { return grads_; }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("parameters", params_);
  }

 private:
  Eigen::Map<const Vector<S>> gamma() const { return Eigen::Map<const Vector<S>>(params_.data(), features_); }
  Eigen::Map<const Vector<S>> beta() const {
    return Eigen::Map<const Vector<S>>(params_.data() + features_, features_);
  }

  /// x_hat = (x - mean) * inv_std per column; two passes (centre, then square) for accuracy.
  void normalise(ConstMatrixRef<S> x, Matrix<S>& x_hat, RowVector<S>& inv_std) {
    SIMBELIEF_ASSERT(x.rows() == features_, "BasicLayerNorm: x must have `in` rows");
    x_hat.resize(x.rows(), x.cols());
    inv_std = x.colwise().mean();  // the mean, for now
    x_hat.array() = x.array().rowwise() - inv_std.array();
    inv_std = x_hat.colwise().squaredNorm() / S(features_);
    inv_std.array() = detail::exact_rsqrt(inv_std.array() + config_.eps);
    x_hat.array().rowwise() *= inv_std.array();
  }

  void affine(const Matrix<S>& x_hat, Matrix<S>& out) const {
    out.resize(x_hat.rows(), x_hat.cols());
    out.array() = (x_hat.array().colwise() * gamma().array()).colwise() + beta().array();
  }

  Index features_;
  Config config_;
  Vector<S> params_;
  Vector<S> grads_;
  Matrix<S> x_hat_, out_;       // training cache
  RowVector<S> inv_std_;        // 1 x B
  Matrix<S> predict_out_;       // predict() buffers
  RowVector<S> predict_inv_std_;
  Matrix<S> d_x_hat_, dx_;      // backward buffers
  RowVector<S> mean_g_, mean_g_x_hat_;
};

using LayerNorm = BasicLayerNorm<float>;
using LayerNormd = BasicLayerNorm<double>;
static_assert(Module<LayerNorm>);
static_assert(Module<LayerNormd>);

}  // namespace simbelief
