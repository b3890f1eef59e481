// SPDX-License-Identifier: MIT
/// @file
/// @brief TrainingProgress: where a run stands, as MetaTrainer tells a learner that asks for it
/// (the optional BeliefLearner hook begin_iteration, core/concepts.hpp).
#pragma once
#include <simbelief/core/types.hpp>

namespace simbelief {

/// Where a run stands at the start of an iteration, before its collection.
struct TrainingProgress {
  Index iteration = 0;        ///< iterations completed before this one
  Index iterations = 0;       ///< the run's total (MetaTrainer::Config::iterations)
  Index env_steps = 0;        ///< environment steps collected before this iteration
  Index total_env_steps = 0;  ///< what the whole run collects: the initial pool plus every iteration's
};

}  // namespace simbelief
