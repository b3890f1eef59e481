// SPDX-License-Identifier: MIT
/// @file
/// @brief Library version macros and simbelief::version().
#pragma once

#define SIMBELIEF_VERSION_MAJOR 0
#define SIMBELIEF_VERSION_MINOR 1
#define SIMBELIEF_VERSION_PATCH 0

namespace simbelief {
/// The library version as "MAJOR.MINOR.PATCH".
inline constexpr const char* version() noexcept { return "0.1.0"; }
}  // namespace simbelief
