// SPDX-License-Identifier: MIT
/// @file
/// @brief The MuJoCo task suites in one include: CheetahVelSparse(Tasks), WalkerRandParams(Tasks),
/// the Panda tasks (MujocoPandaReach, MujocoPandaPush, MujocoPandaPickAndPlace and their *Tasks, on
/// MujocoPandaBackend / MujocoPandaObjectBackend), MujocoSim and the embedded MJCF. Needs the
/// `simbelief::mujoco` CMake target (-DSIMBELIEF_WITH_MUJOCO=ON); not part of <simbelief/simbelief.hpp>, which stays dependency-free.
#pragma once
#include <simbelief/adapters/mujoco/cheetah_vel_sparse.hpp>
#include <simbelief/adapters/mujoco/models.hpp>
#include <simbelief/adapters/mujoco/mujoco_model.hpp>
#include <simbelief/adapters/mujoco/panda.hpp>
#include <simbelief/adapters/mujoco/panda_backend.hpp>
#include <simbelief/adapters/mujoco/walker_rand_params.hpp>
