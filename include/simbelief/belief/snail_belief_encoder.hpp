// SPDX-License-Identifier: MIT
/// @file
/// @brief SnailBeliefEncoder<S>: MetaCURE's causal task encoder as its code builds it (SNAIL, Mishra
/// et al., 2018; docs/baselines.md, "MetaCURE"): per-step MLP, two rounds of dense blocks and causal
/// attention, and a Gaussian head, a belief after every input x_k = (o_k, a_{k-1}, r_{k-1}).
#pragma once
#include <simbelief/core/compute.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/math.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/nn/causal_attention.hpp>
#include <simbelief/nn/dense_block.hpp>
#include <simbelief/nn/init.hpp>
#include <simbelief/nn/mlp.hpp>

#include <cstddef>
#include <vector>

namespace simbelief {

/// x_k = [o_k; a_{k-1}; r_{k-1}] -> MLP (ReLU after every layer) -> dense blocks of dilation
/// 1, 2, .., 2^(n-1) -> causal attention -> the same dense blocks again -> attention -> Linear to 2K:
/// (mu_k, var_k) = (first K, softplus of the last K). MetaCURE's SnailEncoder: MLP [64, 64, 64], n =
/// ceil(log2 64) = 6 blocks of 16 filters per round, attention width 32, so 64 -> 160 -> 192 -> 288
/// -> 320 channels. Every layer is causal, so the belief after x_k has seen x_0..x_k only.
///
/// Layout (RecurrentModule's): B sequences of L inputs, column k*B + b. forward() caches for
/// backward(), which accumulates every block's gradients. Acting (step) keeps the inputs so far in
/// its State and reruns the sequence pass over them, as MetaCURE re-infers its belief from the whole
/// context, so it costs O(k) at input k and allocates as the history grows.
/// Parameter blocks: the MLP, the first round's blocks, its attention's query, key and value, the
/// second round's, then the head. Rng order: the MLP, the head, then the rounds.
/// @tparam S float or double
template <class S>
class SnailBeliefEncoder {
 public:
  using Scalar = S;
  struct Config {
    std::vector<Index> embedding{64, 64, 64};  ///< the per-step MLP's widths (ReLU after each)
    Index dense_blocks = 6;   ///< per round: ceil(log2 L_in) with L_in = 64 in MetaCURE
    Index filters = 16;       ///< per dense block
    Index attention_dim = 32; ///< key, query and value width
    Index latent_dim = 5;     ///< K
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("embedding", c.embedding);
      v("dense_blocks", c.dense_blocks);
      v("filters", c.filters);
      v("attention_dim", c.attention_dim);
      v("latent_dim", c.latent_dim);
    }
  };
  /// The inputs consumed so far while acting (d_in x kB) and the batch B.
  struct State {
    Matrix<S> inputs;
    Index batch = 1;
  };

  SnailBeliefEncoder(Dims dims, Config config, Rng& rng)
      : config_(validated(dims, std::move(config))), dims_(dims),
        embedding_(input_dim(), config_.embedding.back(), embedding_config(config_), rng),
        head_(feature_channels(config_), 2 * config_.latent_dim, typename BasicMLP<S>::Config{.hidden = {}}, rng) {
    Index channels = config_.embedding.back();
    for (int round = 0; round < 2; ++round) {
      for (Index j = 0; j < config_.dense_blocks; ++j) {
        blocks_.emplace_back(channels, Index(1) << j, config_.filters, rng);
        channels = blocks_.back().output_dim();
      }
      attentions_.emplace_back(channels, config_.attention_dim, rng);
      channels = attentions_.back().output_dim();
    }
  }

  void forward(ConstMatrixRef<S> prev_action, ConstMatrixRef<S> prev_reward, ConstMatrixRef<S> obs, Index batch,
               const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(batch > 0 && obs.rows() == dims_.obs && obs.cols() % batch == 0 &&
                         prev_action.rows() == dims_.act && prev_action.cols() == obs.cols() &&
                         prev_reward.rows() == 1 && prev_reward.cols() == obs.cols(),
                     "SnailBeliefEncoder::forward: prev_action A x LB, prev_reward 1 x LB, obs d_o x LB");
    input_.resize(input_dim(), obs.cols());
    input_.topRows(dims_.obs) = obs;
    input_.middleRows(dims_.obs, dims_.act) = prev_action;
    input_.bottomRows(1) = prev_reward;
    run(input_, batch, mean_, raw_variance_, variance_, compute);
  }

  void backward(ConstMatrixRef<S> d_mean, ConstMatrixRef<S> d_variance, const Compute& compute = Compute{}) {
    const Index K = config_.latent_dim;
    SIMBELIEF_ASSERT(d_mean.rows() == K && d_variance.rows() == K && d_mean.cols() == mean_.cols() &&
                         d_variance.cols() == mean_.cols(),
                     "SnailBeliefEncoder::backward: K x LB of the last forward()");
    d_out_.resize(2 * K, mean_.cols());
    d_out_.topRows(K) = d_mean;
    d_out_.bottomRows(K) = d_variance.cwiseProduct(raw_variance_.unaryExpr([](S x) { return sigmoid(x); }));
    d_features_ = head_.backward(d_out_, compute);
    const Index per_round = config_.dense_blocks;
    for (int round = 1; round >= 0; --round) {
      d_features_ = attentions_[std::size_t(round)].backward(d_features_, compute);
      for (Index j = per_round - 1; j >= 0; --j)
        d_features_ = blocks_[std::size_t(round * per_round + j)].backward(d_features_, compute);
    }
    embedding_.backward_parameters(d_features_, compute);
  }

  State initial_state(Index batch) const { return {Matrix<S>(input_dim(), 0), batch}; }

  /// Appends one input per sequence and reruns the causal pass over all inputs so far.
  void step(ConstMatrixRef<S> prev_action, ConstMatrixRef<S> prev_reward, ConstMatrixRef<S> obs, State& state,
            const Compute& compute = Compute{}) {
    const Index B = state.batch, k = state.inputs.cols();
    SIMBELIEF_ASSERT(obs.cols() == B && obs.rows() == dims_.obs, "SnailBeliefEncoder::step: d_o x B");
    state.inputs.conservativeResize(input_dim(), k + B);
    auto x = state.inputs.rightCols(B);
    x.topRows(dims_.obs) = obs;
    x.middleRows(dims_.obs, dims_.act) = prev_action;
    x.bottomRows(1) = prev_reward;
    run(state.inputs, B, acting_mean_, acting_raw_, acting_variance_, compute);
    step_mean_ = acting_mean_.rightCols(B);
    step_variance_ = acting_variance_.rightCols(B);
  }

  const Matrix<S>& mean() const noexcept { return mean_; }
  const Matrix<S>& variance() const noexcept { return variance_; }
  const Matrix<S>& step_mean() const noexcept { return step_mean_; }
  const Matrix<S>& step_variance() const noexcept { return step_variance_; }
  Index latent_dim() const noexcept { return config_.latent_dim; }
  const Config& config() const noexcept { return config_; }
  /// The head's input width (MetaCURE: 320).
  Index feature_dim() const noexcept { return head_.input_dim(); }

  std::size_t num_parameter_blocks() const noexcept { return 1 + blocks_.size() + 3 * attentions_.size() + 1; }
  Vector<S>& parameters(std::size_t i) { return block(i, true); }
  Vector<S>& gradients(std::size_t i) { return block(i, false); }
  void zero_grad() {
    for (std::size_t i = 0; i < num_parameter_blocks(); ++i) gradients(i).setZero();
  }

  template <class Archive>
  void serialize(Archive& ar) {
    for (std::size_t i = 0; i < num_parameter_blocks(); ++i)
      ar(("block" + std::to_string(i)).c_str(), parameters(i));
  }

 private:
  static typename BasicMLP<S>::Config embedding_config(const Config& c) {
    typename BasicMLP<S>::Config m{};
    m.hidden.assign(c.embedding.begin(), c.embedding.end() - 1);
    m.output_activation = Activation::relu;
    m.init = InitScheme::rlkit;
    return m;
  }
  // The head's input: the MLP's width plus two rounds of blocks and an attention each.
  static Index feature_channels(const Config& c) {
    return c.embedding.back() + 2 * (c.dense_blocks * c.filters + c.attention_dim);
  }
  static Config validated(Dims dims, Config c) {
    constexpr const char* where = "SnailBeliefEncoder::Config";
    detail::require(dims.obs > 0, "SnailBeliefEncoder", "dims.obs", "must be > 0", dims.obs);
    detail::require(dims.act > 0, "SnailBeliefEncoder", "dims.act", "must be > 0", dims.act);
    detail::require(!c.embedding.empty(), where, "embedding", "must name at least one width", c.embedding.size());
    for (Index w : c.embedding) detail::require(w > 0, where, "embedding", "widths must be > 0", w);
    detail::require(c.dense_blocks >= 1 && c.dense_blocks <= 30, where, "dense_blocks", "must be in [1, 30]",
                    c.dense_blocks);
    detail::require(c.filters > 0, where, "filters", "must be > 0", c.filters);
    detail::require(c.attention_dim > 0, where, "attention_dim", "must be > 0", c.attention_dim);
    detail::require(c.latent_dim > 0, where, "latent_dim", "must be > 0", c.latent_dim);
    return c;
  }
  Index input_dim() const noexcept { return dims_.obs + dims_.act + 1; }
  void run(const Matrix<S>& input, Index batch, Matrix<S>& mean, Matrix<S>& raw, Matrix<S>& variance,
           const Compute& compute) {
    const Matrix<S>* h = &embedding_.forward(input, compute);
    const Index per_round = config_.dense_blocks;
    for (std::size_t round = 0; round < 2; ++round) {
      for (Index j = 0; j < per_round; ++j) h = &blocks_[round * std::size_t(per_round) + std::size_t(j)].forward(*h, batch, compute);
      h = &attentions_[round].forward(*h, batch, compute);
    }
    const Matrix<S>& out = head_.forward(*h, compute);
    const Index K = config_.latent_dim;
    mean = out.topRows(K);
    raw = out.bottomRows(K);
    variance = raw.unaryExpr([](S x) { return softplus(x); });
  }
  Vector<S>& block(std::size_t i, bool parameters) {
    auto pick = [parameters](auto& m) -> Vector<S>& { return parameters ? m.parameters() : m.gradients(); };
    if (i == 0) return pick(embedding_);
    --i;
    const std::size_t per_round = std::size_t(config_.dense_blocks);
    for (std::size_t round = 0; round < 2; ++round) {
      if (i < per_round) return pick(blocks_[round * per_round + i]);
      i -= per_round;
      if (i < 3) {
        auto& a = attentions_[round];
        return i == 0 ? pick(a.query()) : (i == 1 ? pick(a.key()) : pick(a.value()));
      }
      i -= 3;
    }
    return pick(head_);
  }

  Config config_;
  Dims dims_;
  BasicMLP<S> embedding_, head_;  // the head is drawn before the blocks
  std::vector<BasicDenseBlock<S>> blocks_;
  std::vector<BasicCausalAttention<S>> attentions_;
  Matrix<S> input_, mean_, raw_variance_, variance_, d_out_, d_features_;
  Matrix<S> acting_mean_, acting_raw_, acting_variance_, step_mean_, step_variance_;
};

static_assert(CausalBeliefEncoder<SnailBeliefEncoder<float>>);

}  // namespace simbelief
