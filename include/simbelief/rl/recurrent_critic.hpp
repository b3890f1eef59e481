// SPDX-License-Identifier: MIT
/// @file
/// @brief RecurrentCritic<Net, Rnn>: RL²'s twin critics, Q_i(history_t, a_t) on their own recurrent
/// trunk, with a shortcut embedding of the current observation and action.
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/detail/module_calls.hpp>
#include <simbelief/rl/recurrent_trunk.hpp>

#include <cstddef>

namespace simbelief {

/// Q_i(history_t, a_t) = Net_i([h^Q_t; e_t]), i = 1, 2: h^Q_t is this critic's own RecurrentTrunk
/// output after (a_{t-1}, r_{t-1}, o_t), shared by both heads, and e_t = ReLU(Linear([o_t; a_t]))
/// the shortcut (pomdp-baselines' "separate RNN" critic). h^Q_t does not depend on a_t, so the
/// actor's gradient dQ/da_t runs through the shortcut and the heads only (backward_action).
/// A target critic is a whole copy (trunk included), Polyak-averaged by soft_update_from.
/// Parameter blocks: the trunk's, the shortcut, head 1, head 2.
/// @tparam Net models Module with output dimension 1 (each head)
/// @tparam Rnn models RecurrentModule
template <Module Net, RecurrentModule Rnn>
  requires std::same_as<typename Net::Scalar, typename Rnn::Scalar>
class RecurrentCritic {
 public:
  using Scalar = typename Net::Scalar;
  using S = Scalar;
  using Trunk = RecurrentTrunk<Rnn>;

  struct Config {
    RecurrentTrunkConfig trunk{};
    typename Rnn::Config rnn{};
    /// Width of ReLU(Linear([o_t; a_t])); pomdp-baselines: the trunk's input width (a + r + o embeddings).
    Index shortcut_embedding = 64;
    typename Net::Config head{};  ///< each Q head on [h^Q_t; e_t]
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("trunk", c.trunk);
      v("rnn", c.rnn);
      v("shortcut_embedding", c.shortcut_embedding);
      v("head", c.head);
    }
  };

  RecurrentCritic(Dims dims, Config config, Rng& rng)
      : config_(validated(std::move(config))), dims_(dims), trunk_(dims, config_.trunk, config_.rnn, rng),
        shortcut_(dims.obs + dims.act, config_.shortcut_embedding,
                  typename BasicMLP<S>::Config{.hidden = {}, .output_activation = Activation::relu}, rng),
        q1_(head_width(), 1, config_.head, rng), q2_(head_width(), 1, config_.head, rng) {}

  /// [Q1; Q2] (2 x LB) for B sequences of L steps: the trunk reads (prev_action, prev_reward, obs),
  /// the shortcut (obs, action). Cached for backward and backward_action.
  const Matrix<S>& forward(ConstMatrixRef<S> prev_action, ConstMatrixRef<S> prev_reward, ConstMatrixRef<S> obs,
                           ConstMatrixRef<S> action, Index batch, const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(action.rows() == dims_.act && action.cols() == obs.cols(),
                     "RecurrentCritic::forward: action must be A x LB");
    const Matrix<S>& h = trunk_.forward(prev_action, prev_reward, obs, batch, compute);
    const Index H = config_.trunk.hidden_dim, LB = obs.cols();
    shortcut_input_.resize(dims_.obs + dims_.act, LB);
    shortcut_input_.topRows(dims_.obs) = obs;
    shortcut_input_.bottomRows(dims_.act) = action;
    x_.resize(head_width(), LB);
    x_.topRows(H) = h;
    x_.bottomRows(config_.shortcut_embedding) = shortcut_.forward(shortcut_input_, compute);
    q_.resize(2, LB);
    q_.row(0) = q1_.forward(x_, compute);
    q_.row(1) = q2_.forward(x_, compute);
    return q_;
  }

  /// min(Q1, Q2) without caches kept for backward (targets; the trunk's cache is overwritten).
  const Matrix<S>& min_q(ConstMatrixRef<S> prev_action, ConstMatrixRef<S> prev_reward, ConstMatrixRef<S> obs,
                         ConstMatrixRef<S> action, Index batch, const Compute& compute = Compute{}) {
    const Matrix<S>& q = forward(prev_action, prev_reward, obs, action, batch, compute);
    min_q_.resize(1, q.cols());
    min_q_ = q.row(0).cwiseMin(q.row(1));
    return min_q_;
  }

  /// Accumulates every block's gradients from dL/d[Q1; Q2] (2 x LB) of the last forward (BPTT
  /// through the trunk).
  void backward(ConstMatrixRef<S> dq, const Compute& compute = Compute{}) {
    split_rows(dq);
    d_x_ = q1_.backward(dq1_, compute);
    d_x_ += q2_.backward(dq2_, compute);
    const Index H = config_.trunk.hidden_dim;
    shortcut_.backward_parameters(d_x_.bottomRows(config_.shortcut_embedding), compute);
    trunk_.backward(d_x_.topRows(H), compute);
  }

  /// dL/d(action) (A x LB) of the last forward, through the heads and the shortcut only; no
  /// parameter gradient changes (the actor's step leaves the critic alone).
  const Matrix<S>& backward_action(ConstMatrixRef<S> dq, const Compute& compute = Compute{}) {
    split_rows(dq);
    d_x_ = backward_input(q1_, dq1_, compute);
    d_x_ += backward_input(q2_, dq2_, compute);
    const Matrix<S>& d_in = backward_input(shortcut_, d_x_.bottomRows(config_.shortcut_embedding), compute);
    d_action_.resize(dims_.act, d_in.cols());
    d_action_ = d_in.bottomRows(dims_.act);
    return d_action_;
  }

  /// theta_target <- (1 - tau) theta_target + tau theta, block by block (this is the target).
  void soft_update_from(RecurrentCritic& online, S tau) {
    for (std::size_t i = 0; i < num_parameter_blocks(); ++i) soft_update(parameters(i), online.parameters(i), tau);
  }

  std::size_t num_parameter_blocks() const noexcept { return trunk_.num_parameter_blocks() + 3; }
  Vector<S>& parameters(std::size_t i) {
    const std::size_t n = trunk_.num_parameter_blocks();
    if (i < n) return trunk_.parameters(i);
    return i == n ? shortcut_.parameters() : (i == n + 1 ? q1_.parameters() : q2_.parameters());
  }
  Vector<S>& gradients(std::size_t i) {
    const std::size_t n = trunk_.num_parameter_blocks();
    if (i < n) return trunk_.gradients(i);
    return i == n ? shortcut_.gradients() : (i == n + 1 ? q1_.gradients() : q2_.gradients());
  }
  void zero_grad() {
    trunk_.zero_grad();
    shortcut_.zero_grad();
    q1_.zero_grad();
    q2_.zero_grad();
  }
  Dims dims() const noexcept { return dims_; }
  const Config& config() const noexcept { return config_; }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("trunk", trunk_);
    ar("shortcut", shortcut_.parameters());
    ar("q1", q1_.parameters());
    ar("q2", q2_.parameters());
  }

 private:
  static Config validated(Config c) {
    detail::require(c.shortcut_embedding > 0, "RecurrentCritic::Config", "shortcut_embedding", "must be > 0",
                    c.shortcut_embedding);
    return c;
  }
  Index head_width() const noexcept { return config_.trunk.hidden_dim + config_.shortcut_embedding; }
  void split_rows(ConstMatrixRef<S> dq) {
    SIMBELIEF_ASSERT(dq.rows() == 2 && dq.cols() == q_.cols(), "RecurrentCritic: dq must be 2 x LB of the last forward");
    dq1_.resize(1, dq.cols());
    dq2_.resize(1, dq.cols());
    dq1_ = dq.row(0);
    dq2_ = dq.row(1);
  }
  // dL/dinput without touching the parameter gradients.
  template <class M>
  const Matrix<S>& backward_input(M& net, ConstMatrixRef<S> dy, const Compute& compute) {
    if constexpr (requires { net.backward_input(dy, compute); }) {
      return net.backward_input(dy, compute);
    } else {
      saved_grads_ = net.gradients();
      const Matrix<S>& dx = net.backward(dy, compute);
      net.gradients() = saved_grads_;
      return dx;
    }
  }

  Config config_;
  Dims dims_;
  Trunk trunk_;
  BasicMLP<S> shortcut_;
  Net q1_, q2_;
  Matrix<S> shortcut_input_, x_, q_, min_q_, dq1_, dq2_, d_x_, d_action_;
  Vector<S> saved_grads_;
};

}  // namespace simbelief
