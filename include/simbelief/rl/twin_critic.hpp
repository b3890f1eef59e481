// SPDX-License-Identifier: MIT
/// @file
/// @brief TwinCritic<Net>: two Q-networks Q_i([x, a]) and their Polyak-averaged targets.
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/detail/lanes.hpp>
#include <simbelief/detail/module_calls.hpp>
#include <simbelief/nn/parameters.hpp>

#include <utility>

namespace simbelief {

/// Twin critics (Fujimoto et al. 2018, as used by SAC): Q1, Q2 on the concatenation [x; a].
/// The targets hold parameters only: to evaluate a target, its parameter vector is swapped into the
/// online network (an O(1) pointer swap), `predict` runs, and it is swapped back. This relies on the
/// Module rule that views into `parameters()` are never cached.
/// @tparam Net models Module (e.g. MLP) with output dimension 1
template <Module Net>
class TwinCritic {
 public:
  using Scalar = typename Net::Scalar;
  using S = Scalar;
  struct Config {
    typename Net::Config net{};  ///< both critics' network Config (reference: rlkit init, last layer 3e-3)
    /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("net", c.net);
    }
  };

  TwinCritic(Dims dims, Config config, Rng& rng)
      : config_(config), obs_dim_(dims.obs), act_dim_(dims.act),
        q1_(make_net(dims, config.net, rng)), q2_(make_net(dims, config.net, rng)),
        target1_(q1_.parameters()), target2_(q2_.parameters()) {}

  /// [Q1; Q2](obs, act), 2 x B, caching for backward.
  const Matrix<S>& forward(ConstMatrixRef<S> obs, ConstMatrixRef<S> act, const Compute& compute = Compute{}) {
    concat(obs, act, input_);
    const Matrix<S>* out[2];
    both(obs.cols(), compute, [&](Net& net, int i, const Compute& c) { out[i] = &net.forward(input_, c); });
    q_.resize(2, obs.cols());
    q_.row(0) = *out[0];
    q_.row(1) = *out[1];
    return q_;
  }

  /// Accumulates both critics' parameter gradients from dL/dQ (2 x B).
  void backward(ConstMatrixRef<S> dq, const Compute& compute = Compute{}) {
    split_rows(dq);
    both(dq.cols(), compute, [&](Net& net, int i, const Compute& c) {
      detail::backward_parameters_or_backward(net, i == 0 ? dq1_ : dq2_, c);
    });
  }

  /// Accumulates parameter gradients like backward() and returns dL/d[obs; act] ((obs+act) x B).
  const Matrix<S>& backward_with_input(ConstMatrixRef<S> dq, const Compute& compute = Compute{}) {
    split_rows(dq);
    const Matrix<S>* dx[2];
    both(dq.cols(), compute,
         [&](Net& net, int i, const Compute& c) { dx[i] = &net.backward(i == 0 ? dq1_ : dq2_, c); });
    d_input_ = *dx[0];
    d_input_ += *dx[1];
    return d_input_;
  }

  /// dL/d(act) (A x B) through both critics, without parameter gradients.
  const Matrix<S>& backward_action(ConstMatrixRef<S> dq, const Compute& compute = Compute{}) {
    split_rows(dq);
    if constexpr (requires { q1_.backward_input_rows(dq1_, obs_dim_, act_dim_, compute); }) {
      // Only the action rows of the input gradient are needed: skip the observation rows.
      const Matrix<S>* da[2];
      both(dq.cols(), compute, [&](Net& net, int i, const Compute& c) {
        da[i] = &net.backward_input_rows(i == 0 ? dq1_ : dq2_, obs_dim_, act_dim_, c);
      });
      d_act_ = *da[0];
      d_act_ += *da[1];
    } else {
      d_input_ = backward_input(q1_, dq1_, compute);
      d_input_ += backward_input(q2_, dq2_, compute);
      d_act_ = d_input_.bottomRows(act_dim_);
    }
    return d_act_;
  }

  /// dL/d[obs; act] ((obs + act) x B) through both critics, without parameter gradients.
  const Matrix<S>& backward_input(ConstMatrixRef<S> dq, const Compute& compute = Compute{}) {
    split_rows(dq);
    d_input_ = backward_input(q1_, dq1_, compute);
    d_input_ += backward_input(q2_, dq2_, compute);
    return d_input_;
  }

  /// min(Q1'(obs, act), Q2'(obs, act)) of the target parameters, 1 x B, no caching.
  const Matrix<S>& min_target_q(ConstMatrixRef<S> obs, ConstMatrixRef<S> act, const Compute& compute = Compute{}) {
    concat(obs, act, target_input_);
    min_q_.resize(1, obs.cols());
    const Matrix<S>* q[2];
    both(obs.cols(), compute, [&](Net& net, int i, const Compute& c) {
      Vector<S>& target = i == 0 ? target1_ : target2_;
      std::swap(net.parameters(), target);
      q[i] = &detail::predict_or_forward(net, target_input_, c);
      std::swap(net.parameters(), target);
    });
    min_q_ = q[0]->cwiseMin(*q[1]);
    return min_q_;
  }

  /// theta'_i <- (1 - tau) theta'_i + tau theta_i.
  void soft_update(S tau) {
    simbelief::soft_update(target1_, q1_.parameters(), tau);
    simbelief::soft_update(target2_, q2_.parameters(), tau);
  }

  void zero_grad() {
    q1_.zero_grad();
    q2_.zero_grad();
  }
  Vector<S>& parameters(int i) { return i == 0 ? q1_.parameters() : q2_.parameters(); }
  Vector<S>& gradients(int i) { return i == 0 ? q1_.gradients() : q2_.gradients(); }
  Vector<S>& target_parameters(int i) { return i == 0 ? target1_ : target2_; }
  Net& net(int i) { return i == 0 ? q1_ : q2_; }
  const Config& config() const noexcept { return config_; }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("q1", q1_.parameters());
    ar("q2", q2_.parameters());
    ar("target1", target1_);
    ar("target2", target2_);
  }

 private:
  /// Batches from this many columns run the two critics side by side where `compute` has a lane
  /// (detail/lanes.hpp): they share only their inputs, so this cannot change a bit.
  static constexpr Index parallel_min_columns = 256;
  template <class F>
  void both(Index columns, const Compute& compute, F&& f) {
    if (columns < parallel_min_columns) {
      f(q1_, 0, compute);
      f(q2_, 1, compute);
      return;
    }
    const Compute on_lane = compute.without_lane();
    auto second = [&] { f(q2_, 1, on_lane); };
    detail::run_beside(compute, second, [&] { f(q1_, 0, compute); });
  }

  static Net make_net(Dims dims, typename Net::Config net_config, Rng& rng) {
    detail::require(dims.obs > 0, "TwinCritic", "dims.obs", "must be > 0", dims.obs);
    detail::require(dims.act > 0, "TwinCritic", "dims.act", "must be > 0", dims.act);
    Net net(dims.obs + dims.act, 1, std::move(net_config), rng);
    return net;
  }
  void concat(ConstMatrixRef<S> obs, ConstMatrixRef<S> act, Matrix<S>& out) const {
    SIMBELIEF_ASSERT(obs.rows() == obs_dim_ && act.rows() == act_dim_ && obs.cols() == act.cols(),
                     "TwinCritic: input shapes");
    out.resize(obs_dim_ + act_dim_, obs.cols());
    out.topRows(obs_dim_) = obs;
    out.bottomRows(act_dim_) = act;
  }
  // Rows of a column-major 2 x B matrix are strided; copying them into contiguous 1 x B buffers
  // avoids the temporary an Eigen::Ref would otherwise allocate.
  void split_rows(ConstMatrixRef<S> dq) {
    dq1_.resize(1, dq.cols());
    dq2_.resize(1, dq.cols());
    dq1_ = dq.row(0);
    dq2_ = dq.row(1);
  }
  const Matrix<S>& backward_input(Net& net, const Matrix<S>& dq, const Compute& compute) {
    if constexpr (requires { net.backward_input(dq, compute); }) {
      return net.backward_input(dq, compute);
    } else {
      // Without a frozen-input path, run the full backward and restore the parameter gradients.
      saved_grads_ = net.gradients();
      const Matrix<S>& dx = net.backward(dq, compute);
      net.gradients() = saved_grads_;
      return dx;
    }
  }

  Config config_;
  Index obs_dim_, act_dim_;
  Net q1_, q2_;
  Vector<S> target1_, target2_;
  Matrix<S> input_, target_input_, q_, min_q_, d_input_, d_act_, dq1_, dq2_;
  Vector<S> saved_grads_;
};

}  // namespace simbelief
