// SPDX-License-Identifier: MIT
/// @file
/// @brief Reading any described config (core/describe.hpp) from JSON, strictly, with nlohmann-json.
///
/// Optional: the only library header that includes <nlohmann/json.hpp>, and simbelief.hpp does not
/// include it. Unknown keys, wrong types and unknown enum names are rejected with the key's path
/// (e.g. "trainer.agent.critic_optimizer.lr"); omitted keys keep the value they had (a preset's).
/// Value ranges stay the library's own ConfigError checks, run when a component is built
/// (io/config_error_path.hpp finds the key such an error is about). Writing is
/// io/config_json_writer.hpp; to_nlohmann_json gives its result as a nlohmann document.
#pragma once
#include <simbelief/core/describe.hpp>
#include <simbelief/io/config_json_writer.hpp>

#include <nlohmann/json.hpp>

#include <concepts>
#include <cstdint>
#include <limits>
#include <set>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>

namespace simbelief {
namespace io {

/// A config document that does not match the description (unknown key, wrong type, bad name).
class ConfigFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The visitor that reads each described field from a JSON object strictly; omitted keys keep
/// their current value. finish() then rejects the keys no description asked for.
class JsonConfigReader {
 public:
  using Json = nlohmann::ordered_json;

  JsonConfigReader(const Json& in, std::string path) : in_(in), path_(std::move(path)) {
    if (!in_.is_object()) fail(path_, "expected an object", in_);
  }
  template <class T>
  void operator()(const char* key, T& value) {
    seen_.insert(key);
    if (in_.contains(key)) read(in_.at(key), join(path_, key), value);
  }
  /// Rejects the keys no description asked for.
  void finish() const {
    for (auto it = in_.begin(); it != in_.end(); ++it)
      if (!seen_.count(it.key()))
        throw ConfigFileError(join(path_, it.key()) + ": unknown key (valid keys here: " + known() + ")");
  }
  /// Marks a key as handled elsewhere (so finish() accepts it).
  void accept(const std::string& key) { seen_.insert(key); }
  const Json& json() const { return in_; }
  const std::string& path() const { return path_; }

  /// Reads `j` into `value`; `path` is the key path used in messages.
  template <class T>
  static void read(const Json& j, const std::string& path, T& value) {
    if constexpr (std::same_as<T, bool>) {
      if (!j.is_boolean()) fail(path, "expected true or false", j);
      value = j.get<bool>();
    } else if constexpr (std::same_as<T, std::string>) {
      if (!j.is_string()) fail(path, "expected a string", j);
      value = j.get<std::string>();
    } else if constexpr (std::integral<T>) {
      if (!j.is_number_integer()) fail(path, "expected an integer", j);
      if constexpr (std::is_unsigned_v<T>) {
        if (j.is_number_unsigned()) value = j.get<T>();
        else if (j.get<std::int64_t>() < 0) fail(path, "expected a non-negative integer", j);
        else value = T(j.get<std::int64_t>());
      } else {
        if (j.is_number_unsigned() && j.get<std::uint64_t>() > std::uint64_t(std::numeric_limits<T>::max()))
          fail(path, "integer out of range", j);
        value = T(j.get<std::int64_t>());
      }
    } else if constexpr (std::floating_point<T>) {
      if (j.is_null()) {
        value = std::numeric_limits<T>::quiet_NaN();
      } else {
        if (!j.is_number()) fail(path, "expected a number (or null for NaN)", j);
        value = T(j.get<double>());
      }
    } else if constexpr (NamedEnum<T>) {
      if (j.is_string())
        for (const auto& [e, name] : enum_names(value))
          if (j.get<std::string>() == name) {
            value = e;
            return;
          }
      std::string names;
      for (const auto& [e, name] : enum_names(value)) names += (names.empty() ? "" : ", ") + std::string(name);
      fail(path, "expected one of " + names, j);
    } else if constexpr (ConfigVector<T>) {
      if (!j.is_array()) fail(path, "expected an array", j);
      T out;
      for (std::size_t i = 0; i < j.size(); ++i) {
        typename T::value_type x{};
        read(j[i], path + "[" + std::to_string(i) + "]", x);
        out.push_back(x);
      }
      value = std::move(out);
    } else {
      static_assert(Described<T, JsonConfigReader>, "no describe() for this config type (core/describe.hpp)");
      JsonConfigReader r(j, path);
      describe(r, value);
      r.finish();
    }
  }

  [[noreturn]] static void fail(const std::string& path, const std::string& what, const Json& got) {
    throw ConfigFileError(path + ": " + what + ", got " + got.dump());
  }

 private:
  static std::string join(const std::string& path, const std::string& key) { return path.empty() ? key : path + "." + key; }
  std::string known() const {
    std::string s;
    for (const auto& k : seen_) s += (s.empty() ? "" : ", ") + k;
    return s;
  }
  const Json& in_;
  std::string path_;
  std::set<std::string> seen_;
};

/// Reads `j` over `value` (strict; omitted keys keep value's fields). `path` prefixes messages.
template <class T>
void read_config_json(const nlohmann::ordered_json& j, T& value, const std::string& path = "") {
  JsonConfigReader::read(j, path, value);
}

/// The JSON form of a described value (io/config_json_writer.hpp) as a nlohmann document.
template <class T>
nlohmann::ordered_json to_nlohmann_json(const T& value) {
  return nlohmann::ordered_json::parse(config_json_value(value).dump());
}

}  // namespace io
}  // namespace simbelief
