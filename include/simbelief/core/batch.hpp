// SPDX-License-Identifier: MIT
/// @file
/// @brief The batch types that buffers fill and learners read: Batch<S> (transitions) and
/// SequenceBatch<S> (whole meta-episodes). Here, below rl/ and belief/, so neither includes the other.
#pragma once
#include <simbelief/core/types.hpp>

namespace simbelief {

/// A batch of B transitions, one per column.
template <class S>
struct Batch {
  Matrix<S> obs;       ///< d_obs x B
  Matrix<S> action;    ///< d_act x B, policy space [-1, 1]
  Matrix<S> reward;    ///< 1 x B
  Matrix<S> next_obs;  ///< d_obs x B
  Matrix<S> terminal;  ///< 1 x B; 1 stops bootstrapping (the reference: goal reached)

  Index size() const noexcept { return obs.cols(); }
  /// Shapes the batch (allocates only when the shape changes).
  void resize(Index obs_dim, Index act_dim, Index rows) {
    obs.resize(obs_dim, rows);
    action.resize(act_dim, rows);
    reward.resize(1, rows);
    next_obs.resize(obs_dim, rows);
    terminal.resize(1, rows);
  }
};

/// S complete meta-episodes of T steps; column t*S + s is transition t of sequence s.
template <class S>
struct SequenceBatch {
  Matrix<S> actions;    ///< d_a x (T*S), a_t
  Matrix<S> next_obs;   ///< d_o x (T*S), o_{t+1}
  Matrix<S> rewards;    ///< 1 x (T*S), r_t
  Index sequences = 0;  ///< S
  Index steps = 0;      ///< T
  void resize(Dims dims, Index steps_per_sequence, Index sequence_count) {
    steps = steps_per_sequence;
    sequences = sequence_count;
    actions.resize(dims.act, steps * sequences);
    next_obs.resize(dims.obs, steps * sequences);
    rewards.resize(1, steps * sequences);
  }
};

}  // namespace simbelief
