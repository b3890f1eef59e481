// SPDX-License-Identifier: MIT
/// @file
/// @brief MetaCURE's intrinsic reward for task identification and its KL term (Zhang et al., 2021,
/// eqs. 6-8; docs/baselines.md, "MetaCURE"): information_gain_reward() and metacure_kl().
#pragma once
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>

#include <array>
#include <cmath>

namespace simbelief {

/// The per-row intrinsic reward of MetaCURE's exploration policy, as its code computes it
/// (`use_kl_div_intrinsic = 0`): how much worse the agent's belief-conditioned predictor explains a
/// transition than a predictor that knows the task,
///
///   r_int = (R_b - r)^2 - (R_task - r)^2
///           [+ mean_d (T_b - o')^2 - mean_d (T_task - o')^2 with dynamics],
///
/// the gap of two fixed-variance Gaussian log-likelihoods: large where the transition still tells
/// the belief something about the task. Rows are columns: 1 x n rewards, d_o x n transitions.
/// Example: r = 1, R_b = 0.4, R_task = 0.9 gives 0.36 - 0.01 = 0.35.
/// @param out 1 x n, overwritten
template <class S>
void information_gain_reward(ConstMatrixRef<S> reward_belief, ConstMatrixRef<S> reward_task,
                             ConstMatrixRef<S> reward, Matrix<S>& out) {
  SIMBELIEF_ASSERT(reward_belief.rows() == 1 && reward_task.rows() == 1 && reward.rows() == 1 &&
                       reward_belief.cols() == reward.cols() && reward_task.cols() == reward.cols(),
                   "information_gain_reward: 1 x n predictions and rewards");
  out = (reward_belief - reward).array().square() - (reward_task - reward).array().square();
}

/// Adds the transition part to `out` (1 x n): mean over the d_o rows of the squared errors.
template <class S>
void add_transition_information_gain(ConstMatrixRef<S> next_belief, ConstMatrixRef<S> next_task,
                                     ConstMatrixRef<S> next_obs, Matrix<S>& out) {
  SIMBELIEF_ASSERT(next_belief.rows() == next_obs.rows() && next_task.rows() == next_obs.rows() &&
                       next_belief.cols() == out.cols() && next_task.cols() == out.cols() &&
                       next_obs.cols() == out.cols(),
                   "add_transition_information_gain: d_o x n predictions and next observations");
  const S inv = S(1) / S(next_obs.rows());
  out.array() += inv * ((next_belief - next_obs).array().square().colwise().sum() -
                        (next_task - next_obs).array().square().colwise().sum());
}

/// Which KL to N(0, I) ties MetaCURE's beliefs.
enum class MetacureKl {
  code,        ///< the authors' code: 0.5 sum (v^2 - 2 ln v + mu^2 - 1), as if the variance v were a std
  consistent,  ///< the KL of N(mu, v): 0.5 sum (v + mu^2 - 1 - ln v)
};
constexpr std::array<EnumName<MetacureKl>, 2> enum_names(MetacureKl) {
  return {{
      EnumName<MetacureKl>{MetacureKl::code, "code"},
      EnumName<MetacureKl>{MetacureKl::consistent, "consistent"},
  }};
}

/// The belief's KL term, summed over the K dims and averaged over the n columns (the code's mean
/// over all rows of the batch), with its gradients with respect to mean and variance (K x n,
/// overwritten). Examples (one column, K = 1, mu = 0, v = 2): code 0.5 (4 - 2 ln 2 - 1) = 0.806853;
/// consistent 0.5 (2 - 1 - ln 2) = 0.153426.
template <class S>
double metacure_kl(ConstMatrixRef<S> mean, ConstMatrixRef<S> variance, MetacureKl form, Matrix<S>& d_mean,
                   Matrix<S>& d_variance) {
  SIMBELIEF_ASSERT(mean.rows() == variance.rows() && mean.cols() == variance.cols() && mean.cols() > 0,
                   "metacure_kl: K x n mean and variance");
  const double inv_n = 1.0 / double(mean.cols());
  d_mean = S(inv_n) * mean;
  d_variance.resize(variance.rows(), variance.cols());
  double kl = 0;
  for (Index i = 0; i < mean.size(); ++i) {
    const double m = double(mean.data()[i]), v = double(variance.data()[i]);
    if (form == MetacureKl::code) {
      kl += 0.5 * (v * v - 2.0 * std::log(v) + m * m - 1.0);
      d_variance.data()[i] = S(inv_n * (v - 1.0 / v));
    } else {
      kl += 0.5 * (v + m * m - 1.0 - std::log(v));
      d_variance.data()[i] = S(inv_n * 0.5 * (1.0 - 1.0 / v));
    }
  }
  return kl * inv_n;
}

}  // namespace simbelief
