// SPDX-License-Identifier: MIT
/// @file
/// @brief What BisimBeliefLearner reports and stores: LatentStats (one latent-belief update, with the
/// UpdateStatistics functions) and AugmentedLayout (the rows of a stored transition).
#pragma once
#include <simbelief/core/math.hpp>
#include <simbelief/core/types.hpp>

namespace simbelief {

/// What one latent-belief update reports.
struct LatentStats {
  double transition = 0, reward = 0, inverse = 0;  ///< parts of L_dyn (paper eq. 4)
  double dynamics = 0;                             ///< L_dyn
  double bisim = 0;                                ///< L_bisim (paper eq. 5)
  double kl = 0;                                   ///< L_KL = mean KL(b_l || b_r) (paper eq. 8)
  double offset = 0;                               ///< L_off (docs/algorithm.md §3.5)
  double latent_grad_norm = 0, state_encoder_grad_norm = 0;  ///< before clipping
  bool finite = true;
};

/// sum += weight * x, fieldwise (UpdateStatistics).
inline void accumulate_stats(LatentStats& sum, const LatentStats& x, double weight) {
  sum.transition += weight * x.transition, sum.reward += weight * x.reward, sum.inverse += weight * x.inverse;
  sum.dynamics += weight * x.dynamics, sum.bisim += weight * x.bisim, sum.kl += weight * x.kl;
  sum.offset += weight * x.offset;
  sum.latent_grad_norm += weight * x.latent_grad_norm, sum.state_encoder_grad_norm += weight * x.state_encoder_grad_norm;
  sum.finite = sum.finite && x.finite;
}
/// Fieldwise maximum that keeps a NaN (UpdateStatistics).
inline void keep_maxima(LatentStats& max, const LatentStats& x) {
  using detail::max_keeping_nan;
  max.transition = max_keeping_nan(max.transition, x.transition), max.reward = max_keeping_nan(max.reward, x.reward);
  max.inverse = max_keeping_nan(max.inverse, x.inverse), max.dynamics = max_keeping_nan(max.dynamics, x.dynamics);
  max.bisim = max_keeping_nan(max.bisim, x.bisim), max.kl = max_keeping_nan(max.kl, x.kl);
  max.offset = max_keeping_nan(max.offset, x.offset);
  max.latent_grad_norm = max_keeping_nan(max.latent_grad_norm, x.latent_grad_norm);
  max.state_encoder_grad_norm = max_keeping_nan(max.state_encoder_grad_norm, x.state_encoder_grad_norm);
  max.finite = max.finite && x.finite;
}

/// Row layout of the augmented observation stored in the policy buffers (docs/algorithm.md §2):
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

}  // namespace simbelief
