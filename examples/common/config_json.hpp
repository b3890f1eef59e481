// SPDX-License-Identifier: MIT
// JSON configs of the examples: the library's description of every Config (core/describe.hpp,
// next to each Config), written by io/config_json_writer.hpp and read strictly by the optional
// io/json_config.hpp (nlohmann-json), under the names the example driver uses.
// An environment adds its own part by a describe() overload found by argument-dependent lookup.
#pragma once
#include <simbelief/io/config_error_path.hpp>
#include <simbelief/io/config_json_writer.hpp>
#include <simbelief/io/json_config.hpp>
#include <simbelief/simbelief.hpp>
#include <simbelief/training/meta_trainer.hpp>

#include <nlohmann/json.hpp>

#include <string>

namespace example {
namespace sb = simbelief;
using Json = nlohmann::ordered_json;
using ConfigFileError = sb::io::ConfigFileError;
using JsonReader = sb::io::JsonConfigReader;
using sb::io::config_error_path;

/// A described value as a JSON document (the library's writer; same text as config.json).
template <class T>
Json to_json(const T& value) {
  return sb::io::to_nlohmann_json(value);
}

/// Reads `j` over `value` (strict; omitted keys keep value's fields). `path` prefixes messages.
template <class T>
void from_json(const Json& j, T& value, const std::string& path = "") {
  sb::io::read_config_json(j, value, path);
}

}  // namespace example
