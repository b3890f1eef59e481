// SPDX-License-Identifier: MIT
/// @file
/// @brief The config description protocol: every Config lists its fields by name to a visitor, and
/// every enum a Config holds lists its value names, so that one description serves the JSON writer
/// and reader, `--dump-config`, the error-key finder and the field-count test for any composition.
///
/// A Config describes itself by a `describe(v, c)` found by argument-dependent lookup, written next
/// to its definition (the library's are hidden friends of the struct):
/// @code
/// struct MyNet::Config {
///   Index width = 32;
///   Activation activation = Activation::relu;
///   template <class V, class Self>
///     requires std::same_as<std::remove_const_t<Self>, Config>
///   friend void describe(V& v, Self& c) { v("width", c.width); v("activation", c.activation); }
/// };
/// @endcode
/// `v(name, field)` is called once per field, in document order, with `Self` = `const Config` when
/// writing and `Config` when reading; a field that is itself a Config is visited the same way and
/// relies on its own describe. An enum names its values by `constexpr auto enum_names(E)` (an array
/// of EnumName<E>), also found by argument-dependent lookup.
#pragma once
#include <concepts>
#include <cstddef>
#include <string_view>
#include <type_traits>

namespace simbelief {

/// One value of a config enum and its name in documents (what enum_names(E) lists).
template <class E>
struct EnumName {
  E value;
  std::string_view name;
};

/// An enum that lists its value names by `enum_names(E)`, found by argument-dependent lookup.
template <class E>
concept NamedEnum = std::is_enum_v<E> && requires(E e) {
  { enum_names(e)[std::size_t{0}] } -> std::convertible_to<EnumName<E>>;
  enum_names(e).size();
};

/// The name of `e`, or "?" for a value enum_names does not list.
template <NamedEnum E>
constexpr std::string_view enum_name(E e) {
  for (const auto& n : enum_names(e))
    if (n.value == e) return n.name;
  return "?";
}

/// A value that lists its fields to visitor V by `describe(v, c)` (argument-dependent lookup).
template <class T, class V>
concept Described = requires(V& v, T& c) { describe(v, c); };

/// Copies every field of `from` into the field of `to` with the same name and the same type, so
/// that one composition's Config can start from another's (e.g. a baseline's trainer Config from
/// SimBelief's preset); fields whose names or types differ are left as they are in `to`.
template <class To, class From>
void copy_matching_fields(To& to, const From& from) {
  auto into = [&from](std::string_view name, auto& target) {
    using Target = std::remove_cvref_t<decltype(target)>;
    auto match = [&](std::string_view source_name, const auto& source) {
      if constexpr (std::same_as<std::remove_cvref_t<decltype(source)>, Target>)
        if (source_name == name) target = source;
    };
    describe(match, from);
  };
  describe(into, to);
}

}  // namespace simbelief
