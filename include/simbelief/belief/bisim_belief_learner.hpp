// SPDX-License-Identifier: MIT
/// @file
/// @brief BisimBeliefLearner: the belief side of SimBelief — the VAE (specific belief b_r), the
/// latent belief psi_l (b_l) with its latent dynamics, bisimulation and KL losses, and the mixture
/// the agent conditions on, with the reference's gradient routing (docs/algorithm.md §1.2, §2, §3, §3.7).
#pragma once
#include <simbelief/belief/bisim_belief_learner_config.hpp>
#include <simbelief/belief/bisimulation.hpp>
#include <simbelief/belief/context_encoder.hpp>
#include <simbelief/belief/gaussian_mixture_belief.hpp>
#include <simbelief/belief/learner_types.hpp>
#include <simbelief/belief/vae.hpp>
#include <simbelief/core/batch.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/math.hpp>
#include <simbelief/detail/lanes.hpp>
#include <simbelief/detail/module_calls.hpp>
#include <simbelief/distributions/diagonal_gaussian.hpp>
#include <simbelief/model/latent_dynamics.hpp>
#include <simbelief/nn/batch_norm_mlp.hpp>
#include <simbelief/nn/gru.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/nn/parameters.hpp>
#include <simbelief/optim/block_adam.hpp>

#include <cmath>
#include <vector>

namespace simbelief {

/// The component types a BisimBeliefLearner is made of, with one scalar throughout.
template <class EncoderNet, class Dynamics, class Belief, class LatentNet, class RewardDecoderT>
concept BisimLearnerParts = RecurrentModule<EncoderNet> && LatentDynamicsModel<Dynamics> && MixtureBelief<Belief> &&
    Module<LatentNet> && SequenceRewardDecoder<RewardDecoderT> &&
    std::same_as<typename EncoderNet::Scalar, typename Dynamics::Scalar> &&
    std::same_as<typename Dynamics::Scalar, typename Belief::Scalar> &&
    std::same_as<typename Belief::Scalar, typename LatentNet::Scalar> &&
    std::same_as<typename LatentNet::Scalar, typename RewardDecoderT::Scalar>;

/// The SimBelief belief learner.
///
/// - Specific belief b_r = q_phi(h) from a GRU context encoder trained only by the VAE ELBO (§3.1).
/// - Latent belief b_l = psi_l(h) (MLP H -> 64 -> 64 -> 2K, log-variance clamped to [-10, 4]),
///   trained on stored h by L_dyn + L_bisim + L_KL in one summed step (D7), with psi_l's and g's
///   gradients clipped to norm 1 (§3.7 step 6). psi_l's losses never reach the GRU (h is stored).
/// - The agent sees x = [o, mixture(b_r, b_l)] (GaussianMixtureBelief).
/// Ablations: `latent_belief = false` (VariBAD-like: no psi_l, no latent losses, the agent sees
/// b_r only), `inverse_dynamics = false` (no L_I and no inverse term in the bisimulation target).
/// @code{.bib} @inproceedings{zhang2025simbelief, title={Learning Task Belief Similarity with Latent Dynamics for Meta-Reinforcement Learning}, booktitle={ICLR}, year={2025}} @endcode
/// Models BeliefLearner: the trainer drives it through begin_meta_episode / observe / agent_input /
/// store_row when acting, and prepare_agent_batch / update / rebuild_actor_input / sequence_update
/// when training.
/// @tparam EncoderNet models RecurrentModule (the context encoder's GRU)
/// @tparam Dynamics models LatentDynamicsModel, e.g. LatentDynamics<Reward, Transition, Inverse>
/// @tparam Belief models MixtureBelief, e.g. BasicGaussianMixtureBelief
/// @tparam LatentNet models Module: psi_l, H -> 2K (reference: MLP 64, 64)
/// @tparam RewardDecoderT models SequenceRewardDecoder: the VAE's p_phi
template <class EncoderNet = GRU, class Dynamics = LatentDynamics<MLP, MLP, BatchNormMLP>,
          class Belief = GaussianMixtureBelief, class LatentNet = BasicMLP<typename EncoderNet::Scalar>,
          class RewardDecoderT = BasicRewardDecoder<typename EncoderNet::Scalar>>
  requires BisimLearnerParts<EncoderNet, Dynamics, Belief, LatentNet, RewardDecoderT>
class BisimBeliefLearner {
 public:
  using Scalar = typename EncoderNet::Scalar;
  using S = Scalar;
  using Vae = VAE<EncoderNet, RewardDecoderT>;
  using Encoder = ContextEncoder<EncoderNet>;
  using State = typename Encoder::State;
  using UpdateStats = LatentStats;
  using SequenceStats = ElboStats;
  /// The belief while acting (batch 1), carried across the inner episodes of a meta-episode.
  struct ActingState {
    State h;                                    ///< the encoder's hidden state (H x 1)
    Matrix<S> mu_r, logvar_r, mu_l, logvar_l;   ///< b_r and b_l (K x 1)
  };

  using Config = BisimBeliefLearnerConfig<typename Vae::Config, typename Dynamics::Config, typename Belief::Config,
                                         typename LatentNet::Config>;

  BisimBeliefLearner(Dims dims, Config config, Rng& rng)
      : config_(validated(std::move(config))), dims_(dims), vae_(dims, config_.vae, rng),
        layout_{dims.obs, vae_.encoder().latent_dim(), vae_.encoder().hidden_dim()},
        latent_(layout_.hidden, 2 * layout_.latent, latent_network_config(config_), rng),
        dynamics_(dims, layout_.latent, dynamics_config(config_), rng),
        belief_(layout_.latent, layout_.hidden, belief_config(config_), rng),
        vae_optim_(vae_, config_.vae_optimizer),
        latent_optim_(latent_.parameters().size(), config_.latent_belief_optimizer),
        state_encoder_optim_(dynamics_, part_blocks(dynamics_, DynamicsPart::state_encoder), config_.state_encoder_optimizer),
        decoder_optim_(dynamics_, decoder_blocks(dynamics_), config_.decoder_optimizer),
        inverse_optim_(dynamics_, part_blocks(dynamics_, DynamicsPart::inverse), config_.inverse_optimizer),
        offset_optim_(belief_, config_.offset_optimizer) {}

  Index latent_dim() const noexcept { return layout_.latent; }
  Index hidden_dim() const noexcept { return layout_.hidden; }
  /// Width of the belief part of the agent's input (mixture mean and log-variance): 2K.
  Index belief_dim() const noexcept { return 2 * layout_.latent; }
  /// Width of the agent's input x = [o, mu_mix, logvar_mix].
  Index agent_input_dim() const noexcept { return dims_.obs + belief_dim(); }
  const AugmentedLayout& layout() const noexcept { return layout_; }
  /// Rows of what the policy buffers store per observation (the augmented layout): layout().size().
  Index stored_dim() const noexcept { return layout_.size(); }

  // ---- acting through ActingState (BeliefLearner) ---------------------------------------------
  /// The prior of a new meta-episode: h_0 = 0, b_r the encoder's prior, b_l = psi_l(h_0).
  void begin_meta_episode(ActingState& state) {
    start_acting(state);
    latent_belief(state.h, state.mu_l, state.logvar_l, Compute{});
  }
  /// The reference's evaluation prior (B8, docs/algorithm.md §8): as begin_meta_episode, but b_l
  /// starts at (0, 0) instead of psi_l(h_0).
  void reference_evaluation_prior(ActingState& state) {
    start_acting(state);
    state.mu_l.setZero(layout_.latent, 1);
    state.logvar_l.setZero(layout_.latent, 1);
  }
  /// The belief after (a, o', r): the GRU step (after zeroing h when `reset_first`), then b_r from
  /// its head and b_l = psi_l(h).
  void observe(ConstMatrixRef<S> action, ConstMatrixRef<S> next_obs, ConstMatrixRef<S> reward, bool reset_first,
               ActingState& state, const Compute& compute = Compute{}) {
    if (reset_first) state.h.setZero();
    encoder().step(action, next_obs, reward, state.h, compute);
    state.mu_r = encoder().step_mean();
    state.logvar_r = encoder().step_logvar();
    latent_belief(state.h, state.mu_l, state.logvar_l, compute);
  }
  /// x = [o; mixture(b_r, b_l)] for one observation under `state`.
  void agent_input(ConstMatrixRef<S> obs, const ActingState& state, Matrix<S>& x, const Compute& compute = Compute{}) {
    agent_input(obs, state.mu_r, state.logvar_r, state.mu_l, state.logvar_l, state.h, x, compute);
  }
  /// The stored row [o | mu_r | logvar_r | mu_l | logvar_l | h] (layout()).
  void store_row(ConstMatrixRef<S> obs, const ActingState& state, Matrix<S>& row) const {
    row.resize(layout_.size(), 1);
    row.block(0, 0, layout_.obs, 1) = obs;
    row.block(layout_.mu_r(), 0, layout_.latent, 1) = state.mu_r;
    row.block(layout_.lv_r(), 0, layout_.latent, 1) = state.logvar_r;
    row.block(layout_.mu_l(), 0, layout_.latent, 1) = state.mu_l;
    row.block(layout_.lv_l(), 0, layout_.latent, 1) = state.logvar_l;
    row.block(layout_.h(), 0, layout_.hidden, 1) = state.h;
  }

  // ---- acting -------------------------------------------------------------------------------
  /// b_l = psi_l(h) (no cache); with the latent-off ablation it is (0, 0).
  void latent_belief(ConstMatrixRef<S> h, Matrix<S>& mean, Matrix<S>& logvar, const Compute& compute = Compute{}) {
    if (!config_.latent_belief) {
      mean.setZero(layout_.latent, h.cols());
      logvar.setZero(layout_.latent, h.cols());
      return;
    }
    const Matrix<S>& out = detail::predict_or_forward(latent_, h, compute);
    mean = out.topRows(layout_.latent);
    logvar = out.bottomRows(layout_.latent).cwiseMax(S(config_.latent_logvar_min)).cwiseMin(S(config_.latent_logvar_max));
  }

  /// x = [o; mixture(b_r, b_l)] without caching (acting and evaluation).
  void agent_input(ConstMatrixRef<S> obs, ConstMatrixRef<S> mu_r, ConstMatrixRef<S> lv_r, ConstMatrixRef<S> mu_l,
                   ConstMatrixRef<S> lv_l, ConstMatrixRef<S> h, Matrix<S>& x, const Compute& compute = Compute{}) {
    belief_.predict(mu_r, lv_r, mu_l, lv_l, h, compute);
    assemble(obs, x);
  }

  // ---- RL-side training (docs/algorithm.md §3.7) ---------------------------------------------------------
  /// Step 1: x and x' for a batch of augmented rows, with the current psi_l evaluated on the stored
  /// h and h' (one cached forward over both, reused by latent_update).
  void build_agent_inputs(const Batch<S>& batch, Matrix<S>& x, Matrix<S>& x_next, const Compute& compute = Compute{}) {
    const Index n = batch.size();
    stacked_h_.resize(layout_.hidden, 2 * n);
    stacked_h_.leftCols(n) = batch.obs.middleRows(layout_.h(), layout_.hidden);
    stacked_h_.rightCols(n) = batch.next_obs.middleRows(layout_.h(), layout_.hidden);
    latent_forward(compute);
    belief_.predict(batch.next_obs.middleRows(layout_.mu_r(), layout_.latent),
                    batch.next_obs.middleRows(layout_.lv_r(), layout_.latent), mu_l_.rightCols(n), lv_l_.rightCols(n),
                    stacked_h_.rightCols(n), compute);
    assemble(batch.next_obs.topRows(dims_.obs), x_next);
    belief_.combine(batch.obs.middleRows(layout_.mu_r(), layout_.latent), batch.obs.middleRows(layout_.lv_r(), layout_.latent),
                    mu_l_.leftCols(n), lv_l_.leftCols(n), stacked_h_.leftCols(n), compute);
    assemble(batch.obs.topRows(dims_.obs), x);
  }

  /// Step 1 for the trainer: the agent's batch (x, a, r, x', terminal) from stored rows.
  void prepare_agent_batch(const Batch<S>& stored, Batch<S>& agent_batch, const Compute& compute = Compute{}) {
    build_agent_inputs(stored, agent_batch.obs, agent_batch.next_obs, compute);
    agent_batch.action = stored.action;
    agent_batch.reward = stored.reward;
    agent_batch.terminal = stored.terminal;
  }

  /// Steps 2-6 for the trainer (docs/algorithm.md §3.7): the critic step and the latent step on the
  /// rows of the last prepare_agent_batch. With an offset mode the critic step runs first with
  /// dL_Q/dx, which trains the offset network; otherwise it runs beside L_dyn where the trainer
  /// allows it (latent_update's `side`). `rng` is the latent step's own stream.
  template <class Critic>
    requires CriticStep<Critic, S>
  LatentStats update(const Batch<S>& batch, Index tasks, Index per_task, Rng& rng, Critic& critic,
                     const Compute& compute = Compute{}) {
    if (config_.belief.offset != OffsetMode::none) {  // the offset step needs the critic step's dL/dx first
      offset_critic_step(critic.run(true, compute), compute);
      return latent_update(batch, tasks, per_task, rng, compute);
    }
    if (critic.may_run_beside())
      return latent_update(batch, tasks, per_task, rng, [&](const Compute& c) { critic.run(false, c); }, compute);
    critic.run(false, compute);
    return latent_update(batch, tasks, per_task, rng, compute);
  }

  /// Offset modes: routes dL_Q/dx (from the critic step) into the offset network and steps it
  /// (paper eq. 9). psi_l's share of dL_Q is discarded, as in the reference.
  void offset_critic_step(ConstMatrixRef<S> d_x, const Compute& compute = Compute{}) {
    if (config_.belief.offset == OffsetMode::none) return;
    belief_.zero_grad();
    belief_.backward(d_x.middleRows(dims_.obs, layout_.latent),
                     d_x.middleRows(dims_.obs + layout_.latent, layout_.latent), compute);
    offset_optim_.step(belief_);
  }

  /// Steps 4-6: L_dyn, L_bisim and L_KL on the rows of the last build_agent_inputs, laid out
  /// task-major (`tasks` blocks of `per_task` rows) for the pairing, one summed step with psi_l and
  /// g clipped; then L_off. `side(c)` is other work that writes disjoint state (the trainer passes
  /// the critic step), to be run with the Compute `c` it is given: where `compute` has a lane
  /// (detail/lanes.hpp) it runs on the second core from the start, followed there by the
  /// bisimulation targets, beside the random draws and L_dyn; without one it runs after the draws
  /// and g(o), g(o') (the order cannot change a bit).
  template <class Side>
  LatentStats latent_update(const Batch<S>& batch, Index tasks, Index per_task, Rng& rng, Side&& side,
                            const Compute& compute);
  LatentStats latent_update(const Batch<S>& batch, Index tasks, Index per_task, Rng& rng,
                            const Compute& compute = Compute{}) {
    return latent_update(batch, tasks, per_task, rng, [](const Compute&) {}, compute);
  }

  /// The gradients of latent_update without any step: psi_l's gradients (`latent_network()`) and
  /// the dynamics' gradients are set (not accumulated). Requires build_agent_inputs on `batch`.
  /// The loss value is w_dyn L_dyn + w_bisim L_bisim + w_kl L_KL with the bisimulation target D
  /// treated as a constant (the reference's stop-gradient). `side`: see latent_update.
  template <class Side>
  double latent_gradients(const Batch<S>& batch, Index tasks, Index per_task, Rng& rng, LatentStats& stats,
                          Side&& side, const Compute& compute);
  double latent_gradients(const Batch<S>& batch, Index tasks, Index per_task, Rng& rng, LatentStats& stats,
                          const Compute& compute = Compute{}) {
    return latent_gradients(batch, tasks, per_task, rng, stats, [](const Compute&) {}, compute);
  }

  /// Step 7: x~ = [o, mixture(b_r, psi_l(h))] with the updated psi_l, for the actor step.
  void rebuild_actor_input(const Batch<S>& batch, Matrix<S>& x, const Compute& compute = Compute{}) {
    latent_belief(batch.obs.middleRows(layout_.h(), layout_.hidden), mu_act_, lv_act_, compute);
    belief_.predict(batch.obs.middleRows(layout_.mu_r(), layout_.latent), batch.obs.middleRows(layout_.lv_r(), layout_.latent),
                    mu_act_, lv_act_, batch.obs.middleRows(layout_.h(), layout_.hidden), compute);
    assemble(batch.obs.topRows(dims_.obs), x);
  }

  // ---- VAE ----------------------------------------------------------------------------------
  /// One ELBO step on whole meta-episodes (docs/algorithm.md §3.1); nothing else is touched.
  ElboStats vae_update(const SequenceBatch<S>& batch, Rng& rng, const Compute& compute = Compute{}) {
    vae_.zero_grad();
    const ElboStats stats = vae_.loss_and_gradients(batch, rng, compute);
    vae_optim_.step(vae_);
    return stats;
  }
  /// The sequence step of BeliefLearner: vae_update.
  ElboStats sequence_update(const SequenceBatch<S>& batch, Rng& rng, const Compute& compute = Compute{}) {
    return vae_update(batch, rng, compute);
  }

  Vae& vae() noexcept { return vae_; }
  Encoder& encoder() noexcept { return vae_.encoder(); }
  const Encoder& encoder() const noexcept { return vae_.encoder(); }
  LatentNet& latent_network() noexcept { return latent_; }
  const LatentNet& latent_network() const noexcept { return latent_; }
  Dynamics& dynamics() noexcept { return dynamics_; }
  Belief& belief() noexcept { return belief_; }
  const Belief& belief() const noexcept { return belief_; }
  const Config& config() const noexcept { return config_; }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("vae", vae_);
    if constexpr (requires { latent_.serialize(ar); }) ar("latent_network", latent_);
    else ar("latent_network", latent_.parameters());  // a Module without serialize(): its parameters
    ar("dynamics", dynamics_);
    ar("belief", belief_);
    ar("vae_optimizer", vae_optim_);
    ar("latent_optimizer", latent_optim_);
    ar("state_encoder_optimizer", state_encoder_optim_);
    ar("decoder_optimizer", decoder_optim_);
    ar("inverse_optimizer", inverse_optim_);
    ar("offset_optimizer", offset_optim_);
  }

 private:
  static Config validated(Config c);
  static typename LatentNet::Config latent_network_config(const Config& c) {
    typename LatentNet::Config net = c.latent_network;
    if constexpr (requires { net.hidden = c.latent_belief_hidden; }) net.hidden = c.latent_belief_hidden;
    return net;
  }
  void start_acting(ActingState& state) {
    state.h = encoder().initial_state(1);
    encoder().prior(1, state.mu_r, state.logvar_r);
  }
  static typename Dynamics::Config dynamics_config(const Config& c) {
    typename Dynamics::Config d = c.dynamics;
    if (!c.inverse_dynamics) d.inverse_weight = 0;  // no L_I (and no inverse term in the bisimulation target)
    return d;
  }
  static typename Belief::Config belief_config(const Config& c) {
    typename Belief::Config b = c.belief;
    if (!c.latent_belief) {  // the agent sees b_r only
      b.weight_specific = 1.0;
      b.weight_latent = 0.0;
    }
    return b;
  }
  static std::vector<std::size_t> part_blocks(const Dynamics& d, DynamicsPart part) {
    std::vector<std::size_t> out;
    for (std::size_t i = 0; i < d.num_parameter_blocks(); ++i)
      if (d.block_part(i) == part) out.push_back(i);
    return out;
  }
  static std::vector<std::size_t> decoder_blocks(const Dynamics& d) {
    std::vector<std::size_t> out;
    for (std::size_t i = 0; i < d.num_parameter_blocks(); ++i)
      if (d.block_part(i) == DynamicsPart::transition || d.block_part(i) == DynamicsPart::reward) out.push_back(i);
    return out;
  }

  void latent_forward(const Compute& compute) {
    const Index k = layout_.latent;
    if (!config_.latent_belief) {
      mu_l_.setZero(k, stacked_h_.cols());
      lv_l_.setZero(k, stacked_h_.cols());
      return;
    }
    const Matrix<S>& out = latent_.forward(stacked_h_, compute);
    mu_l_ = out.topRows(k);
    const S lo = S(config_.latent_logvar_min), hi = S(config_.latent_logvar_max);
    lv_l_ = out.bottomRows(k).cwiseMax(lo).cwiseMin(hi);
    lv_in_range_ = (out.bottomRows(k).array() >= lo && out.bottomRows(k).array() <= hi).template cast<S>().matrix();
  }
  void assemble(ConstMatrixRef<S> obs, Matrix<S>& x) const {
    x.resize(dims_.obs + 2 * layout_.latent, obs.cols());
    x.topRows(dims_.obs) = obs;
    x.middleRows(dims_.obs, layout_.latent) = belief_.mean();
    x.bottomRows(layout_.latent) = belief_.log_variance();
  }
  void accumulate_sample_gradient(const Matrix<S>& d_z, Index first, Index count, S weight);
  void bisim_reward_predictions(const Batch<S>& batch, Index n, const Compute& compute);
  double bisim_loss_and_sample_gradient(const Batch<S>& batch, Index n, const Compute& compute);
  void accumulate_bisim_gradient(Index n);
  double sum_latent_gradients(Index n, LatentStats& stats, const Compute& compute);

  Config config_;
  Dims dims_;
  Vae vae_;
  AugmentedLayout layout_;
  LatentNet latent_;
  Dynamics dynamics_;
  Belief belief_;
  BlockAdam<S> vae_optim_;
  BasicAdam<S> latent_optim_;
  BlockAdam<S> state_encoder_optim_, decoder_optim_, inverse_optim_, offset_optim_;
  Matrix<S> stacked_h_, mu_l_, lv_l_, lv_in_range_, d_latent_, eps_dyn_, z_dyn_, eps_bisim_, z_bisim_;
  Matrix<S> z_now_, z_next_, z_now_partner_, z_next_partner_, reward_i_, reward_j_, mean_i_, std_i_, mean_j_, std_j_;
  Matrix<S> inverse_i_, inverse_j_, distance_, d_z_bisim_, kl_, d_kl_, d_kl_mu_, d_kl_lv_;
  Matrix<S> std_l_;  // exp(0.5 lv_l) of the current update
  Matrix<S> mu_act_, lv_act_;
  std::vector<Index> partner_;
};

}  // namespace simbelief

#include <simbelief/belief/bisim_belief_learner_losses.hpp>

namespace simbelief {
static_assert(BeliefLearner<BisimBeliefLearner<>>);
}  // namespace simbelief
