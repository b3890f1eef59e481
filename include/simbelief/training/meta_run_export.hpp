// SPDX-License-Identifier: MIT
/// @file
/// @brief export_trained_policy: a MetaRun's --export-policy step, for the compositions the policy
/// exporter supports (docs/export.md), and a clear error for the others.
#pragma once
#include <simbelief/core/error.hpp>
#include <simbelief/export/policy_export.hpp>
#include <simbelief/io/file.hpp>

#include <cctype>
#include <concepts>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <type_traits>

namespace simbelief {

/// A trainer whose adaptive policy write_policy_header can write: float, a BasicGRU context
/// encoder, BasicMLP psi_l and policy network (the default composition).
template <class Trainer>
concept PolicyExportableTrainer = requires(const Trainer& t) {
  t.learner().encoder().net();
  t.learner().latent_network();
  t.agent().policy().net();
} && std::same_as<std::remove_cvref_t<decltype(std::declval<const Trainer&>().learner().encoder().net())>, BasicGRU<float>> &&
  std::same_as<std::remove_cvref_t<decltype(std::declval<const Trainer&>().learner().latent_network())>, BasicMLP<float>> &&
  std::same_as<std::remove_cvref_t<decltype(std::declval<const Trainer&>().agent().policy().net())>, BasicMLP<float>>;

/// Writes the trainer's policy to `file` as a C++ header whose namespace is the file's stem made an
/// identifier; prints where it went. Throws ConfigError for a composition the exporter does not
/// support.
template <class Trainer>
void export_trained_policy(const Trainer& trainer, const std::filesystem::path& file) {
  if constexpr (PolicyExportableTrainer<Trainer>) {
    std::string name = file.stem().string();
    for (char& ch : name)
      if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
    if (name.empty() || std::isdigit(static_cast<unsigned char>(name[0]))) name = "policy_" + name;
    std::ostringstream header;
    write_policy_header(header, trainer, name);
    if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path());
    write_file_atomically(file, header.str());
    std::printf("policy of iteration %ld exported to %s (namespace %s)\n", long(trainer.iteration()), file.c_str(),
                name.c_str());
  } else {
    throw ConfigError("export_policy: this composition's policy cannot be exported (write_policy_header needs a "
                      "float BasicGRU encoder and BasicMLP psi_l and policy networks)");
  }
}

}  // namespace simbelief
