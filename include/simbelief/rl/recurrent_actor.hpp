// SPDX-License-Identifier: MIT
/// @file
/// @brief RecurrentActor<Net, Rnn>: RL²'s policy, a tanh-Gaussian head on a recurrent trunk over
/// the history and a shortcut embedding of the current observation.
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/rl/recurrent_trunk.hpp>
#include <simbelief/rl/tanh_gaussian_policy.hpp>

#include <cstddef>

namespace simbelief {

/// pi(a_t | history) = TanhGaussian(Net([h_t; e_t])): h_t is the RecurrentTrunk's output after
/// input (a_{t-1}, r_{t-1}, o_t), e_t = ReLU(Linear(o_t)) the shortcut (pomdp-baselines' "separate
/// RNN" actor). The recurrent state is the agent's whole task belief: RL² has no other.
///
/// Training runs whole sequences (layout of RecurrentTrunk); acting runs one step per call on an
/// explicit State that the caller resets (zero) at the start of a meta-episode only.
/// Parameter blocks: the trunk's (embeddings, Rnn), the shortcut, the policy head.
/// @tparam Net models Module (the head, and through TanhGaussianPolicy its output 2A)
/// @tparam Rnn models RecurrentModule
template <Module Net, RecurrentModule Rnn>
  requires std::same_as<typename Net::Scalar, typename Rnn::Scalar>
class RecurrentActor {
 public:
  using Scalar = typename Net::Scalar;
  using S = Scalar;
  using Trunk = RecurrentTrunk<Rnn>;
  using Head = TanhGaussianPolicy<Net>;
  using State = typename Rnn::State;

  struct Config {
    RecurrentTrunkConfig trunk{};
    typename Rnn::Config rnn{};
    Index shortcut_embedding = 32;  ///< width of ReLU(Linear(o_t)) beside h_t (pomdp-baselines: the observation embedding's)
    typename Head::Config policy{};  ///< the head on [h_t; e_t]
    template <class V, class Self>
      requires std::same_as<std::remove_const_t<Self>, Config>
    friend void describe(V& v, Self& c) {
      v("trunk", c.trunk);
      v("rnn", c.rnn);
      v("shortcut_embedding", c.shortcut_embedding);
      v("policy", c.policy);
    }
  };

  RecurrentActor(Dims dims, Config config, Rng& rng)
      : config_(validated(std::move(config))), dims_(dims), trunk_(dims, config_.trunk, config_.rnn, rng),
        shortcut_(dims.obs, config_.shortcut_embedding,
                  typename BasicMLP<S>::Config{.hidden = {}, .output_activation = Activation::relu}, rng),
        head_({.obs = config_.trunk.hidden_dim + config_.shortcut_embedding, .act = dims.act}, config_.policy, rng) {}

  /// a_t ~ pi(. | history_t) for B sequences of L steps, reparameterised, cached for backward.
  const PolicySample<S>& sample_sequence(ConstMatrixRef<S> prev_action, ConstMatrixRef<S> prev_reward,
                                         ConstMatrixRef<S> obs, Index batch, Rng& rng,
                                         const Compute& compute = Compute{}) {
    head_input(prev_action, prev_reward, obs, batch, compute);
    return head_.sample(x_, rng, compute);
  }

  /// As sample_sequence without the head's training cache (bootstrap targets); the trunk's cache is
  /// overwritten all the same.
  const PolicySample<S>& sample_sequence_detached(ConstMatrixRef<S> prev_action, ConstMatrixRef<S> prev_reward,
                                                  ConstMatrixRef<S> obs, Index batch, Rng& rng,
                                                  const Compute& compute = Compute{}) {
    head_input(prev_action, prev_reward, obs, batch, compute);
    return head_.sample_detached(x_, rng, compute);
  }

  /// A fresh reparameterised sample on the inputs of the last sample_sequence(_detached) call,
  /// cached for backward, without running the trunk again: valid while the parameters are unchanged.
  const PolicySample<S>& resample_sequence(Rng& rng, const Compute& compute = Compute{}) {
    return head_.sample(x_, rng, compute);
  }

  /// Accumulates every block's gradients from dL/da (A x LB) and dL/dlog pi (1 x LB) of the last
  /// sample_sequence, through the head, the shortcut and the trunk (BPTT).
  void backward_sequence(ConstMatrixRef<S> d_action, ConstMatrixRef<S> d_log_prob, const Compute& compute = Compute{}) {
    const Matrix<S>& dx = head_.backward(d_action, d_log_prob, compute);
    const Index H = config_.trunk.hidden_dim;
    shortcut_.backward_parameters(dx.bottomRows(config_.shortcut_embedding), compute);
    trunk_.backward(dx.topRows(H), compute);
  }

  /// Acting: advances `state` by one input per column and returns tanh(mean) (deterministic).
  const Matrix<S>& act_mean(ConstMatrixRef<S> prev_action, ConstMatrixRef<S> prev_reward, ConstMatrixRef<S> obs,
                            State& state, const Compute& compute = Compute{}) {
    step_input(prev_action, prev_reward, obs, state, compute);
    return head_.mean_action(step_x_, compute);
  }
  /// Acting: advances `state` and samples a ~ pi (collection).
  const PolicySample<S>& act_sample(ConstMatrixRef<S> prev_action, ConstMatrixRef<S> prev_reward,
                                    ConstMatrixRef<S> obs, State& state, Rng& rng, const Compute& compute = Compute{}) {
    step_input(prev_action, prev_reward, obs, state, compute);
    return head_.sample_detached(step_x_, rng, compute);
  }
  State initial_state(Index batch) const { return trunk_.initial_state(batch); }
  /// The head's input [h_t; e_t] of the last act_* call (hidden + shortcut x B).
  const Matrix<S>& last_step_input() const noexcept { return step_x_; }

  std::size_t num_parameter_blocks() const noexcept { return trunk_.num_parameter_blocks() + 2; }
  Vector<S>& parameters(std::size_t i) {
    const std::size_t n = trunk_.num_parameter_blocks();
    return i < n ? trunk_.parameters(i) : (i == n ? shortcut_.parameters() : head_.parameters());
  }
  Vector<S>& gradients(std::size_t i) {
    const std::size_t n = trunk_.num_parameter_blocks();
    return i < n ? trunk_.gradients(i) : (i == n ? shortcut_.gradients() : head_.gradients());
  }
  void zero_grad() {
    trunk_.zero_grad();
    shortcut_.zero_grad();
    head_.zero_grad();
  }
  Index action_dim() const noexcept { return dims_.act; }
  Index observation_dim() const noexcept { return dims_.obs; }
  Dims dims() const noexcept { return dims_; }
  const Config& config() const noexcept { return config_; }
  Trunk& trunk() noexcept { return trunk_; }
  Head& head() noexcept { return head_; }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("trunk", trunk_);
    ar("shortcut", shortcut_.parameters());
    ar("policy", head_);
  }

 private:
  static Config validated(Config c) {
    detail::require(c.shortcut_embedding > 0, "RecurrentActor::Config", "shortcut_embedding", "must be > 0",
                    c.shortcut_embedding);
    return c;
  }
  void head_input(ConstMatrixRef<S> prev_action, ConstMatrixRef<S> prev_reward, ConstMatrixRef<S> obs, Index batch,
                  const Compute& compute) {
    const Matrix<S>& h = trunk_.forward(prev_action, prev_reward, obs, batch, compute);
    const Index H = config_.trunk.hidden_dim;
    x_.resize(H + config_.shortcut_embedding, obs.cols());
    x_.topRows(H) = h;
    x_.bottomRows(config_.shortcut_embedding) = shortcut_.forward(obs, compute);
  }
  void step_input(ConstMatrixRef<S> prev_action, ConstMatrixRef<S> prev_reward, ConstMatrixRef<S> obs, State& state,
                  const Compute& compute) {
    const Matrix<S>& h = trunk_.step(prev_action, prev_reward, obs, state, compute);
    const Index H = config_.trunk.hidden_dim;
    step_x_.resize(H + config_.shortcut_embedding, obs.cols());
    step_x_.topRows(H) = h;
    step_x_.bottomRows(config_.shortcut_embedding) = shortcut_.predict(obs, compute);
  }

  Config config_;
  Dims dims_;
  Trunk trunk_;
  BasicMLP<S> shortcut_;
  Head head_;
  Matrix<S> x_, step_x_;
};

}  // namespace simbelief
