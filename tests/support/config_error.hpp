// SPDX-License-Identifier: MIT
// Test helper: the message of the ConfigError a callable throws, or "<no ConfigError>".
#pragma once
#include <simbelief/core/error.hpp>

#include <string>

namespace simbelief::test {
template <class F>
std::string config_error(F&& make) {
  try {
    make();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "<no ConfigError>";
}
}  // namespace simbelief::test
