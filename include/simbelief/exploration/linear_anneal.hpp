// SPDX-License-Identifier: MIT
/// @file
/// @brief LinearAnneal: a weight that falls linearly from 1 to 0 over a budget of steps (HyperX's
/// bonus weight w(t) = 1 - steps / total; docs/baselines.md, "HyperX").
#pragma once
#include <simbelief/core/error.hpp>

#include <algorithm>

namespace simbelief {

/// w(steps) = clamp(1 - steps / total, 0, 1): 1 at the start, 0 from `total` steps on.
class LinearAnneal {
 public:
  /// @throws ConfigError unless total > 0
  explicit LinearAnneal(double total) : total_(total) {
    detail::require(total > 0, "LinearAnneal", "total", "must be > 0", total);
  }
  double operator()(double steps) const noexcept { return std::clamp(1.0 - steps / total_, 0.0, 1.0); }
  double total() const noexcept { return total_; }

 private:
  double total_;
};

}  // namespace simbelief
