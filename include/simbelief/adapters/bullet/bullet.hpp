// SPDX-License-Identifier: MIT
/// @file
/// @brief The Bullet Panda task suites in one include: the backends (BulletPandaBackend,
/// BulletPandaObjectBackend) and the tasks (BulletPandaReach, BulletPandaPush, BulletPandaPickAndPlace
/// and their *Tasks). Needs the `simbelief::bullet` CMake target (-DSIMBELIEF_WITH_BULLET=ON).
#pragma once
#include <simbelief/adapters/bullet/panda.hpp>
#include <simbelief/adapters/bullet/panda_backend.hpp>
