// SPDX-License-Identifier: MIT
/// @file
/// @brief The three Panda tasks on MuJoCo: MujocoPandaReach, MujocoPandaPush, MujocoPandaPickAndPlace and
/// their *Tasks, i.e. the core's task layer (env/panda/panda_env.hpp) over the MuJoCo backends
/// (panda_backend.hpp). Needs the `simbelief::mujoco` CMake target (-DSIMBELIEF_WITH_MUJOCO=ON); not
/// part of <simbelief/simbelief.hpp>, which stays dependency-free.
#pragma once
#include <simbelief/adapters/mujoco/panda_backend.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/env/panda/panda_env.hpp>
#include <simbelief/env/panda/scripted_policies.hpp>

namespace simbelief {

/// Panda-Reach on MuJoCo (arm and table; obs 9 with the goal, action 3).
using MujocoPandaReach = PandaReach<panda::MujocoPandaBackend>;
using MujocoPandaReachTasks = PandaReachTasks<panda::MujocoPandaBackend>;
/// Panda-Push on MuJoCo (arm, table and cube; obs 21 with the goal, action 3).
using MujocoPandaPush = PandaPush<panda::MujocoPandaObjectBackend>;
using MujocoPandaPushTasks = PandaPushTasks<panda::MujocoPandaObjectBackend>;
/// Panda-Pick-And-Place on MuJoCo (obs 22 with the goal, action 4).
using MujocoPandaPickAndPlace = PandaPickAndPlace<panda::MujocoPandaObjectBackend>;
using MujocoPandaPickAndPlaceTasks = PandaPickAndPlaceTasks<panda::MujocoPandaObjectBackend>;

static_assert(Environment<MujocoPandaReach>);
static_assert(Environment<MujocoPandaPush>);
static_assert(Environment<MujocoPandaPickAndPlace>);
static_assert(TaskDistribution<MujocoPandaReachTasks>);
static_assert(TaskDistribution<MujocoPandaPushTasks>);
static_assert(TaskDistribution<MujocoPandaPickAndPlaceTasks>);

}  // namespace simbelief
