// SPDX-License-Identifier: MIT
/// @file
/// @brief BisimBeliefLearner's latent step (docs/algorithm.md §3.2-§3.5, §3.7 steps 4-6): L_off, then
/// the gradients of w_dyn L_dyn + w_bisim L_bisim + w_kl L_KL with respect to psi_l and the dynamics
/// and the optimizer steps, and Config validation; defined out of the class so that each header stays
/// readable. Included by bisim_belief_learner.hpp.
#pragma once
#include <simbelief/belief/bisim_belief_learner.hpp>

#include <cmath>

namespace simbelief {

template <class E, class D, class B, class L, class R>
  requires BisimLearnerParts<E, D, B, L, R>
auto BisimBeliefLearner<E, D, B, L, R>::validated(Config c) -> Config {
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

template <class E, class D, class B, class L, class R>
  requires BisimLearnerParts<E, D, B, L, R>
template <class Side>
LatentStats BisimBeliefLearner<E, D, B, L, R>::latent_update(const Batch<S>& batch, Index tasks, Index per_task,
                                                             Rng& rng, Side&& side, const Compute& compute) {
  LatentStats stats;
  if (config_.offset_kl_loss && (config_.belief.offset != OffsetMode::none || config_.train_unused_offset)) {
    belief_.zero_grad();
    stats.offset = belief_.offset_loss_and_gradients(stacked_h_.leftCols(batch.size()),
                                                     batch.obs.middleRows(layout_.mu_r(), layout_.latent),
                                                     batch.obs.middleRows(layout_.lv_r(), layout_.latent), compute);
    offset_optim_.step(belief_);
  }
  if (!config_.latent_belief) {
    side(compute);
    return stats;
  }
  latent_gradients(batch, tasks, per_task, rng, stats, side, compute);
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

template <class E, class D, class B, class L, class R>
  requires BisimLearnerParts<E, D, B, L, R>
template <class Side>
double BisimBeliefLearner<E, D, B, L, R>::latent_gradients(const Batch<S>& batch, Index tasks, Index per_task,
                                                           Rng& rng, LatentStats& stats, Side&& side,
                                                           const Compute& compute) {
  const Index n = batch.size(), k = layout_.latent;
  SIMBELIEF_ASSERT(stacked_h_.cols() == 2 * n && tasks * per_task == n, "latent_update: call build_agent_inputs first");
  const auto obs = batch.obs.topRows(dims_.obs);
  const auto next_obs = batch.next_obs.topRows(dims_.obs);
  const auto mu_r = batch.obs.middleRows(layout_.mu_r(), k);
  const auto lv_r = batch.obs.middleRows(layout_.lv_r(), k);
  // The side job (the trainer's critic step) needs nothing from here, so with a lane it
  // starts at once, beside the draws and g(o), g(o'); the bisimulation targets then follow it on
  // the lane (they need g(o), g(o') and the dynamics' parameters before the step, through the
  // predict paths with their own buffers) beside the rest of L_dyn. The gradients are summed
  // afterwards in one fixed order. With float32 products the targets' two R_l predictions run on
  // the main side, before the gate: there the lane's share (critic step + targets) was the longer
  // one by about 2 ms at reference sizes; with bfloat16 products the critic step is faster and
  // the shares are even without the move (docs/history/benchmarks-rounds.md). The place changes no bit.
  // What runs on the lane gets the Compute without it (nothing nests).
  DynamicsStats dyn;
  const bool rewards_on_main = compute.products() == ProductPrecision::float32;
  const Compute on_lane = compute.without_lane();
  auto side_first = [&] { side(on_lane); };
  detail::run_beside_gated(
      compute, side_first,
      [&] {
        if (!rewards_on_main) bisim_reward_predictions(batch, n, on_lane);
        stats.bisim = bisim_loss_and_sample_gradient(batch, n, on_lane);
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
        dynamics_.encode_states(obs, next_obs, compute);
        if (rewards_on_main) bisim_reward_predictions(batch, n, compute);
      },
      [&] {
        dyn = dynamics_.loss_and_gradients_encoded(batch.action, batch.reward, z_dyn_.leftCols(n),
                                                   z_dyn_.rightCols(n), compute);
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
  return sum_latent_gradients(n, stats, compute);
}

template <class E, class D, class B, class L, class R>
  requires BisimLearnerParts<E, D, B, L, R>
double BisimBeliefLearner<E, D, B, L, R>::sum_latent_gradients(Index n, LatentStats& stats,
                                                               const Compute& compute) {
  const Index k = layout_.latent;
  stats.kl = double(kl_.mean());

  // dL/d[mu_l, lv_l] over [h, h']: L_dyn's share, then L_bisim's, then L_KL's.
  d_latent_.setZero(2 * k, 2 * n);
  if (config_.dynamics_weight != 1.0)
    for (std::size_t b = 0; b < dynamics_.num_parameter_blocks(); ++b)
      dynamics_.gradients(b) *= S(config_.dynamics_weight);
  accumulate_sample_gradient(dynamics_.grad_z(), 0, n, S(config_.dynamics_weight));
  accumulate_sample_gradient(dynamics_.grad_z_next(), n, n, S(config_.dynamics_weight));
  accumulate_bisim_gradient(n);
  d_latent_.topLeftCorner(k, n) += d_kl_mu_;
  d_latent_.bottomLeftCorner(k, n) += d_kl_lv_;

  // Through the log-variance clamp, then one backward of psi_l over [h, h'].
  d_latent_.bottomRows(k).array() *= lv_in_range_.array();
  latent_.zero_grad();
  detail::backward_parameters_or_backward(latent_, d_latent_, compute);
  return config_.dynamics_weight * stats.dynamics + config_.bisim_weight * stats.bisim + config_.kl_weight * stats.kl;
}

// dL/dz of samples z = mu + exp(0.5 lv) eps for columns [first, first + count) of the stack.
template <class E, class D, class B, class L, class R>
  requires BisimLearnerParts<E, D, B, L, R>
void BisimBeliefLearner<E, D, B, L, R>::accumulate_sample_gradient(const Matrix<S>& d_z, Index first, Index count,
                                                                    S weight) {
  const Index k = layout_.latent;
  d_latent_.block(0, first, k, count) += weight * d_z;
  d_latent_.block(k, first, k, count).array() +=
      weight * d_z.array() * eps_dyn_.middleCols(first, count).array() * S(0.5) *
      std_l_.middleCols(first, count).array();
}
// The first part of the bisimulation targets: the partners' samples and r_dist's two R_l
// predictions (R_l([g(o'), z'_i], a), R_l([g(o'), z'_j], a)), from g(o') and the parameters before
// the step. Must follow the draws and encode_states, and precede bisim_loss_and_sample_gradient.
template <class E, class D, class B, class L, class R>
  requires BisimLearnerParts<E, D, B, L, R>
void BisimBeliefLearner<E, D, B, L, R>::bisim_reward_predictions(const Batch<S>& batch, Index n,
                                                                  const Compute& compute) {
  z_now_ = z_bisim_.leftCols(n);
  z_next_ = z_bisim_.rightCols(n);
  gather_partners<S>(z_now_, partner_, z_now_partner_);
  gather_partners<S>(z_next_, partner_, z_next_partner_);
  const Matrix<S>& g_next = dynamics_.encoded_next_state();
  reward_i_ = dynamics_.predict_reward(g_next, z_next_, batch.action, compute);
  reward_j_ = dynamics_.predict_reward(g_next, z_next_partner_, batch.action, compute);
}
// L_bisim on the fresh samples with the dynamics distance as a constant target (full
// stop-gradient); leaves w_bisim dL_bisim/dz in d_z_bisim_. Reads g(o), g(o') from the dynamics
// and the R_l predictions of bisim_reward_predictions.
template <class E, class D, class B, class L, class R>
  requires BisimLearnerParts<E, D, B, L, R>
double BisimBeliefLearner<E, D, B, L, R>::bisim_loss_and_sample_gradient(const Batch<S>& batch, Index n,
                                                                         const Compute& compute) {
  const Matrix<S>& g_o = dynamics_.encoded_state();
  const Matrix<S>& g_next = dynamics_.encoded_next_state();
  dynamics_.predict_transition(g_o, z_now_, batch.action, mean_i_, std_i_, compute);
  dynamics_.predict_transition(g_o, z_now_partner_, batch.action, mean_j_, std_j_, compute);
  if (config_.inverse_dynamics) {
    inverse_i_ = dynamics_.predict_inverse(g_o, z_now_, g_next, z_next_, compute);
    inverse_j_ = dynamics_.predict_inverse(g_o, z_now_partner_, g_next, z_next_partner_, compute);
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
template <class E, class D, class B, class L, class R>
  requires BisimLearnerParts<E, D, B, L, R>
void BisimBeliefLearner<E, D, B, L, R>::accumulate_bisim_gradient(Index n) {
  const Index k = layout_.latent;
  d_latent_.topLeftCorner(k, n) += d_z_bisim_;
  d_latent_.bottomLeftCorner(k, n).array() +=
      d_z_bisim_.array() * eps_bisim_.leftCols(n).array() * S(0.5) * std_l_.leftCols(n).array();
}

}  // namespace simbelief
