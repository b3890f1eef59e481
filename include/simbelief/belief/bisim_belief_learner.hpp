// SPDX-License-Identifier: MIT
/// @file
/// @brief BisimBeliefLearner: the belief side of SimBelief — the VAE (specific belief b_r), the
/// latent belief psi_l (b_l) with its latent dynamics, bisimulation and KL losses, and the mixture
/// the agent conditions on, with the reference's gradient routing (spec §1.2, §2, §3, §3.7).
#pragma once
#include <simbelief/belief/bisimulation.hpp>
#include <simbelief/belief/context_encoder.hpp>
#include <simbelief/belief/gaussian_mixture_belief.hpp>
#include <simbelief/belief/vae.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/detail/lanes.hpp>
#include <simbelief/detail/product_precision.hpp>
#include <simbelief/distributions/diagonal_gaussian.hpp>
#include <simbelief/model/latent_dynamics.hpp>
#include <simbelief/nn/batch_norm_mlp.hpp>
#include <simbelief/nn/gru.hpp>
#include <simbelief/nn/mlp.hpp>
#include <simbelief/nn/parameters.hpp>
#include <simbelief/optim/block_adam.hpp>
#include <simbelief/rl/replay_buffer.hpp>

#include <cmath>
#include <vector>

namespace simbelief {

/// What one latent-belief update reports.
struct LatentStats {
  double transition = 0, reward = 0, inverse = 0;  ///< parts of L_dyn (paper eq. 4)
  double dynamics = 0;                             ///< L_dyn
  double bisim = 0;                                ///< L_bisim (paper eq. 5)
  double kl = 0;                                   ///< L_KL = mean KL(b_l || b_r) (paper eq. 8)
  double offset = 0;                               ///< L_off (spec §3.5)
  double latent_grad_norm = 0, state_encoder_grad_norm = 0;  ///< before clipping
  bool finite = true;
};

/// Row layout of the augmented observation stored in the policy buffers (spec §2):
/// [o (d_o) | mu_r (K) | logvar_r (K) | mu_l (K) | logvar_l (K) | h (H)].
struct AugmentedLayout {
  Index obs = 0, latent = 0, hidden = 0;
  Index mu_r() const { return obs; }
  Index lv_r() const { return obs + latent; }
  Index mu_l() const { return obs + 2 * latent; }
  Index lv_l() const { return obs + 3 * latent; }
  Index h() const { return obs + 4 * latent; }
  Index size() const { return obs + 4 * latent + hidden; }
};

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
/// @tparam EncoderNet models RecurrentModule (the context encoder's GRU)
/// @tparam Dynamics a LatentDynamics<Reward, Transition, Inverse>
/// @tparam Belief a BasicGaussianMixtureBelief
template <RecurrentModule EncoderNet = GRU, class Dynamics = LatentDynamics<MLP, MLP, BatchNormMLP>,
          class Belief = GaussianMixtureBelief>
  requires std::same_as<typename EncoderNet::Scalar, typename Dynamics::Scalar> &&
           std::same_as<typename Dynamics::Scalar, typename Belief::Scalar>
class BisimBeliefLearner {
 public:
  using Scalar = typename EncoderNet::Scalar;
  using S = Scalar;
  using Vae = VAE<EncoderNet>;
  using Encoder = ContextEncoder<EncoderNet>;
  using State = typename Encoder::State;

  struct Config {
    typename Vae::Config vae{};            ///< context encoder, reward decoder, ELBO weights
    typename Dynamics::Config dynamics{};  ///< g, T_l, R_l, I_l
    typename Belief::Config belief{};      ///< mixture weights and offset mode
    std::vector<Index> latent_belief_hidden{64, 64};  ///< psi_l trunk (reference 64, 64)
    double latent_logvar_min = -10;        ///< psi_l log-variance clamp
    double latent_logvar_max = 4;
    AdamConfig vae_optimizer{.lr = 1e-3};  ///< encoder + p_phi (vae_lr: 1e-3 point/panda, 3e-4 cheetah)
    AdamConfig latent_belief_optimizer{};  ///< psi_l (3e-4)
    AdamConfig state_encoder_optimizer{};  ///< g (3e-4)
    AdamConfig decoder_optimizer{.lr = 1e-3};  ///< T_l and R_l (the reference uses vae_lr)
    AdamConfig inverse_optimizer{.weight_decay = 1e-5};  ///< I_l (3e-4, coupled wd 1e-5)
    AdamConfig offset_optimizer{};         ///< offset network (3e-4)
    double latent_belief_clip_norm = 1.0;  ///< global grad-norm clip of psi_l (0 = off)
    double state_encoder_clip_norm = 1.0;  ///< global grad-norm clip of g (0 = off)
    BisimLossForm bisim_form = BisimLossForm::global_norm;  ///< reference: global norm match
    BisimW2 bisim_w2 = BisimW2::per_dimension;              ///< reference: per-dimension W2
    BisimPairing bisim_pairing = BisimPairing::task_reversal; ///< reference: task-axis reversal
    double dynamics_weight = 1.0;          ///< weight of L_dyn (reference 1)
    double bisim_weight = 1.0;             ///< weight of L_bisim (reference 1)
    double kl_weight = 1.0;                ///< weight of L_KL (reference 1)
    bool latent_belief = true;             ///< false: the latent-off ablation
    bool inverse_dynamics = true;          ///< false: the inverse-off ablation
    bool offset_kl_loss = true;            ///< train the offset net by L_off (the reference does)
    /// With offset mode `none` the offset net reaches nothing (spec §3.5), yet the reference still
    /// trains it by L_off. true repeats that work (and so the offset net's weights in checkpoints);
    /// false (default) skips it, which changes no other number and saves about 6% of an RL update.
    bool train_unused_offset = false;
  };

  BisimBeliefLearner(Dims dims, Config config, Rng& rng)
      : config_(validated(std::move(config))), dims_(dims), vae_(dims, config_.vae, rng),
        layout_{dims.obs, vae_.encoder().latent_dim(), vae_.encoder().hidden_dim()},
        latent_(layout_.hidden, 2 * layout_.latent, {.hidden = config_.latent_belief_hidden}, rng),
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

  // ---- acting -------------------------------------------------------------------------------
  /// b_l = psi_l(h) (no cache); with the latent-off ablation it is (0, 0).
  void latent_belief(ConstMatrixRef<S> h, Matrix<S>& mean, Matrix<S>& logvar) {
    if (!config_.latent_belief) {
      mean.setZero(layout_.latent, h.cols());
      logvar.setZero(layout_.latent, h.cols());
      return;
    }
    const Matrix<S>& out = latent_.predict(h);
    mean = out.topRows(layout_.latent);
    logvar = out.bottomRows(layout_.latent).cwiseMax(S(config_.latent_logvar_min)).cwiseMin(S(config_.latent_logvar_max));
  }

  /// x = [o; mixture(b_r, b_l)] without caching (acting and evaluation).
  void agent_input(ConstMatrixRef<S> obs, ConstMatrixRef<S> mu_r, ConstMatrixRef<S> lv_r, ConstMatrixRef<S> mu_l,
                   ConstMatrixRef<S> lv_l, ConstMatrixRef<S> h, Matrix<S>& x) {
    belief_.predict(mu_r, lv_r, mu_l, lv_l, h);
    assemble(obs, x);
  }

  // ---- RL-side training (spec §3.7) ---------------------------------------------------------
  /// Step 1: x and x' for a batch of augmented rows, with the current psi_l evaluated on the stored
  /// h and h' (one cached forward over both, reused by latent_update).
  void build_agent_inputs(const Batch<S>& batch, Matrix<S>& x, Matrix<S>& x_next) {
    const Index n = batch.size();
    stacked_h_.resize(layout_.hidden, 2 * n);
    stacked_h_.leftCols(n) = batch.obs.middleRows(layout_.h(), layout_.hidden);
    stacked_h_.rightCols(n) = batch.next_obs.middleRows(layout_.h(), layout_.hidden);
    latent_forward();
    belief_.predict(batch.next_obs.middleRows(layout_.mu_r(), layout_.latent),
                    batch.next_obs.middleRows(layout_.lv_r(), layout_.latent), mu_l_.rightCols(n), lv_l_.rightCols(n),
                    stacked_h_.rightCols(n));
    assemble(batch.next_obs.topRows(dims_.obs), x_next);
    belief_.combine(batch.obs.middleRows(layout_.mu_r(), layout_.latent), batch.obs.middleRows(layout_.lv_r(), layout_.latent),
                    mu_l_.leftCols(n), lv_l_.leftCols(n), stacked_h_.leftCols(n));
    assemble(batch.obs.topRows(dims_.obs), x);
  }

  /// Offset modes: routes dL_Q/dx (from the critic step) into the offset network and steps it
  /// (paper eq. 9). psi_l's share of dL_Q is discarded, as in the reference.
  void offset_critic_step(ConstMatrixRef<S> d_x) {
    if (config_.belief.offset == OffsetMode::none) return;
    belief_.zero_grad();
    belief_.backward(d_x.middleRows(dims_.obs, layout_.latent), d_x.middleRows(dims_.obs + layout_.latent, layout_.latent));
    offset_optim_.step(belief_);
  }

  /// Steps 4-6: L_dyn, L_bisim and L_KL on the rows of the last build_agent_inputs, laid out
  /// task-major (`tasks` blocks of `per_task` rows) for the pairing, one summed step with psi_l and
  /// g clipped; then L_off. `side` is other work that writes disjoint state (the trainer passes the
  /// critic step): with a lane bound (detail/lanes.hpp) it runs on the second core from the start,
  /// followed there by the bisimulation targets, beside the random draws and L_dyn; without one it
  /// runs after the draws and g(o), g(o') (the order cannot change a bit).
  template <class Side>
  LatentStats latent_update(const Batch<S>& batch, Index tasks, Index per_task, Rng& rng, Side&& side) {
    LatentStats stats;
    if (config_.offset_kl_loss && (config_.belief.offset != OffsetMode::none || config_.train_unused_offset)) {
      belief_.zero_grad();
      stats.offset = belief_.offset_loss_and_gradients(stacked_h_.leftCols(batch.size()),
                                                       batch.obs.middleRows(layout_.mu_r(), layout_.latent),
                                                       batch.obs.middleRows(layout_.lv_r(), layout_.latent));
      offset_optim_.step(belief_);
    }
    if (!config_.latent_belief) {
      side();
      return stats;
    }
    latent_gradients(batch, tasks, per_task, rng, stats, side);
    stats.latent_grad_norm = double(latent_.gradients().norm());
    if (config_.latent_belief_clip_norm > 0) clip_by_global_norm(latent_.gradients(), S(config_.latent_belief_clip_norm));
    latent_optim_.step(latent_.parameters(), latent_.gradients());
    stats.state_encoder_grad_norm = state_encoder_optim_.step(dynamics_, config_.state_encoder_clip_norm);
    decoder_optim_.step(dynamics_);
    if (config_.inverse_dynamics) inverse_optim_.step(dynamics_);
    stats.finite = std::isfinite(stats.dynamics) && std::isfinite(stats.bisim) && std::isfinite(stats.kl) &&
                   std::isfinite(stats.latent_grad_norm) && std::isfinite(stats.state_encoder_grad_norm) &&
                   std::isfinite(stats.offset);
    return stats;
  }
  LatentStats latent_update(const Batch<S>& batch, Index tasks, Index per_task, Rng& rng) {
    return latent_update(batch, tasks, per_task, rng, [] {});
  }

  /// The gradients of latent_update without any step: psi_l's gradients (`latent_network()`) and
  /// the dynamics' gradients are set (not accumulated). Requires build_agent_inputs on `batch`.
  /// The loss value is w_dyn L_dyn + w_bisim L_bisim + w_kl L_KL with the bisimulation target D
  /// treated as a constant (the reference's stop-gradient). `side`: see latent_update.
  template <class Side>
  double latent_gradients(const Batch<S>& batch, Index tasks, Index per_task, Rng& rng, LatentStats& stats,
                          Side&& side) {
    const Index n = batch.size(), k = layout_.latent;
    SIMBELIEF_ASSERT(stacked_h_.cols() == 2 * n && tasks * per_task == n, "latent_update: call build_agent_inputs first");
    const auto obs = batch.obs.topRows(dims_.obs);
    const auto next_obs = batch.next_obs.topRows(dims_.obs);
    const auto mu_r = batch.obs.middleRows(layout_.mu_r(), k);
    const auto lv_r = batch.obs.middleRows(layout_.lv_r(), k);
    // The side job (the trainer's critic step) needs nothing from here, so with a lane bound it
    // starts at once, beside the draws and g(o), g(o'); the bisimulation targets then follow it on
    // the lane (they need g(o), g(o') and the dynamics' parameters before the step, through the
    // predict paths with their own buffers) beside the rest of L_dyn. The gradients are summed
    // afterwards in one fixed order. With float32 products the targets' two R_l predictions run on
    // the main side, before the gate: there the lane's share (critic step + targets) was the longer
    // one by about 2 ms at reference sizes; with bfloat16 products the critic step is faster and
    // the shares are even without the move (benchmarks.md). The place changes no bit.
    DynamicsStats dyn;
    const bool rewards_on_main = detail::thread_product_precision() == ProductPrecision::float32;
    detail::run_beside_gated(
        side,
        [&] {
          if (!rewards_on_main) bisim_reward_predictions(batch, n);
          stats.bisim = bisim_loss_and_sample_gradient(batch, n);
        },
        [&] {
          // Every random draw first, in the reference's order: z ~ b_l(h), z' ~ b_l(h') for L_dyn,
          // fresh samples for L_bisim, then the pairing.
          // exp(0.5 lv_l) once for both draws and both sample gradients (the same floats each time).
          std_l_.resize(k, 2 * n);
          for (Index i = 0; i < std_l_.size(); ++i) std_l_.data()[i] = std::exp(S(0.5) * lv_l_.data()[i]);
          sample_diagonal_gaussian_from_std<S>(mu_l_, std_l_, rng, eps_dyn_, z_dyn_);
          sample_diagonal_gaussian_from_std<S>(mu_l_, std_l_, rng, eps_bisim_, z_bisim_);
          bisim_partners(tasks, per_task, config_.bisim_pairing, rng, partner_);
          dynamics_.zero_grad();
          dynamics_.encode_states(obs, next_obs);
          if (rewards_on_main) bisim_reward_predictions(batch, n);
        },
        [&] {
          dyn = dynamics_.loss_and_gradients_encoded(batch.action, batch.reward, z_dyn_.leftCols(n),
                                                     z_dyn_.rightCols(n));
          // L_KL = mean over rows and K of KL(b_l || b_r), b_r from the buffer (constant).
          kl_diagonal_gaussian<S>(mu_l_.leftCols(n), lv_l_.leftCols(n), mu_r, lv_r, kl_);
          d_kl_.setConstant(k, n, S(config_.kl_weight / double(k * n)));
          kl_diagonal_gaussian_backward_first<S>(mu_l_.leftCols(n), lv_l_.leftCols(n), mu_r, lv_r, d_kl_, d_kl_mu_,
                                                 d_kl_lv_);
        });
    stats.transition = dyn.transition;
    stats.reward = dyn.reward;
    stats.inverse = dyn.inverse;
    stats.dynamics = dyn.total;
    stats.kl = double(kl_.mean());

    // dL/d[mu_l, lv_l] over [h, h']: L_dyn's share, then L_bisim's, then L_KL's.
    d_latent_.setZero(2 * k, 2 * n);
    if (config_.dynamics_weight != 1.0)
      for (std::size_t b = 0; b < dynamics_.num_parameter_blocks(); ++b) dynamics_.gradients(b) *= S(config_.dynamics_weight);
    accumulate_sample_gradient(dynamics_.grad_z(), 0, n, S(config_.dynamics_weight));
    accumulate_sample_gradient(dynamics_.grad_z_next(), n, n, S(config_.dynamics_weight));
    accumulate_bisim_gradient(n);
    d_latent_.topLeftCorner(k, n) += d_kl_mu_;
    d_latent_.bottomLeftCorner(k, n) += d_kl_lv_;

    // Through the log-variance clamp, then one backward of psi_l over [h, h'].
    d_latent_.bottomRows(k).array() *= lv_in_range_.array();
    latent_.zero_grad();
    latent_.backward_parameters(d_latent_);
    return config_.dynamics_weight * stats.dynamics + config_.bisim_weight * stats.bisim + config_.kl_weight * stats.kl;
  }
  double latent_gradients(const Batch<S>& batch, Index tasks, Index per_task, Rng& rng, LatentStats& stats) {
    return latent_gradients(batch, tasks, per_task, rng, stats, [] {});
  }

  /// Step 7: x~ = [o, mixture(b_r, psi_l(h))] with the updated psi_l, for the actor step.
  void rebuild_actor_input(const Batch<S>& batch, Matrix<S>& x) {
    latent_belief(batch.obs.middleRows(layout_.h(), layout_.hidden), mu_act_, lv_act_);
    belief_.predict(batch.obs.middleRows(layout_.mu_r(), layout_.latent), batch.obs.middleRows(layout_.lv_r(), layout_.latent),
                    mu_act_, lv_act_, batch.obs.middleRows(layout_.h(), layout_.hidden));
    assemble(batch.obs.topRows(dims_.obs), x);
  }

  // ---- VAE ----------------------------------------------------------------------------------
  /// One ELBO step on whole meta-episodes (spec §3.1); nothing else is touched.
  ElboStats vae_update(const SequenceBatch<S>& batch, Rng& rng) {
    vae_.zero_grad();
    const ElboStats stats = vae_.loss_and_gradients(batch, rng);
    vae_optim_.step(vae_);
    return stats;
  }

  Vae& vae() noexcept { return vae_; }
  Encoder& encoder() noexcept { return vae_.encoder(); }
  const Encoder& encoder() const noexcept { return vae_.encoder(); }
  BasicMLP<S>& latent_network() noexcept { return latent_; }
  const BasicMLP<S>& latent_network() const noexcept { return latent_; }
  Dynamics& dynamics() noexcept { return dynamics_; }
  Belief& belief() noexcept { return belief_; }
  const Belief& belief() const noexcept { return belief_; }
  const Config& config() const noexcept { return config_; }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("vae", vae_);
    ar("latent_network", latent_);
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
  static Config validated(Config c) {
    constexpr const char* where = "BisimBeliefLearner::Config";
    detail::require(c.latent_logvar_min < c.latent_logvar_max, where, "latent_logvar_max",
                    "must exceed latent_logvar_min", c.latent_logvar_max);
    detail::require(c.latent_belief_clip_norm >= 0, where, "latent_belief_clip_norm", "must be >= 0 (0 = off)",
                    c.latent_belief_clip_norm);
    detail::require(c.state_encoder_clip_norm >= 0, where, "state_encoder_clip_norm", "must be >= 0 (0 = off)",
                    c.state_encoder_clip_norm);
    detail::require(c.dynamics_weight >= 0 && std::isfinite(c.dynamics_weight), where, "dynamics_weight",
                    "must be finite and >= 0", c.dynamics_weight);
    detail::require(c.bisim_weight >= 0 && std::isfinite(c.bisim_weight), where, "bisim_weight",
                    "must be finite and >= 0", c.bisim_weight);
    detail::require(c.kl_weight >= 0 && std::isfinite(c.kl_weight), where, "kl_weight", "must be finite and >= 0",
                    c.kl_weight);
    for (Index h : c.latent_belief_hidden)
      detail::require(h > 0, where, "latent_belief_hidden", "widths must be > 0", h);
    return c;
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

  void latent_forward() {
    const Index k = layout_.latent;
    if (!config_.latent_belief) {
      mu_l_.setZero(k, stacked_h_.cols());
      lv_l_.setZero(k, stacked_h_.cols());
      return;
    }
    const Matrix<S>& out = latent_.forward(stacked_h_);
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
  // dL/dz of samples z = mu + exp(0.5 lv) eps for columns [first, first + count) of the stack.
  void accumulate_sample_gradient(const Matrix<S>& d_z, Index first, Index count, S weight) {
    const Index k = layout_.latent;
    d_latent_.block(0, first, k, count) += weight * d_z;
    d_latent_.block(k, first, k, count).array() +=
        weight * d_z.array() * eps_dyn_.middleCols(first, count).array() * S(0.5) *
        std_l_.middleCols(first, count).array();
  }
  // The first part of the bisimulation targets: the partners' samples and r_dist's two R_l
  // predictions (R_l([g(o'), z'_i], a), R_l([g(o'), z'_j], a)), from g(o') and the parameters before
  // the step. Must follow the draws and encode_states, and precede bisim_loss_and_sample_gradient.
  void bisim_reward_predictions(const Batch<S>& batch, Index n) {
    z_now_ = z_bisim_.leftCols(n);
    z_next_ = z_bisim_.rightCols(n);
    gather_partners<S>(z_now_, partner_, z_now_partner_);
    gather_partners<S>(z_next_, partner_, z_next_partner_);
    const Matrix<S>& g_next = dynamics_.encoded_next_state();
    reward_i_ = dynamics_.predict_reward(g_next, z_next_, batch.action);
    reward_j_ = dynamics_.predict_reward(g_next, z_next_partner_, batch.action);
  }
  // L_bisim on the fresh samples with the dynamics distance as a constant target (full
  // stop-gradient); leaves w_bisim dL_bisim/dz in d_z_bisim_. Reads g(o), g(o') from the dynamics
  // and the R_l predictions of bisim_reward_predictions.
  double bisim_loss_and_sample_gradient(const Batch<S>& batch, Index n) {
    const Matrix<S>& g_o = dynamics_.encoded_state();
    const Matrix<S>& g_next = dynamics_.encoded_next_state();
    dynamics_.predict_transition(g_o, z_now_, batch.action, mean_i_, std_i_);
    dynamics_.predict_transition(g_o, z_now_partner_, batch.action, mean_j_, std_j_);
    if (config_.inverse_dynamics) {
      inverse_i_ = dynamics_.predict_inverse(g_o, z_now_, g_next, z_next_);
      inverse_j_ = dynamics_.predict_inverse(g_o, z_now_partner_, g_next, z_next_partner_);
    } else {
      inverse_i_.setZero(dims_.act, n);
      inverse_j_.setZero(dims_.act, n);
    }
    bisim_target<S>(reward_i_, reward_j_, mean_i_, std_i_, mean_j_, std_j_, inverse_i_, inverse_j_, config_.bisim_w2,
                    distance_);
    const double loss = double(bisim_loss<S>(z_now_, partner_, distance_, config_.bisim_form, d_z_bisim_));
    d_z_bisim_ *= S(config_.bisim_weight);
    return loss;
  }
  void accumulate_bisim_gradient(Index n) {
    const Index k = layout_.latent;
    d_latent_.topLeftCorner(k, n) += d_z_bisim_;
    d_latent_.bottomLeftCorner(k, n).array() +=
        d_z_bisim_.array() * eps_bisim_.leftCols(n).array() * S(0.5) * std_l_.leftCols(n).array();
  }

  Config config_;
  Dims dims_;
  Vae vae_;
  AugmentedLayout layout_;
  BasicMLP<S> latent_;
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
