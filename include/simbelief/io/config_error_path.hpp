// SPDX-License-Identifier: MIT
/// @file
/// @brief config_error_path: the key of a described config (core/describe.hpp) that a library
/// ConfigError message is about, e.g. "trainer.agent.critic_optimizer.lr".
#pragma once
#include <simbelief/core/describe.hpp>

#include <concepts>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace simbelief {
namespace io {

/// Every leaf of a described value as (key path, value printed as the library's ConfigError does).
class ConfigLeafLister {
 public:
  explicit ConfigLeafLister(std::string path) : path_(std::move(path)) {}
  template <class T>
  void operator()(const char* key, const T& value) {
    const std::string p = path_.empty() ? key : path_ + "." + key;
    if constexpr (Described<const T, ConfigLeafLister>) {
      ConfigLeafLister child(p);
      describe(child, value);
      leaves.insert(leaves.end(), child.leaves.begin(), child.leaves.end());
    } else if constexpr (std::same_as<T, bool> || std::integral<T> || std::floating_point<T>) {
      std::ostringstream os;
      os << value;
      leaves.emplace_back(p, os.str());
    } else {
      leaves.emplace_back(p, "");
    }
  }
  std::vector<std::pair<std::string, std::string>> leaves;

 private:
  std::string path_;
};

/// For a ConfigError message "<Class>: <field> <requirement>, got <value>", the config keys under
/// `root` named <field> whose value prints as <value> (usually exactly one), comma-separated; all
/// keys named <field> when none prints so, and "" when the message has no such form.
template <class T>
std::string config_error_path(const std::string& message, const T& config, const std::string& root) {
  const auto colon = message.find(": ");
  if (colon == std::string::npos) return "";
  const auto field_end = message.find(' ', colon + 2);
  const std::string field = message.substr(colon + 2, field_end - colon - 2);
  const auto got = message.rfind(", got ");
  const std::string value = got == std::string::npos ? "" : message.substr(got + 6);
  ConfigLeafLister lister(root);
  describe(lister, config);
  std::string paths, by_name;
  for (const auto& [path, text] : lister.leaves) {
    const auto dot = path.rfind('.');
    if (path.substr(dot == std::string::npos ? 0 : dot + 1) != field) continue;
    by_name += (by_name.empty() ? "" : ", ") + path;
    if (text == value) paths += (paths.empty() ? "" : ", ") + path;
  }
  return paths.empty() ? by_name : paths;
}

}  // namespace io
}  // namespace simbelief
