// SPDX-License-Identifier: MIT
/// @file
/// @brief The Walker-Rand-Params presets (docs/algorithm.md §6.4, §7; docs/environments.md §2, §6, §9):
/// MetaTrainer configs to start from.
///
/// - `reference<Config>()`: the walker has no reference config; the paper's table shares the cheetah
///   column, so these are the reference code's cheetah values (online_config/args_cheetah_vel_sparse.py,
///   docs/algorithm.md §7), i.e. cheetah_vel_sparse::reference.
/// - `fast<Config>()`: `reference` tuned for 2 cores and a 30-minute budget; every difference is
///   listed in docs/results.md ("The `fast` presets" of the MuJoCo task suites) with its reason.
///
/// The task types live in the MuJoCo adapter (adapters/mujoco/walker_rand_params.hpp,
/// -DSIMBELIEF_WITH_MUJOCO=ON); the presets are templates on the trainer's Config type, so this
/// header needs no MuJoCo:
/// @code
/// using Trainer = simbelief::MetaTrainer<simbelief::WalkerRandParamsTasks>;
/// auto config = simbelief::presets::walker_rand_params::fast<Trainer::Config>();
/// @endcode
/// @tparam Config MetaTrainer<Tasks>::Config of the default composition (BisimBeliefLearner + SAC)
#pragma once
#include <simbelief/belief/bisimulation.hpp>
#include <simbelief/presets/cheetah_vel_sparse.hpp>

namespace simbelief::presets::walker_rand_params {

/// The walker has no reference config; the paper's table shares the cheetah column, so these are
/// the reference code's cheetah values (online_config/args_cheetah_vel_sparse.py, docs/algorithm.md §7).
template <class Config>
Config reference() {
  return cheetah_vel_sparse::reference<Config>();
}

/// Tuned for 2 cores and a 30-minute budget; every difference from `reference` is listed in
/// docs/results.md with its reason.
template <class Config>
Config fast() {
  Config c = reference<Config>();
  c.iterations = 75;  // about 13 minutes with one thread on the shared 2 cores (docs/results.md, round 4)
  c.initial_rollouts = 1;
  c.rollouts_per_task = 2;
  c.rl_updates_per_iteration = 200;
  c.meta_batch = 8;
  c.batch_per_task = 128;
  c.vae_updates_per_iteration = 5;
  c.vae_sequences_per_task = 1;
  c.vae_buffer_capacity = 20000;
  c.policy_buffer_capacity = 100000;
  // As the cheetah's: the reference's global-norm bisimulation loss spikes; the per-pair (DBC) form
  // is stable (docs/results.md, round 4).
  c.learner.bisim_form = BisimLossForm::per_pair;
  return c;
}

}  // namespace simbelief::presets::walker_rand_params
