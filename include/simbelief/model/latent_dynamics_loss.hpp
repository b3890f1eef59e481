// SPDX-License-Identifier: MIT
/// @file
/// @brief LatentDynamics::loss_and_gradients_encoded, defined out of the class: L_dyn (paper eq. 4)
/// and its gradients on the rows of the last encode_states. Included by model/latent_dynamics.hpp.
#pragma once
#include <simbelief/model/latent_dynamics.hpp>

namespace simbelief {

template <Module Reward, Module Transition, Module Inverse>
  requires std::same_as<typename Reward::Scalar, typename Transition::Scalar> &&
           std::same_as<typename Reward::Scalar, typename Inverse::Scalar>
DynamicsStats LatentDynamics<Reward, Transition, Inverse>::loss_and_gradients_encoded(
    ConstMatrixRef<S> a, ConstMatrixRef<S> r, ConstMatrixRef<S> z, ConstMatrixRef<S> z_next, const Compute& compute) {
  const Index n = a.cols(), F = state_dim_, K = latent_dim_, aug = config_.augmented_embedding;
  SIMBELIEF_ASSERT(g_o_.cols() == n && obs2_.cols() == 2 * n,
                   "LatentDynamics::loss_and_gradients_encoded: call encode_states on these rows first");
  check_shapes(obs2_.leftCols(n), a, r, obs2_.rightCols(n), z, z_next);
  // The inverse input [g(o), z, g(o'), z'] also holds s+ (top F + K rows) and s'+ (bottom F + K rows).
  stack(g_o_, z, g_next_, z_next, inv_in_);

  // T_l and L_T. With c = 1/(N F), diff = mu - g(o'):
  // dL/dmu = c diff / sigma^2 = -dL/dg(o'), dL/dsigma = c (1/sigma - diff^2/sigma^3).
  const Matrix<S>& raw = t_head_.forward(transition_trunk_forward(inv_in_.topRows(F + K), a, compute), compute);
  bound_std(raw.bottomRows(F), sigmoid_, std_);
  diff_ = raw.topRows(F) - g_next_;
  DynamicsStats stats;
  stats.transition = double((S(0.5) * (diff_.array() / std_.array()).square() + std_.array().log()).sum()) /
                     double(n * F);
  const S c = S(1) / S(n * F), range = S(config_.max_std - config_.min_std);
  d_raw_.resize(2 * F, n);
  d_raw_.topRows(F).array() = c * diff_.array() / std_.array().square();
  d_raw_.bottomRows(F).array() = (c * range) * sigmoid_.array() * (S(1) - sigmoid_.array()) *
                                 (std_.array().inverse() - diff_.array().square() / std_.array().cube());

  // R_l and L_R: dL/dr_hat = 2 (r_hat - r) / N.
  const Matrix<S>& r_hat = reward_.forward(reward_features_forward(inv_in_.bottomRows(F + K), a, compute), compute);
  r_err_ = r_hat - r;
  stats.reward = double(r_err_.squaredNorm()) / double(n);
  r_err_ *= S(2) / S(n);

  // I_l and L_I: dL/da_hat = -sign(a - a_hat) / (N d_a), with the subgradient 0 at 0 (torch's).
  const bool use_inverse = config_.inverse_weight > 0;
  if (use_inverse) {
    const Matrix<S>& a_hat = inverse_.forward(inv_in_, compute);
    a_err_ = a - a_hat;
    stats.inverse = double(a_err_.cwiseAbs().sum()) / double(n * act_dim_);
    a_err_ = a_err_.cwiseSign() * (S(-config_.inverse_weight) / S(n * act_dim_));
  }
  stats.total = stats.transition + stats.reward + config_.inverse_weight * stats.inverse;
  stats.finite = std::isfinite(stats.total);

  // Backward. dG = [dL/dg(o), dL/dg(o')]; the target term enters dL/dg(o') directly.
  d_encoded_.resize(F, 2 * n);
  d_encoded_.rightCols(n) = -d_raw_.topRows(F);
  const Matrix<S>& d_head = t_head_.backward(d_raw_, compute);
  const Matrix<S>& d_trunk_out = t_norm_ ? t_norm_->backward(d_head) : d_head;
  const Matrix<S>& d_trunk_in = transition_.backward(d_trunk_out, compute);
  if (t_action_) t_action_->backward(d_trunk_in.bottomRows(config_.action_embedding), compute);
  const Matrix<S>& d_s = t_state_.backward(d_trunk_in.topRows(aug), compute);
  d_encoded_.leftCols(n) = d_s.topRows(F);
  grad_z_ = d_s.bottomRows(K);

  const Matrix<S>& d_reward_in = reward_.backward(r_err_, compute);
  if (r_action_) r_action_->backward(d_reward_in.bottomRows(config_.action_embedding), compute);
  const Matrix<S>& d_s_next = r_state_.backward(d_reward_in.topRows(aug), compute);
  d_encoded_.rightCols(n) += d_s_next.topRows(F);
  grad_z_next_ = d_s_next.bottomRows(K);

  if (use_inverse) {
    const Matrix<S>& d_inv = inverse_.backward(a_err_, compute);
    d_encoded_.leftCols(n) += d_inv.topRows(F);
    grad_z_ += d_inv.middleRows(F, K);
    d_encoded_.rightCols(n) += d_inv.middleRows(F + K, F);
    grad_z_next_ += d_inv.bottomRows(K);
  }
  g_.backward_parameters(d_encoded_, compute);
  return stats;
}

}  // namespace simbelief
