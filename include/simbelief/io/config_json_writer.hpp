// SPDX-License-Identifier: MIT
/// @file
/// @brief The JSON form of any described config (core/describe.hpp) as a JsonValue, without a JSON
/// library: what config.json and `--dump-config` hold. Reading it back is io/json_config.hpp.
///
/// Mapping: bool, integers and strings as themselves; floating point as numbers (NaN and infinities
/// as null); named enums by name; std::vector as an array; a described config as an object with one
/// member per described field, in description order.
#pragma once
#include <simbelief/core/describe.hpp>
#include <simbelief/io/json_value.hpp>

#include <cmath>
#include <concepts>
#include <string>
#include <vector>

namespace simbelief {
namespace io {

/// A std::vector (any element type the mapping knows).
template <class T>
concept ConfigVector = requires { typename T::value_type; } &&
                       std::same_as<T, std::vector<typename T::value_type, typename T::allocator_type>>;

template <class T>
JsonValue config_json_value(const T& value);

/// The visitor that writes each described field as a member of a JSON object.
class ConfigJsonWriter {
 public:
  explicit ConfigJsonWriter(JsonValue& out) : out_(out) {
    if (!out_.is_object()) out_ = JsonValue::object();
  }
  template <class T>
  void operator()(const char* key, const T& value) {
    out_[key] = config_json_value(value);
  }

 private:
  JsonValue& out_;
};

/// The JSON form of one value (a whole config, a sub-config or a leaf).
template <class T>
JsonValue config_json_value(const T& value) {
  if constexpr (std::same_as<T, bool> || std::same_as<T, std::string> || std::integral<T>) {
    return JsonValue(value);
  } else if constexpr (std::floating_point<T>) {
    return std::isfinite(value) ? JsonValue(double(value)) : JsonValue(nullptr);
  } else if constexpr (NamedEnum<T>) {
    return JsonValue(std::string(enum_name(value)));
  } else if constexpr (ConfigVector<T>) {
    JsonValue a = JsonValue::array();
    for (const auto& x : value) a.push_back(config_json_value(x));
    return a;
  } else {
    static_assert(Described<const T, ConfigJsonWriter>, "no describe() for this config type (core/describe.hpp)");
    JsonValue object = JsonValue::object();
    ConfigJsonWriter writer(object);
    describe(writer, value);
    return object;
  }
}

/// The config's JSON text as config.json holds it (nlohmann-compatible layout, see JsonValue::dump).
template <class T>
std::string config_json_text(const T& value, int indent = 2) {
  return config_json_value(value).dump(indent);
}

}  // namespace io
}  // namespace simbelief
