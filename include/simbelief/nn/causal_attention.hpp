// SPDX-License-Identifier: MIT
/// @file
/// @brief BasicCausalAttention<S>: SNAIL's attention block (Mishra et al., 2018, Sec. 3.1): masked
/// single-head soft attention over the past, concatenated to its input.
#pragma once
#include <simbelief/core/compute.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/nn/mlp.hpp>

#include <cmath>
#include <limits>

namespace simbelief {

/// out_t = [x_t; sum_{j <= t} A_tj v_j], A_t. = softmax_j(q_t . k_j / sqrt(D)) over j <= t, with
/// q, k, v = Linear(x) (C -> D each, torch's default init): C channels in give C + D out. Step t
/// never reads a later step. Layout (RecurrentModule's): B sequences of T steps are C x (T*B),
/// column t*B + b; the attention runs within each sequence. forward() caches for backward(), which
/// returns dL/dx and accumulates the parameter gradients. No allocation after the first call at a
/// given shape.
/// @tparam S float or double
template <class S>
class BasicCausalAttention {
 public:
  using Scalar = S;

  BasicCausalAttention(Index channels, Index key_dim, Rng& rng)
      : channels_(checked(channels, key_dim)), key_dim_(key_dim),
        query_(channels, key_dim, linear(), rng), key_(channels, key_dim, linear(), rng),
        value_(channels, key_dim, linear(), rng) {}

  /// [x; attention readout] for B sequences (x: C x TB).
  const Matrix<S>& forward(ConstMatrixRef<S> x, Index batch, const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(x.rows() == channels_ && batch > 0 && x.cols() % batch == 0,
                     "CausalAttention::forward: C x (T * B) input");
    const Index C = channels_, D = key_dim_, n = x.cols(), T = n / batch;
    batch_ = batch;
    q_ = query_.forward(x, compute);
    k_ = key_.forward(x, compute);
    v_ = value_.forward(x, compute);
    weights_.resize(T, T * batch);
    out_.resize(C + D, n);
    out_.topRows(C) = x;
    const S scale = S(1) / std::sqrt(S(D));
    for (Index b = 0; b < batch; ++b) {
      auto A = weights_.middleCols(b * T, T);
      A.noalias() = scale * (sequence(q_, b).transpose() * sequence(k_, b));  // A(t, j) = q_t . k_j / sqrt(D)
      for (Index t = 0; t < T; ++t) {
        const S top = A.row(t).head(t + 1).maxCoeff();
        A.row(t).head(t + 1) = (A.row(t).head(t + 1).array() - top).exp();
        A.row(t).head(t + 1) /= A.row(t).head(t + 1).sum();
        A.row(t).tail(T - t - 1).setZero();
      }
      readout(b).noalias() = sequence(v_, b) * A.transpose();
    }
    return out_;
  }

  /// dL/dx from dL/d(out) ((C + D) x TB) of the last forward; accumulates parameter gradients.
  const Matrix<S>& backward(ConstMatrixRef<S> d_out, const Compute& compute = Compute{}) {
    const Index C = channels_, D = key_dim_, n = out_.cols(), T = n / batch_;
    SIMBELIEF_ASSERT(d_out.rows() == C + D && d_out.cols() == n, "CausalAttention::backward: (C + D) x TB");
    d_readout_ = d_out.bottomRows(D);
    dq_.resize(D, n);
    dk_.resize(D, n);
    dv_.resize(D, n);
    const S scale = S(1) / std::sqrt(S(D));
    for (Index b = 0; b < batch_; ++b) {
      const auto A = weights_.middleCols(b * T, T);
      const auto dO = sequence(d_readout_, b);
      d_weights_.noalias() = dO.transpose() * sequence(v_, b);  // dA(t, j) = dO_t . v_j
      sequence(dv_, b).noalias() = dO * A;                      // dv_j = sum_t A(t, j) dO_t
      // softmax: dS = A (.) (dA - rowsum(A (.) dA)); masked entries have A = 0
      row_dot_ = (A.array() * d_weights_.array()).rowwise().sum();
      d_logits_ = A.array() * (d_weights_.array().colwise() - row_dot_.col(0).array());
      sequence(dq_, b).noalias() = scale * (sequence(k_, b) * d_logits_.transpose());
      sequence(dk_, b).noalias() = scale * (sequence(q_, b) * d_logits_);
    }
    dx_ = d_out.topRows(C);
    dx_ += query_.backward(dq_, compute);
    dx_ += key_.backward(dk_, compute);
    dx_ += value_.backward(dv_, compute);
    return dx_;
  }

  /// The attention weights of the last forward: T x T per sequence, sequence b in columns b T ..
  const Matrix<S>& weights() const noexcept { return weights_; }
  Index input_dim() const noexcept { return channels_; }
  Index output_dim() const noexcept { return channels_ + key_dim_; }
  /// The query, key and value maps (C -> D each).
  BasicMLP<S>& query() noexcept { return query_; }
  BasicMLP<S>& key() noexcept { return key_; }
  BasicMLP<S>& value() noexcept { return value_; }

 private:
  static typename BasicMLP<S>::Config linear() { return {.hidden = {}}; }
  static Index checked(Index channels, Index key_dim) {
    detail::require(channels > 0, "CausalAttention", "channels", "must be > 0", channels);
    detail::require(key_dim > 0, "CausalAttention", "key_dim", "must be > 0", key_dim);
    return channels;
  }
  // Sequence b of a D x TB matrix as D x T (its columns b, b + B, ...).
  Eigen::Map<Matrix<S>, 0, Eigen::OuterStride<>> sequence(Matrix<S>& m, Index b) const {
    return {m.data() + b * m.rows(), m.rows(), m.cols() / batch_, Eigen::OuterStride<>(batch_ * m.rows())};
  }
  Eigen::Map<const Matrix<S>, 0, Eigen::OuterStride<>> sequence(const Matrix<S>& m, Index b) const {
    return {m.data() + b * m.rows(), m.rows(), m.cols() / batch_, Eigen::OuterStride<>(batch_ * m.rows())};
  }
  Eigen::Map<Matrix<S>, 0, Eigen::OuterStride<>> readout(Index b) {
    return {out_.data() + b * out_.rows() + channels_, key_dim_, out_.cols() / batch_,
            Eigen::OuterStride<>(batch_ * out_.rows())};
  }

  Index channels_, key_dim_, batch_ = 1;
  BasicMLP<S> query_, key_, value_;
  Matrix<S> q_, k_, v_, weights_, out_, d_readout_, dq_, dk_, dv_, d_weights_, d_logits_, row_dot_, dx_;
};

}  // namespace simbelief
