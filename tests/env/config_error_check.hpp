// SPDX-License-Identifier: MIT
// Test helper for the env tests: runs a callable and returns the ConfigError message it threw.
#pragma once
#include <simbelief/core/error.hpp>

#include <string>

namespace simbelief::test {

/// Calls f(); returns the what() of the ConfigError it throws, or "<no ConfigError>" if it throws none.
/// Any other exception propagates (and fails the calling test).
template <class F>
std::string config_error_message(F&& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "<no ConfigError>";
}

/// True if `text` contains `part`.
inline bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

}  // namespace simbelief::test
