// SPDX-License-Identifier: MIT
/// @file
/// @brief Every suite's presets, and the VariBAD baseline's (varibad.hpp): MetaTrainer configs to
/// start from (docs/algorithm.md §7; the `fast`
/// presets' differences from `reference` are in docs/results.md; docs/configuration.md, "Presets").
///
/// All are MuJoCo- and Bullet-free: the Point-Robot presets return MetaTrainer<PointRobotTasks>::Config,
/// the Panda, Cheetah and Walker presets are templates on the trainer's Config type.
#pragma once
#include <simbelief/presets/cheetah_vel_sparse.hpp>
#include <simbelief/presets/hyperx.hpp>
#include <simbelief/presets/panda.hpp>
#include <simbelief/presets/metacure.hpp>
#include <simbelief/presets/pearl.hpp>
#include <simbelief/presets/point_robot.hpp>
#include <simbelief/presets/rl2.hpp>
#include <simbelief/presets/varibad.hpp>
#include <simbelief/presets/walker_rand_params.hpp>
