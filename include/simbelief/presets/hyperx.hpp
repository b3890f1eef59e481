// SPDX-License-Identifier: MIT
/// @file
/// @brief The HyperX baseline in its off-policy (SAC) form (docs/baselines.md, "HyperX"): the trainer
/// type and the presets that turn a SimBelief preset into HyperX.
///
/// Off-policy HyperX is off-policy VariBAD (presets/varibad.hpp) whose SAC rewards carry HyperX's
/// two exploration bonuses (HyperXLearner): the same encoder, VAE, SAC, buffers, schedule and
/// evaluation, plus an RND on the hyper-state and the VAE's reward error, each normalised by the
/// running std of its discounted return and annealed from 1 to 0 over the run's env steps.
/// - `matched`: `hyperx<Tasks>(simbelief_config, bonus)`, SimBelief's preset with VariBAD's learner
///   and the suite's bonus weights, at SimBelief's sizes, rates and env-step budget.
/// - `native`: HyperX's own values on the suite (`point_robot::hyperx_native()`): VariBAD's native
///   values plus the bonuses.
/// @code
/// auto config = simbelief::presets::hyperx<simbelief::PointRobotTasks>(
///     simbelief::presets::point_robot::fast(), simbelief::presets::point_robot::hyperx_bonus());
/// simbelief::HyperXTrainer<simbelief::PointRobotTasks> trainer(tasks, config, seed);
/// @endcode
#pragma once
#include <simbelief/belief/hyperx_learner.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/presets/varibad.hpp>
#include <simbelief/training/meta_trainer.hpp>

namespace simbelief {

/// The trainer of the HyperX baseline on a task family: VariBAD's learner with the bonuses, SAC.
template <TaskDistribution Tasks>
using HyperXTrainer = MetaTrainer<Tasks, HyperXLearner<>>;

namespace presets {

/// A HyperX trainer Config from a Config of the default composition (a SimBelief preset): every
/// trainer field copied, the learner turned into VariBAD's (varibad()), and `bonus` for the bonuses.
/// @tparam Tasks the task family of both trainers
template <TaskDistribution Tasks>
typename HyperXTrainer<Tasks>::Config hyperx(const typename MetaTrainer<Tasks>::Config& simbelief,
                                             HyperXBonusConfig bonus) {
  const typename MetaTrainer<Tasks>::Config base = varibad(simbelief);
  typename HyperXTrainer<Tasks>::Config c;
  copy_matching_fields(c, base);  // everything but the learner, whose type differs
  c.learner.base = base.learner;
  c.learner.exploration = std::move(bonus);
  return c;
}

namespace point_robot {
/// HyperX's bonus settings for the sparse point robot (args_pointrobot_sparse_hyperx.py): w_hs 0.01,
/// w_vae 0.1, RND [256, 256] -> 128 with 64-wide prior embedders, prior scale 10, lr 1e-4, 121
/// hyper-states per step, one step per iteration, no cap, the anneal over the whole run.
inline HyperXBonusConfig hyperx_bonus() { return HyperXBonusConfig{}; }

/// HyperX's own values for Point-Robot-Sparse: VariBAD's native values (varibad_native(), K = 5)
/// with hyperx_bonus(). HyperX's VAE and policy sizes there are PPO's; the off-policy form keeps
/// BOReL's SAC.
inline HyperXTrainer<PointRobotTasks>::Config hyperx_native() {
  return hyperx<PointRobotTasks>(varibad_native(), hyperx_bonus());
}
}  // namespace point_robot

namespace cheetah_vel_sparse {
/// HyperX's bonus weights for sparse locomotion (its sparse cheetah-dir config, cds_hyperx.py):
/// w_hs 0.1, w_vae 1.0; the RND sees the whole observation (that config's state_expl_idx [0] is the
/// x position in its layout, which ours does not share; set state_indices to restrict it).
inline HyperXBonusConfig hyperx_bonus() {
  HyperXBonusConfig c;
  c.hyper_state_weight = 0.1;
  c.vae_error_weight = 1.0;
  return c;
}
}  // namespace cheetah_vel_sparse

namespace walker_rand_params {
/// As cheetah_vel_sparse::hyperx_bonus(): HyperX has no walker config; its sparse locomotion values.
inline HyperXBonusConfig hyperx_bonus() { return cheetah_vel_sparse::hyperx_bonus(); }
}  // namespace walker_rand_params

}  // namespace presets
}  // namespace simbelief
