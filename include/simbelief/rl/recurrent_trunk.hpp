// SPDX-License-Identifier: MIT
/// @file
/// @brief RecurrentTrunk<Rnn>: the history reader of RL²'s recurrent actor and critic: embeddings
/// of (a_{t-1}, r_{t-1}, o_t) feeding a recurrent net, whose state after input t is the trunk's
/// output at t.
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/nn/activation.hpp>
#include <simbelief/nn/mlp.hpp>

#include <array>
#include <cstddef>
#include <vector>

namespace simbelief {

/// The sizes of a RecurrentTrunk: three ReLU(Linear) embeddings (width 0 drops that input, as in
/// ContextEncoder) and the recurrent net's hidden size.
struct RecurrentTrunkConfig {
  Index action_embedding = 16;       ///< of a_{t-1} (pomdp-baselines' point robot: 0)
  Index reward_embedding = 16;       ///< of r_{t-1} (point robot: 8)
  Index observation_embedding = 32;  ///< of o_t
  Index hidden_dim = 128;            ///< the recurrent net's state
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, RecurrentTrunkConfig>
  friend void describe(V& v, Self& c) {
    v("action_embedding", c.action_embedding);
    v("reward_embedding", c.reward_embedding);
    v("observation_embedding", c.observation_embedding);
    v("hidden_dim", c.hidden_dim);
  }
};

/// Input t of a sequence is (a_{t-1}, r_{t-1}, o_t), with a_{-1} = 0 and r_{-1} = 0 (RL²'s input,
/// Duan et al. 2016, in pomdp-baselines' order): each goes through its ReLU(Linear) embedding, the
/// embeddings are concatenated in the order [a, r, o] and fed to Rnn from h_0 = 0. The output at
/// step t is the state after consuming input t (so output 0 has already seen o_0).
///
/// Layout (RecurrentModule): B sequences of L steps are matrices of L*B columns, column t*B + b =
/// step t of sequence b. Parameter blocks: the embeddings present (a, r, o order), then Rnn.
/// The inputs carry no gradient (they are data), so backward accumulates parameter gradients only.
/// @tparam Rnn models RecurrentModule (GRU, or GRUd for gradient checks)
template <RecurrentModule Rnn>
class RecurrentTrunk {
 public:
  using Scalar = typename Rnn::Scalar;
  using S = Scalar;
  using State = typename Rnn::State;  ///< hidden x B
  using Config = RecurrentTrunkConfig;

  RecurrentTrunk(Dims dims, Config config, typename Rnn::Config rnn_config, Rng& rng)
      : config_(validated(dims, config)), dims_(dims), embeddings_(make_embeddings(dims, config_, rng)),
        rnn_(input_width(config_), config_.hidden_dim, std::move(rnn_config), rng) {}

  /// Runs B sequences of L steps (prev_action A x LB, prev_reward 1 x LB, obs d_o x LB) from h_0 = 0
  /// and caches for backward. @returns the outputs, hidden x LB (column t*B + b: after input t).
  const Matrix<S>& forward(ConstMatrixRef<S> prev_action, ConstMatrixRef<S> prev_reward, ConstMatrixRef<S> obs,
                           Index batch, const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(batch > 0 && obs.rows() == dims_.obs && obs.cols() % batch == 0 && prev_reward.rows() == 1 &&
                         prev_reward.cols() == obs.cols() && prev_action.rows() == dims_.act &&
                         prev_action.cols() == obs.cols(),
                     "RecurrentTrunk::forward: prev_action A x LB, prev_reward 1 x LB, obs d_o x LB");
    const Index LB = obs.cols();
    input_.resize(input_width(config_), LB);
    Index row = 0;
    for (std::size_t e = 0; e < embeddings_.size(); ++e) {
      const Index w = embeddings_[e].output_dim();
      input_.middleRows(row, w) = embeddings_[e].forward(source(sources_[e], prev_action, prev_reward, obs), compute);
      row += w;
    }
    const Matrix<S>& states = rnn_.forward_sequence(input_, batch, compute);
    batch_ = batch;
    output_.resize(states.rows(), LB);
    output_ = states.rightCols(LB);
    return output_;
  }

  /// Back-propagates dL/d(output) (hidden x LB) of the last forward through Rnn (full BPTT) and
  /// the embeddings; accumulates parameter gradients.
  void backward(ConstMatrixRef<S> d_output, const Compute& compute = Compute{}) {
    const Index LB = output_.cols(), H = config_.hidden_dim;
    SIMBELIEF_ASSERT(d_output.rows() == H && d_output.cols() == LB,
                     "RecurrentTrunk::backward: d_output must be hidden x LB of the last forward");
    d_states_.resize(H, LB + batch_);
    d_states_.leftCols(batch_).setZero();  // h_0 is the constant 0
    d_states_.rightCols(LB) = d_output;
    const Matrix<S>& dx = rnn_.backward_sequence(d_states_, compute);
    Index row = 0;
    for (std::size_t e = 0; e < embeddings_.size(); ++e) {
      const Index w = embeddings_[e].output_dim();
      embeddings_[e].backward_parameters(dx.middleRows(row, w), compute);
      row += w;
    }
  }

  /// One acting step for B sequences: state <- Rnn(embed(prev_action, prev_reward, obs), state).
  /// No cache, no gradients, no allocation after the first call at a given B.
  const Matrix<S>& step(ConstMatrixRef<S> prev_action, ConstMatrixRef<S> prev_reward, ConstMatrixRef<S> obs,
                        State& state, const Compute& compute = Compute{}) {
    step_input_.resize(input_width(config_), obs.cols());
    Index row = 0;
    for (std::size_t e = 0; e < embeddings_.size(); ++e) {
      const Index w = embeddings_[e].output_dim();
      step_input_.middleRows(row, w) = embeddings_[e].predict(source(sources_[e], prev_action, prev_reward, obs), compute);
      row += w;
    }
    return rnn_.step(step_input_, state, compute);
  }

  State initial_state(Index batch) const { return rnn_.initial_state(batch); }

  std::size_t num_parameter_blocks() const noexcept { return embeddings_.size() + 1; }
  Vector<S>& parameters(std::size_t i) { return i < embeddings_.size() ? embeddings_[i].parameters() : rnn_.parameters(); }
  Vector<S>& gradients(std::size_t i) { return i < embeddings_.size() ? embeddings_[i].gradients() : rnn_.gradients(); }
  void zero_grad() {
    for (auto& e : embeddings_) e.zero_grad();
    rnn_.zero_grad();
  }
  Index hidden_dim() const noexcept { return config_.hidden_dim; }
  Index input_dim() const noexcept { return input_width(config_); }
  Dims dims() const noexcept { return dims_; }
  const Config& config() const noexcept { return config_; }

  template <class Archive>
  void serialize(Archive& ar) {
    static constexpr std::array<const char*, 3> names{"action_embedding", "reward_embedding", "observation_embedding"};
    for (std::size_t e = 0; e < embeddings_.size(); ++e)
      ar(names[static_cast<std::size_t>(sources_[e])], embeddings_[e].parameters());
    ar("rnn", rnn_);
  }

 private:
  static Config validated(Dims dims, Config c) {
    constexpr const char* where = "RecurrentTrunkConfig";
    detail::require(dims.obs > 0, "RecurrentTrunk", "dims.obs", "must be > 0", dims.obs);
    detail::require(dims.act > 0, "RecurrentTrunk", "dims.act", "must be > 0", dims.act);
    detail::require(c.action_embedding >= 0, where, "action_embedding", "must be >= 0", c.action_embedding);
    detail::require(c.reward_embedding >= 0, where, "reward_embedding", "must be >= 0", c.reward_embedding);
    detail::require(c.observation_embedding > 0, where, "observation_embedding",
                    "must be > 0 (the trunk must see the observation)", c.observation_embedding);
    detail::require(c.hidden_dim > 0, where, "hidden_dim", "must be > 0", c.hidden_dim);
    return c;
  }
  static Index input_width(const Config& c) noexcept {
    return c.action_embedding + c.reward_embedding + c.observation_embedding;
  }
  // The non-zero-width embeddings in the order a, r, o (the Rng order too).
  std::vector<BasicMLP<S>> make_embeddings(Dims dims, const Config& c, Rng& rng) {
    const std::array<Index, 3> in{dims.act, 1, dims.obs};
    const std::array<Index, 3> width{c.action_embedding, c.reward_embedding, c.observation_embedding};
    std::vector<BasicMLP<S>> out;
    for (int k = 0; k < 3; ++k) {
      const std::size_t u = static_cast<std::size_t>(k);
      if (width[u] == 0) continue;
      out.emplace_back(in[u], width[u],
                       typename BasicMLP<S>::Config{.hidden = {}, .output_activation = Activation::relu}, rng);
      sources_.push_back(k);
    }
    return out;
  }
  static ConstMatrixRef<S> source(int k, const ConstMatrixRef<S>& a, const ConstMatrixRef<S>& r,
                                  const ConstMatrixRef<S>& o) {
    return k == 0 ? a : (k == 1 ? r : o);
  }

  Config config_;
  Dims dims_;
  std::vector<int> sources_;  // per embedding: 0 action, 1 reward, 2 observation
  std::vector<BasicMLP<S>> embeddings_;
  Rnn rnn_;
  Index batch_ = 0;
  Matrix<S> input_, output_, d_states_, step_input_;
};

}  // namespace simbelief
