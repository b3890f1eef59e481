// SPDX-License-Identifier: MIT
// Test helper: checks that a Config's describe() (core/describe.hpp) names each field of the
// aggregate once, with the fields counted at compile time.
#pragma once
#include <doctest/doctest.h>

#include <cstddef>
#include <set>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace simbelief::test {

// ---- fields of an aggregate, counted at compile time ---------------------------------------------
/// Converts to any field type; only named in unevaluated operands.
struct AnyField {
  template <class U>
  operator U() const;
};

/// Whether T{AnyField{} x N} is well-formed. Each AnyField initialises one field, also a field that
/// is itself an aggregate (a Config, std::array): brace elision applies only to an initializer that
/// cannot initialise the element, and AnyField converts to every type. std::vector, std::string and
/// enums take it through the conversion template (copy-initialisation considers no converting
/// constructor that would need a second user-defined conversion, so there is no ambiguity). A field
/// type with a constructor template taking anything (std::optional, std::function) would be
/// ambiguous; no Config holds one.
template <class T, std::size_t N>
constexpr bool initializable_with() {
  return []<std::size_t... I>(std::index_sequence<I...>) {
    return requires { T{(void(I), AnyField{})...}; };
  }(std::make_index_sequence<N>{});
}

/// The number of fields of aggregate T: the largest N for which initializable_with<T, N>.
template <class T, std::size_t N = 0>
constexpr std::size_t field_count() {
  if constexpr (!initializable_with<T, N + 1>()) return N;
  else return field_count<T, N + 1>();
}

// ---- names a description visits ---------------------------------------------------------------------
struct NameCounter {
  std::vector<std::string> names;
  template <class T>
  void operator()(const char* key, const T&) {
    names.emplace_back(key);
  }
};

/// Checks that describe() names as many fields as T has, each once.
template <class T>
void check_description(const char* type) {
  static_assert(std::is_aggregate_v<T>);
  const T value{};
  NameCounter counter;
  describe(counter, value);
  const std::set<std::string> unique(counter.names.begin(), counter.names.end());
  INFO(std::string(type));
  CHECK(counter.names.size() == field_count<T>());
  CHECK(unique.size() == counter.names.size());
}

}  // namespace simbelief::test
