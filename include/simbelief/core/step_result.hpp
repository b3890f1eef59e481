// SPDX-License-Identifier: MIT
/// @file
/// @brief StepResult: what one environment step reports (used by the concepts in core/concepts.hpp).
#pragma once
#include <simbelief/core/types.hpp>

namespace simbelief {

/// What one environment step reports. The new observation is read from `observation()`.
struct StepResult {
  double reward = 0.0;  ///< raw reward of this step (no scaling anywhere)
  bool done = false;    ///< the (inner) episode ended with this step
  bool success = false; ///< the task's goal condition (`is_goal_state`) holds after this step
};

}  // namespace simbelief
