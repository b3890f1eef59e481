// SPDX-License-Identifier: MIT
/// @file
/// @brief ConfigError, the class-qualified message helper, and SIMBELIEF_ASSERT.
#pragma once
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace simbelief {

/// Thrown by constructors when a Config field is invalid. The message names the class, the field and
/// the offending value, e.g. "SAC::Config: tau must be in (0, 1], got 1.5".
class ConfigError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Thrown when serialized state is truncated, corrupt, or does not match the receiving object.
class SerializationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

namespace detail {
template <class T>
std::string to_text(const T& value) {
  std::ostringstream os;
  os << value;
  return os.str();
}

/// Throws ConfigError("<where>: <field> <requirement>, got <value>") unless ok.
template <class T>
void require(bool ok, const char* where, const char* field, const char* requirement, const T& value) {
  if (!ok) {
    throw ConfigError(std::string(where) + ": " + field + " " + requirement + ", got " + to_text(value));
  }
}

template <class T>
bool finite_positive(T x) {
  return std::isfinite(static_cast<double>(x)) && x > T(0);
}
}  // namespace detail
}  // namespace simbelief

/// Debug-only precondition check. Define SIMBELIEF_ASSERT before including any simbelief header to
/// override it (the tests make it throw).
#ifndef SIMBELIEF_ASSERT
#ifdef NDEBUG
#define SIMBELIEF_ASSERT(cond, msg) ((void)0)
#else
#include <cassert>
#define SIMBELIEF_ASSERT(cond, msg) assert((cond) && (msg))
#endif
#endif
