// SPDX-License-Identifier: MIT
/// @file
/// @brief BlockAdam<S>: one Adam over every parameter block of a component, with optional
/// global-norm clipping across the blocks (torch clip_grad_norm_ over the component's parameters).
#pragma once
#include <simbelief/core/concepts.hpp>
#include <simbelief/optim/adam.hpp>

#include <cmath>
#include <string>
#include <vector>

namespace simbelief {

/// Adam over a ParameterBlocks component (or over any list of blocks added by hand). Adam is
/// elementwise, so per-block moments with a shared step count equal one torch.optim.Adam over all
/// the component's tensors.
/// @tparam S float or double
template <class S>
class BlockAdam {
 public:
  using Scalar = S;
  BlockAdam() = default;

  /// Optimizes every block of `component` (blocks are looked up afresh at each step).
  template <ParameterBlocks C>
    requires std::same_as<typename C::Scalar, S>
  BlockAdam(C& component, AdamConfig config) : config_(config) {
    for (std::size_t i = 0; i < component.num_parameter_blocks(); ++i) {
      blocks_.push_back(i);
      adams_.emplace_back(component.parameters(i).size(), config);
    }
  }

  /// Optimizes only the listed blocks of `component` (e.g. one part of a model).
  template <ParameterBlocks C>
    requires std::same_as<typename C::Scalar, S>
  BlockAdam(C& component, std::vector<std::size_t> blocks, AdamConfig config)
      : config_(config), blocks_(std::move(blocks)) {
    for (std::size_t i : blocks_) adams_.emplace_back(component.parameters(i).size(), config);
  }

  /// One step for every block. With max_norm > 0 the gradients are first rescaled so that their
  /// joint L2 norm is at most max_norm; returns that norm before clipping.
  template <ParameterBlocks C>
  double step(C& component, double max_norm = 0.0) {
    double norm2 = 0;
    for (std::size_t b : blocks_) norm2 += double(component.gradients(b).squaredNorm());
    const double norm = std::sqrt(norm2);
    if (max_norm > 0) {
      const double coefficient = max_norm / (norm + 1e-6);
      if (coefficient < 1)
        for (std::size_t b : blocks_) component.gradients(b) *= S(coefficient);
    }
    for (std::size_t i = 0; i < adams_.size(); ++i)
      adams_[i].step(component.parameters(blocks_[i]), component.gradients(blocks_[i]));
    return norm;
  }

  const AdamConfig& config() const noexcept { return config_; }
  std::size_t num_blocks() const noexcept { return adams_.size(); }
  const BasicAdam<S>& block(std::size_t i) const { return adams_[i]; }

  template <class Archive>
  void serialize(Archive& ar) {
    std::int64_t n = static_cast<std::int64_t>(adams_.size());
    ar("blocks", n);
    if (n != static_cast<std::int64_t>(adams_.size()))
      throw SerializationError("BlockAdam: block count " + std::to_string(n) + " does not match " +
                               std::to_string(adams_.size()));
    for (std::size_t i = 0; i < adams_.size(); ++i) ar(("block" + std::to_string(i)).c_str(), adams_[i]);
  }

 private:
  AdamConfig config_{};
  std::vector<std::size_t> blocks_;
  std::vector<BasicAdam<S>> adams_;
};

}  // namespace simbelief
