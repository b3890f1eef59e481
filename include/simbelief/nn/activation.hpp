// SPDX-License-Identifier: MIT
/// @file
/// @brief Activation enum with in-place application and derivatives expressed through the output.
#pragma once
// Defined below nn/ so that the private layer kernels can use it (detail/ depends only on core/).
#include <simbelief/detail/activation.hpp>
