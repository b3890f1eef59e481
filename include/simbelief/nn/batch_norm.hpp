// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicBatchNorm1d<S> (BatchNorm1d, BatchNorm1dd): per-feature normalisation with the statistics
/// of the current batch only, as the reference's inverse-dynamics model uses it (docs/algorithm.md §1.7, B11).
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

/// Batch normalisation (Ioffe & Szegedy 2015) in training mode: each feature (row) is normalised
/// with its mean and biased variance across the B columns of the batch,
///
///   y = (x - mean_batch) / sqrt(var_batch + eps) (.) gamma + beta.
///
/// There are no running statistics: the reference never puts the network in eval mode, so
/// `predict` uses batch statistics as well (it only leaves the training cache alone). With a batch
/// of one, y = beta and dL/dx = 0 (PyTorch refuses B = 1 in training mode). gamma = 1, beta = 0 at
/// construction; parameters are one flat vector [gamma (n) | beta (n)].
///
/// @code{.bib}
/// @inproceedings{ioffe2015batchnorm,
///   title = {Batch Normalization: Accelerating Deep Network Training by Reducing Internal Covariate Shift},
///   author = {Ioffe, Sergey and Szegedy, Christian}, booktitle = {ICML}, year = {2015}}
/// @endcode
/// @tparam S scalar type, float or double
/// @throws ConfigError from the constructor when in != out, in <= 0 or eps is not finite and positive
template <class S>
class BasicBatchNorm1d {
 public:
  using Scalar = S;

  struct Config {
    S eps = S(1e-5);  ///< added to the variance; PyTorch's default 1e-5, must be finite and > 0
  };

  /// @param in feature count n, @param out must equal in. The Rng is not used (gamma = 1, beta = 0).
  BasicBatchNorm1d(Index in, Index out, Config config, Rng& /*rng*/) : features_(in), config_(std::move(config)) {
    detail::require(in > 0, "BasicBatchNorm1d", "in", "must be positive", in);
    detail::require(out == in, "BasicBatchNorm1d", "out", ("must equal in = " + std::to_string(in)).c_str(), out);
    detail::require(detail::finite_positive(config_.eps), "BasicBatchNorm1d::Config", "eps",
                    "must be finite and > 0", config_.eps);
    params_.resize(2 * features_);
    params_.head(features_).setOnes();
    params_.tail(features_).setZero();
    grads_.setZero(2 * features_);
  }

  /// Normalises each row of x (n x B) over the batch and caches for backward. @returns y, n x B.
  const Matrix<S>& forward(ConstMatrixRef<S> x, const Compute& = Compute{}) {
    normalise(x, x_hat_, inv_std_);
    affine(x_hat_, out_);
    return out_;
  }

  /// forward (batch statistics too) without touching the training cache.
  const Matrix<S>& predict(ConstMatrixRef<S> x, const Compute& = Compute{}) {
    normalise(x, predict_out_, predict_inv_std_);
    affine(predict_out_, predict_out_);
    return predict_out_;
  }

  /// Accumulates dL/dgamma and dL/dbeta for the last forward and returns dL/dx (n x B), through the
  /// batch statistics.
  const Matrix<S>& backward(ConstMatrixRef<S> dy, const Compute& = Compute{}) {
    SIMBELIEF_ASSERT(dy.rows() == x_hat_.rows() && dy.cols() == x_hat_.cols(),
                     "BasicBatchNorm1d::backward: dy must match the last forward");
    grads_.head(features_) += (dy.array() * x_hat_.array()).matrix().rowwise().sum();
    grads_.tail(features_) += dy.rowwise().sum();
    return backward_input(dy);
  }

  /// dL/dx for the last forward without touching the parameter gradients.
  const Matrix<S>& backward_input(ConstMatrixRef<S> dy, const Compute& = Compute{}) {
    SIMBELIEF_ASSERT(dy.rows() == x_hat_.rows() && dy.cols() == x_hat_.cols(),
                     "BasicBatchNorm1d::backward_input: dy must match the last forward");
    // With g = dy (.) gamma and row means over the batch:
    // dx = inv_std (g - mean(g) - x_hat (.) mean(g (.) x_hat)).
    d_x_hat_.resize(dy.rows(), dy.cols());
    d_x_hat_.array() = dy.array().colwise() * gamma().array();
    mean_g_ = d_x_hat_.rowwise().mean();
    mean_g_x_hat_ = (d_x_hat_.array() * x_hat_.array()).matrix().rowwise().mean();
    dx_.resize(dy.rows(), dy.cols());
    dx_.array() = d_x_hat_.array().colwise() - mean_g_.array();
    dx_.array() -= x_hat_.array().colwise() * mean_g_x_hat_.array();
    dx_.array().colwise() *= inv_std_.array();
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

  /// x_hat = (x - mean) * inv_std per row; two passes (centre, then square) for accuracy.
  void normalise(ConstMatrixRef<S> x, Matrix<S>& x_hat, Vector<S>& inv_std) {
    SIMBELIEF_ASSERT(x.rows() == features_ && x.cols() > 0, "BasicBatchNorm1d: x must be in x B with B > 0");
    x_hat.resize(x.rows(), x.cols());
    inv_std = x.rowwise().mean();  // the mean, for now
    x_hat.array() = x.array().colwise() - inv_std.array();
    inv_std = x_hat.rowwise().squaredNorm() / S(x.cols());
    inv_std.array() = detail::exact_rsqrt(inv_std.array() + config_.eps);
    x_hat.array().colwise() *= inv_std.array();
  }

  void affine(const Matrix<S>& x_hat, Matrix<S>& out) const {
    out.resize(x_hat.rows(), x_hat.cols());
    out.array() = (x_hat.array().colwise() * gamma().array()).colwise() + beta().array();
  }

  Index features_;
  Config config_;
  Vector<S> params_;
  Vector<S> grads_;
  Matrix<S> x_hat_, out_;  // training cache
  Vector<S> inv_std_;      // n x 1
  Matrix<S> predict_out_;  // predict() buffers
  Vector<S> predict_inv_std_;
  Matrix<S> d_x_hat_, dx_;  // backward buffers
  Vector<S> mean_g_, mean_g_x_hat_;
};

using BatchNorm1d = BasicBatchNorm1d<float>;
using BatchNorm1dd = BasicBatchNorm1d<double>;
static_assert(Module<BatchNorm1d>);
static_assert(Module<BatchNorm1dd>);

}  // namespace simbelief
