// SPDX-License-Identifier: MIT
/// @file
/// @brief ContextEncoder<Net>: the recurrent posterior q_phi(z | tau_{:t}) with its Gaussian heads (psi_r).
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/detail/module_calls.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/nn/activation.hpp>
#include <simbelief/nn/gru.hpp>
#include <simbelief/nn/mlp.hpp>

#include <array>
#include <cstddef>
#include <utility>
#include <vector>

namespace simbelief {

/// The context encoder of SimBelief (VariBAD's RNN encoder; docs/algorithm.md §1.1).
///
/// Each transition (a_t, o_{t+1}, r_t) is embedded by feature extractors ReLU(Linear(.)), in the
/// order action, state, reward; an extractor of width 0 is dropped from the concatenation entirely
/// (the reference's zero-width rule: the point robot's `action_embedding = 0` gives a GRU input of
/// 32 + 8 = 40). The concatenation feeds the recurrent Net (hidden H), and two linear heads read the
/// hidden state: mean = Linear(H -> K)(h), logvar = Linear(H -> K)(h), without clamp or activation.
/// At h_0 = 0 the heads give their biases: that is the prior belief.
///
/// Two modes:
/// - acting: `step(a, o', r, h)` advances the caller's hidden state in place (no cache, no
///   gradients, no allocation after the first call at a batch size) and leaves the belief in
///   `step_mean()` / `step_logvar()`. Resetting is the caller's job: multiply the columns of h by
///   0. The reference zeroes h at the BAMDP done *before* encoding the final transition of a
///   meta-episode (reset-before-encode, §8 B4), so the belief after that transition has seen it alone.
/// - training: `encode_sequence` runs S sequences of T steps from h_0 = 0 (layout of
///   RecurrentModule: column t*S + s is step t of sequence s) and caches for `backward_sequence`,
///   which back-propagates through the heads, the Net (full BPTT) and the extractors.
///
/// Parameter blocks, in this order: one per non-zero-width extractor (action, state, reward), the
/// Net, and the heads. The head block is one Linear(H -> 2K) whose output rows 0..K-1 are the mean
/// head and rows K..2K-1 the log-variance head (flat layout [W (2K x H, column-major), b (2K)]);
/// every extractor and the heads use torch-default init, the Net its own (GRU: orthogonal, zero bias).
///
/// @code{.bib}
/// @inproceedings{zintgraf2020varibad,
///   title = {VariBAD: A Very Good Method for Bayes-Adaptive Deep RL via Meta-Learning},
///   author = {Zintgraf, Luisa and Shiarlis, Kyriacos and Igl, Maximilian and Schulze, Sebastian and
///             Gal, Yarin and Hofmann, Katja and Whiteson, Shimon},
///   booktitle = {ICLR}, year = {2020}}
/// @endcode
/// @tparam Net models RecurrentModule, e.g. GRU (float) or GRUd (double, for gradient checks)
/// @throws ConfigError from the constructor on invalid dims or Config
template <RecurrentModule Net>
class ContextEncoder {
 public:
  using Scalar = typename Net::Scalar;
  using State = typename Net::State;
  using S = Scalar;

  struct Config {
    typename Net::Config net{};  ///< the recurrent block's own settings (GRU: orthogonal init)
    Index hidden_dim = 128;      ///< H, the recurrent hidden size (`aggregator_hidden_size`, 128 everywhere)
    Index latent_dim = 10;       ///< K, the belief dimension (`task_embedding_size`: 10 point/cheetah, 5 panda)
    Index action_embedding = 16; ///< width of ReLU(Linear(d_a)); 0 drops the action (point robot: 0)
    Index state_embedding = 32;  ///< width of ReLU(Linear(d_o)) of the next observation; 0 drops it
    Index reward_embedding = 16; ///< width of ReLU(Linear(1)) of the reward (point robot: 8); 0 drops it
    /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("net", c.net);
      v("hidden_dim", c.hidden_dim);
      v("latent_dim", c.latent_dim);
      v("action_embedding", c.action_embedding);
      v("state_embedding", c.state_embedding);
      v("reward_embedding", c.reward_embedding);
    }
  };

  /// @param dims dims.obs = d_o (the wrapped observation, done flag included), dims.act = d_a
  ContextEncoder(Dims dims, Config config, Rng& rng)
      : config_(validated(dims, std::move(config))),
        dims_(dims),
        extractors_(make_extractors(dims, config_, rng, sources_, offsets_)),
        net_(gru_input_width(config_), config_.hidden_dim, config_.net, rng),
        head_(config_.hidden_dim, 2 * config_.latent_dim, {.hidden = {}}, rng) {}

  // ---- acting ----

  /// A zero hidden state for `batch` parallel episodes.
  State initial_state(Index batch) const { return net_.initial_state(batch); }

  /// The belief at h = 0 (the heads' biases) for `batch` columns: mean and logvar become K x batch.
  void prior(Index batch, Matrix<S>& mean, Matrix<S>& logvar) const {
    const Index K = latent_dim();
    const Vector<S>& p = head_.parameters();
    mean.resize(K, batch);
    logvar.resize(K, batch);
    mean.colwise() = p.segment(p.size() - 2 * K, K);
    logvar.colwise() = p.tail(K);
  }

  /// Consumes one transition per column (action d_a x B, next_obs d_o x B, reward 1 x B) and updates
  /// h (hidden x B) in place; the new belief is then in step_mean() / step_logvar(). No cache, no
  /// gradients, no allocation after the first call with a given B. `action` is not read when
  /// action_embedding = 0.
  void step(ConstMatrixRef<S> action, ConstMatrixRef<S> next_obs, ConstMatrixRef<S> reward, State& h,
            const Compute& compute = Compute{}) {
    const Index B = next_obs.cols();
    step_input_.resize(input_dim(), B);
    for (std::size_t e = 0; e < extractors_.size(); ++e)
      step_input_.middleRows(offsets_[e], extractors_[e].output_dim()) =
          extractors_[e].predict(source(sources_[e], action, next_obs, reward), compute);
    const Matrix<S>& hidden = net_.step(step_input_, h, compute);
    const Matrix<S>& out = detail::predict_or_forward(head_, hidden, compute);
    step_mean_.resize(latent_dim(), B);
    step_logvar_.resize(latent_dim(), B);
    step_mean_ = out.topRows(latent_dim());
    step_logvar_ = out.bottomRows(latent_dim());
  }
  const Matrix<S>& step_mean() const noexcept { return step_mean_; }      ///< K x B, after step()
  const Matrix<S>& step_logvar() const noexcept { return step_logvar_; }  ///< K x B, after step()

  // ---- training ----

  /// Encodes `sequences` sequences of T steps: actions d_a x (T*S) (ignored when action_embedding
  /// = 0), next_obs d_o x (T*S), rewards 1 x (T*S), column t*S + s = transition t of sequence s.
  /// `reset` is a T x S mask multiplying h before step t consumes its input (0 = reset-before-encode)
  /// or an empty 0 x 0 matrix for none. Fills hidden(), mean(), logvar() and caches for backward.
  void encode_sequence(ConstMatrixRef<S> actions, ConstMatrixRef<S> next_obs, ConstMatrixRef<S> rewards,
                       Index sequences, ConstMatrixRef<S> reset, const Compute& compute = Compute{}) {
    SIMBELIEF_ASSERT(sequences > 0 && next_obs.rows() == dims_.obs && next_obs.cols() % sequences == 0 &&
                         rewards.rows() == 1 && rewards.cols() == next_obs.cols(),
                     "ContextEncoder::encode_sequence: next_obs d_o x (T*S), rewards 1 x (T*S)");
    SIMBELIEF_ASSERT(config_.action_embedding == 0 ||
                         (actions.rows() == dims_.act && actions.cols() == next_obs.cols()),
                     "ContextEncoder::encode_sequence: actions must be d_a x (T*S)");
    const Index TS = next_obs.cols(), K = latent_dim();
    sequences_ = sequences;
    input_.resize(input_dim(), TS);
    for (std::size_t e = 0; e < extractors_.size(); ++e)
      input_.middleRows(offsets_[e], extractors_[e].output_dim()) =
          extractors_[e].forward(source(sources_[e], actions, next_obs, rewards), compute);
    const Matrix<S>& states = net_.forward_sequence(input_, sequences, reset, compute);
    hidden_.resize(states.rows(), states.cols());
    hidden_ = states;
    const Matrix<S>& out = head_.forward(hidden_, compute);
    mean_.resize(K, out.cols());
    logvar_.resize(K, out.cols());
    mean_ = out.topRows(K);
    logvar_ = out.bottomRows(K);
  }

  const Matrix<S>& hidden() const noexcept { return hidden_; }  ///< H x (T+1)S, h_0 = 0 first
  const Matrix<S>& mean() const noexcept { return mean_; }      ///< K x (T+1)S; column t*S+s after t transitions
  const Matrix<S>& logvar() const noexcept { return logvar_; }  ///< K x (T+1)S; t = 0 is the prior
  Index sequences() const noexcept { return sequences_; }       ///< S of the last encode_sequence

  /// Back-propagates dL/dmean and dL/dlogvar (K x (T+1)S each) of the last encode_sequence through
  /// the heads, the Net (BPTT) and the extractors; accumulates into every block's gradients.
  void backward_sequence(ConstMatrixRef<S> d_mean, ConstMatrixRef<S> d_logvar, const Compute& compute = Compute{}) {
    const Matrix<S> none;  // 0 x 0, allocates nothing
    backward_sequence(d_mean, d_logvar, none, compute);
  }

  /// As above, plus an extra dL/dhidden (H x (T+1)S, or empty) for losses that read hidden() directly.
  void backward_sequence(ConstMatrixRef<S> d_mean, ConstMatrixRef<S> d_logvar, ConstMatrixRef<S> d_hidden,
                         const Compute& compute = Compute{}) {
    const Index K = latent_dim(), cols = mean_.cols();
    SIMBELIEF_ASSERT(d_mean.rows() == K && d_mean.cols() == cols && d_logvar.rows() == K && d_logvar.cols() == cols,
                     "ContextEncoder::backward_sequence: d_mean and d_logvar must be K x (T+1)S");
    SIMBELIEF_ASSERT(d_hidden.size() == 0 || (d_hidden.rows() == hidden_dim() && d_hidden.cols() == cols),
                     "ContextEncoder::backward_sequence: d_hidden must be H x (T+1)S or empty");
    d_head_.resize(2 * K, cols);
    d_head_.topRows(K) = d_mean;
    d_head_.bottomRows(K) = d_logvar;
    const Matrix<S>* dh = &head_.backward(d_head_, compute);
    if (d_hidden.size() != 0) {
      d_states_.resize(dh->rows(), dh->cols());
      d_states_ = *dh + d_hidden;
      dh = &d_states_;
    }
    const Matrix<S>& dx = net_.backward_sequence(*dh, compute);
    for (std::size_t e = 0; e < extractors_.size(); ++e)
      extractors_[e].backward_parameters(dx.middleRows(offsets_[e], extractors_[e].output_dim()), compute);
  }

  // ---- parameters ----

  /// Extractors (action, state, reward; zero-width ones absent), then the Net, then the heads.
  std::size_t num_parameter_blocks() const noexcept { return extractors_.size() + 2; }
  Vector<S>& parameters(std::size_t i) {
    if (i < extractors_.size()) return extractors_[i].parameters();
    return i == extractors_.size() ? net_.parameters() : head_.parameters();
  }
  const Vector<S>& parameters(std::size_t i) const {
    if (i < extractors_.size()) return extractors_[i].parameters();
    return i == extractors_.size() ? net_.parameters() : head_.parameters();
  }
  Vector<S>& gradients(std::size_t i) {
    if (i < extractors_.size()) return extractors_[i].gradients();
    return i == extractors_.size() ? net_.gradients() : head_.gradients();
  }
  void zero_grad() {
    for (BasicMLP<S>& e : extractors_) e.zero_grad();
    net_.zero_grad();
    head_.zero_grad();
  }

  Index latent_dim() const noexcept { return config_.latent_dim; }
  Index hidden_dim() const noexcept { return config_.hidden_dim; }
  Index input_dim() const noexcept { return gru_input_width(config_); }  ///< width of the Net's input
  Dims dims() const noexcept { return dims_; }
  const Config& config() const noexcept { return config_; }
  const Net& net() const noexcept { return net_; }

  template <class Archive>
  void serialize(Archive& ar) {
    static constexpr std::array<const char*, 3> names{"action_embedding", "state_embedding", "reward_embedding"};
    for (std::size_t e = 0; e < extractors_.size(); ++e) ar(names[static_cast<std::size_t>(sources_[e])], extractors_[e]);
    ar("net", net_);
    ar("head", head_);
  }

 private:
  static Config validated(Dims dims, Config c) {
    constexpr const char* where = "ContextEncoder::Config";
    detail::require(dims.obs > 0, "ContextEncoder", "dims.obs", "must be > 0", dims.obs);
    detail::require(c.hidden_dim > 0, where, "hidden_dim", "must be > 0", c.hidden_dim);
    detail::require(c.latent_dim > 0, where, "latent_dim", "must be > 0", c.latent_dim);
    detail::require(c.action_embedding >= 0, where, "action_embedding", "must be >= 0", c.action_embedding);
    detail::require(c.state_embedding >= 0, where, "state_embedding", "must be >= 0", c.state_embedding);
    detail::require(c.reward_embedding >= 0, where, "reward_embedding", "must be >= 0", c.reward_embedding);
    detail::require(gru_input_width(c) > 0, where, "action_embedding + state_embedding + reward_embedding",
                    "must be > 0", gru_input_width(c));
    detail::require(c.action_embedding == 0 || dims.act > 0, "ContextEncoder", "dims.act",
                    "must be > 0 when action_embedding > 0", dims.act);
    return c;
  }

  static Index gru_input_width(const Config& c) noexcept {
    return c.action_embedding + c.state_embedding + c.reward_embedding;
  }

  // Builds the non-zero-width extractors in the order action, state, reward (the Rng order too).
  static std::vector<BasicMLP<S>> make_extractors(Dims dims, const Config& c, Rng& rng, std::vector<int>& sources,
                                                  std::vector<Index>& offsets) {
    const std::array<Index, 3> in{dims.act, dims.obs, 1};
    const std::array<Index, 3> width{c.action_embedding, c.state_embedding, c.reward_embedding};
    std::vector<BasicMLP<S>> out;
    Index row = 0;
    for (int k = 0; k < 3; ++k) {
      const std::size_t u = static_cast<std::size_t>(k);
      if (width[u] == 0) continue;
      out.emplace_back(in[u], width[u],
                       typename BasicMLP<S>::Config{.hidden = {}, .output_activation = Activation::relu}, rng);
      sources.push_back(k);
      offsets.push_back(row);
      row += width[u];
    }
    return out;
  }

  static ConstMatrixRef<S> source(int k, const ConstMatrixRef<S>& a, const ConstMatrixRef<S>& o,
                                  const ConstMatrixRef<S>& r) {
    return k == 0 ? a : (k == 1 ? o : r);
  }

  Config config_;
  Dims dims_;
  std::vector<int> sources_;     // per extractor: 0 action, 1 state, 2 reward
  std::vector<Index> offsets_;   // per extractor: first row in the Net input
  std::vector<BasicMLP<S>> extractors_;
  Net net_;
  BasicMLP<S> head_;             // Linear(H -> 2K): [mean; logvar]
  Index sequences_ = 0;
  Matrix<S> input_, hidden_, mean_, logvar_, d_head_, d_states_;  // training cache and scratch
  Matrix<S> step_input_, step_mean_, step_logvar_;                // acting scratch
};

static_assert(ParameterBlocks<ContextEncoder<GRU>>);
static_assert(ParameterBlocks<ContextEncoder<GRUd>>);

}  // namespace simbelief
