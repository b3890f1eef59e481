// SPDX-License-Identifier: MIT
/// @file
/// @brief The three Panda tasks on Bullet: BulletPandaReach, BulletPandaPush, BulletPandaPickAndPlace and
/// their *Tasks, i.e. the core's task layer (env/panda/panda_env.hpp) over the Bullet backends
/// (panda_backend.hpp). Needs the `simbelief::bullet` CMake target (-DSIMBELIEF_WITH_BULLET=ON); not
/// part of <simbelief/simbelief.hpp>, which stays dependency-free.
#pragma once
#include <simbelief/adapters/bullet/panda_backend.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/env/panda/panda_env.hpp>
#include <simbelief/env/panda/scripted_policies.hpp>

namespace simbelief {

/// Panda-Reach on Bullet (arm and table; obs 9 with the goal, action 3).
using BulletPandaReach = PandaReach<panda::BulletPandaBackend>;
using BulletPandaReachTasks = PandaReachTasks<panda::BulletPandaBackend>;
/// Panda-Push on Bullet (arm, table and cube; obs 21 with the goal, action 3).
using BulletPandaPush = PandaPush<panda::BulletPandaObjectBackend>;
using BulletPandaPushTasks = PandaPushTasks<panda::BulletPandaObjectBackend>;
/// Panda-Pick-And-Place on Bullet (obs 22 with the goal, action 4).
using BulletPandaPickAndPlace = PandaPickAndPlace<panda::BulletPandaObjectBackend>;
using BulletPandaPickAndPlaceTasks = PandaPickAndPlaceTasks<panda::BulletPandaObjectBackend>;

static_assert(Environment<BulletPandaReach>);
static_assert(Environment<BulletPandaPush>);
static_assert(Environment<BulletPandaPickAndPlace>);
static_assert(TaskDistribution<BulletPandaReachTasks>);
static_assert(TaskDistribution<BulletPandaPushTasks>);
static_assert(TaskDistribution<BulletPandaPickAndPlaceTasks>);

}  // namespace simbelief
