// SPDX-License-Identifier: MIT
/// @file
/// @brief Value types shared by environments: StepResult (defined in core/step_result.hpp, so that the
/// concepts of core/concepts.hpp need nothing from env/).
#pragma once
#include <simbelief/core/step_result.hpp>
