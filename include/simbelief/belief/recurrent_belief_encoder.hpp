// SPDX-License-Identifier: MIT
/// @file
/// @brief RecurrentBeliefEncoder<Rnn>: MetaCURE's causal task encoder (Zhang et al., 2021, Sec. 4.2;
/// docs/baselines.md, "MetaCURE") in its recurrent form: a belief q(z | x_0..x_k) = N(mu_k, var_k)
/// after every input x_k = (o_k, a_{k-1}, r_{k-1}) of a sequence.
#pragma once
#include <simbelief/core/compute.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/math.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/nn/gru.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/rl/recurrent_trunk.hpp>

#include <cstddef>

namespace simbelief {

/// (mu_k, var_k) = (first K, softplus of the last K) rows of Linear(h_k), where h_k is a
/// RecurrentTrunk's state after input x_k = (a_{k-1}, r_{k-1}, o_k): the output at k has seen
/// x_0..x_k and nothing later, as MetaCURE's causal SNAIL encoder (whose per-step outputs feed its
/// policies and critics). The recurrent net stands in for SNAIL's convolution and attention blocks,
/// as the authors' own LSTM encoder does on Meta-World.
///
/// Layout (RecurrentTrunk): B sequences of L inputs are matrices of L*B columns, column k*B + b =
/// input k of sequence b. forward() caches for backward(), which maps dL/dmean and dL/dvariance
/// (K x LB) into parameter gradients (accumulated) by BPTT. Acting runs one input per step() on a
/// State the caller starts with initial_state(). Parameter blocks: the trunk's, then the head.
/// No allocation after the first call at a given shape.
/// @tparam Rnn models RecurrentModule (GRU, or GRUd for gradient checks)
template <RecurrentModule Rnn = GRU>
class RecurrentBeliefEncoder {
 public:
  using Scalar = typename Rnn::Scalar;
  using S = Scalar;
  using Trunk = RecurrentTrunk<Rnn>;
  using State = typename Rnn::State;
  struct Config {
    RecurrentTrunkConfig trunk{};  ///< embeddings of (a, r, o) and the recurrent state width
    typename Rnn::Config rnn{};
    Index latent_dim = 5;          ///< K (MetaCURE: 5 on the point robot, 2 on the cheetah, 4 on the walker)
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("trunk", c.trunk);
      v("rnn", c.rnn);
      v("latent_dim", c.latent_dim);
    }
  };

  RecurrentBeliefEncoder(Dims dims, Config config, Rng& rng)
      : config_(validated(std::move(config))), trunk_(dims, config_.trunk, config_.rnn, rng),
        head_(config_.trunk.hidden_dim, 2 * config_.latent_dim, typename BasicMLP<S>::Config{.hidden = {}}, rng) {}

  /// The beliefs after every input of B sequences (prev_action A x LB, prev_reward 1 x LB, obs
  /// d_o x LB): mean() and variance() become K x LB. Caches for backward().
  void forward(ConstMatrixRef<S> prev_action, ConstMatrixRef<S> prev_reward, ConstMatrixRef<S> obs, Index batch,
               const Compute& compute = Compute{}) {
    const Matrix<S>& h = trunk_.forward(prev_action, prev_reward, obs, batch, compute);
    split(head_.forward(h, compute), mean_, raw_variance_, variance_);
  }

  /// Accumulates the parameter gradients of a loss with dL/dmean, dL/dvariance (K x LB) at the last
  /// forward().
  void backward(ConstMatrixRef<S> d_mean, ConstMatrixRef<S> d_variance, const Compute& compute = Compute{}) {
    const Index K = config_.latent_dim;
    SIMBELIEF_ASSERT(d_mean.rows() == K && d_variance.rows() == K && d_mean.cols() == mean_.cols() &&
                         d_variance.cols() == mean_.cols(),
                     "RecurrentBeliefEncoder::backward: K x LB of the last forward()");
    d_out_.resize(2 * K, mean_.cols());
    d_out_.topRows(K) = d_mean;
    // d softplus(x) / dx = sigmoid(x)
    d_out_.bottomRows(K) = d_variance.cwiseProduct(raw_variance_.unaryExpr([](S x) { return sigmoid(x); }));
    trunk_.backward(head_.backward(d_out_, compute), compute);
  }

  /// One acting input for B sequences: state advances, step_mean() and step_variance() (K x B) are
  /// the belief after it. No cache, no gradients.
  void step(ConstMatrixRef<S> prev_action, ConstMatrixRef<S> prev_reward, ConstMatrixRef<S> obs, State& state,
            const Compute& compute = Compute{}) {
    const Matrix<S>& h = trunk_.step(prev_action, prev_reward, obs, state, compute);
    split(head_.predict(h, compute), step_mean_, step_raw_variance_, step_variance_);
  }
  State initial_state(Index batch) const { return trunk_.initial_state(batch); }

  const Matrix<S>& mean() const noexcept { return mean_; }                    ///< K x LB, after forward()
  const Matrix<S>& variance() const noexcept { return variance_; }            ///< K x LB, after forward()
  const Matrix<S>& step_mean() const noexcept { return step_mean_; }          ///< K x B, after step()
  const Matrix<S>& step_variance() const noexcept { return step_variance_; }  ///< K x B, after step()
  Index latent_dim() const noexcept { return config_.latent_dim; }
  const Config& config() const noexcept { return config_; }

  std::size_t num_parameter_blocks() const noexcept { return trunk_.num_parameter_blocks() + 1; }
  Vector<S>& parameters(std::size_t i) {
    return i < trunk_.num_parameter_blocks() ? trunk_.parameters(i) : head_.parameters();
  }
  Vector<S>& gradients(std::size_t i) {
    return i < trunk_.num_parameter_blocks() ? trunk_.gradients(i) : head_.gradients();
  }
  void zero_grad() {
    trunk_.zero_grad();
    head_.zero_grad();
  }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("trunk", trunk_);
    ar("head", head_.parameters());
  }

 private:
  static Config validated(Config c) {
    detail::require(c.latent_dim > 0, "RecurrentBeliefEncoder::Config", "latent_dim", "must be > 0", c.latent_dim);
    return c;
  }
  void split(const Matrix<S>& out, Matrix<S>& mean, Matrix<S>& raw, Matrix<S>& variance) const {
    const Index K = config_.latent_dim;
    mean = out.topRows(K);
    raw = out.bottomRows(K);
    variance = raw.unaryExpr([](S x) { return softplus(x); });
  }

  Config config_;
  Trunk trunk_;
  BasicMLP<S> head_;
  Matrix<S> mean_, raw_variance_, variance_, d_out_;
  Matrix<S> step_mean_, step_raw_variance_, step_variance_;
};

static_assert(CausalBeliefEncoder<RecurrentBeliefEncoder<GRU>>);

}  // namespace simbelief
