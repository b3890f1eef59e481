// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicDenseBlock<S>: SNAIL's dense block (Mishra et al., 2018, Sec. 3.1): a gated causal
/// convolution of kernel 2 whose output is concatenated to its input.
#pragma once
#include <simbelief/core/compute.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/math.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/nn/mlp.hpp>

#include <cmath>

namespace simbelief {

/// out_t = [x_t; tanh(a_t) (.) sigmoid(g_t)] with the two causal convolutions of kernel 2 and
/// dilation d, [a_t; g_t] = W_0 x_{t-d} + W_1 x_t + b (x_{t-d} = 0 for t < d): F filters each, so
/// C channels in give C + F out. Both convolutions are one Linear on [x_{t-d}; x_t] (2C -> 2F rows
/// a then g), initialised as torch's Conv1d (U(+-1/sqrt(2C))).
/// Layout (RecurrentModule's): B sequences of T steps are C x (T*B), column t*B + b; a shift of d
/// steps is a shift of d*B columns. forward() caches for backward(), which returns dL/dx and
/// accumulates the parameter gradients. No allocation after the first call at a given shape.
/// @code{.bib} @inproceedings{mishra2018snail, title={A Simple Neural Attentive Meta-Learner}, booktitle={ICLR}, year={2018}} @endcode
/// @tparam S float or double
template <class S>
class BasicDenseBlock {
 public:
  using Scalar = S;

  BasicDenseBlock(Index channels, Index dilation, Index filters, Rng& rng)
      : channels_(channels), dilation_(dilation), filters_(filters),
        conv_(2 * checked(channels, dilation, filters), 2 * filters, typename BasicMLP<S>::Config{.hidden = {}}, rng) {}

  /// [x; tanh(a) (.) sigmoid(g)] for B sequences (x: C x TB).
  const Matrix<S>& forward(ConstMatrixRef<S> x, Index batch, const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(x.rows() == channels_ && batch > 0 && x.cols() % batch == 0,
                     "DenseBlock::forward: C x (T * B) input");
    const Index C = channels_, F = filters_, n = x.cols(), shift = std::min(dilation_ * batch, n);
    batch_ = batch;
    stacked_.resize(2 * C, n);
    stacked_.topLeftCorner(C, shift).setZero();
    stacked_.topRightCorner(C, n - shift) = x.leftCols(n - shift);
    stacked_.bottomRows(C) = x;
    preactivation_ = conv_.forward(stacked_, compute);
    tanh_a_ = preactivation_.topRows(F).array().tanh();
    sigmoid_g_ = preactivation_.bottomRows(F).unaryExpr([](S v) { return sigmoid(v); });
    out_.resize(C + F, n);
    out_.topRows(C) = x;
    out_.bottomRows(F) = tanh_a_.cwiseProduct(sigmoid_g_);
    return out_;
  }

  /// dL/dx from dL/d(out) ((C + F) x TB) of the last forward; accumulates parameter gradients.
  const Matrix<S>& backward(ConstMatrixRef<S> d_out, const Compute& compute = Compute{}) {
    const Index C = channels_, F = filters_, n = out_.cols(), shift = std::min(dilation_ * batch_, n);
    SIMBELIEF_ASSERT(d_out.rows() == C + F && d_out.cols() == n, "DenseBlock::backward: (C + F) x TB");
    d_conv_.resize(2 * F, n);
    const auto dh = d_out.bottomRows(F).array();
    d_conv_.topRows(F) = dh * sigmoid_g_.array() * (S(1) - tanh_a_.array().square());
    d_conv_.bottomRows(F) = dh * tanh_a_.array() * sigmoid_g_.array() * (S(1) - sigmoid_g_.array());
    const Matrix<S>& d_stacked = conv_.backward(d_conv_, compute);
    dx_ = d_out.topRows(C) + d_stacked.bottomRows(C);
    dx_.leftCols(n - shift) += d_stacked.topRightCorner(C, n - shift);  // x_t fed step t + d
    return dx_;
  }

  /// [a; g] of the last forward (2F x TB, before the gates).
  const Matrix<S>& preactivation() const noexcept { return preactivation_; }
  Index input_dim() const noexcept { return channels_; }
  Index output_dim() const noexcept { return channels_ + filters_; }
  Index dilation() const noexcept { return dilation_; }
  /// The convolutions as one Linear on [x_{t-d}; x_t]: weight 2F x 2C (a rows, then g rows), bias 2F.
  BasicMLP<S>& convolution() noexcept { return conv_; }
  Vector<S>& parameters() { return conv_.parameters(); }
  Vector<S>& gradients() { return conv_.gradients(); }
  void zero_grad() { conv_.zero_grad(); }

 private:
  static Index checked(Index channels, Index dilation, Index filters) {
    detail::require(channels > 0, "DenseBlock", "channels", "must be > 0", channels);
    detail::require(dilation > 0, "DenseBlock", "dilation", "must be > 0", dilation);
    detail::require(filters > 0, "DenseBlock", "filters", "must be > 0", filters);
    return channels;
  }

  Index channels_, dilation_, filters_, batch_ = 1;
  BasicMLP<S> conv_;
  Matrix<S> stacked_, preactivation_, tanh_a_, sigmoid_g_, out_, d_conv_, dx_;
};

}  // namespace simbelief
