// SPDX-License-Identifier: MIT
/// @file
/// @brief KinematicPandaReach and KinematicPandaReachTasks: Panda-Reach on the dependency-free
/// kinematic backend (docs/environments.md §4, last paragraph), always built, for CI and the quick start.
///
/// Each step closes 87.8 % of the IK joint error (panda-gym's motor law without contacts or force
/// limits), so it is a stand-in for Reach only; Push and Pick-And-Place need a physics backend.
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/env/panda/kinematic_backend.hpp>
#include <simbelief/env/panda/panda_env.hpp>

namespace simbelief {

/// Panda-Reach on panda::KinematicPandaBackend.
using KinematicPandaReach = PandaReach<panda::KinematicPandaBackend>;
static_assert(Environment<KinematicPandaReach>);

/// The reference's 100 Reach tasks (80 train / 20 eval) on panda::KinematicPandaBackend.
using KinematicPandaReachTasks = PandaReachTasks<panda::KinematicPandaBackend>;
static_assert(TaskDistribution<KinematicPandaReachTasks>);

}  // namespace simbelief
