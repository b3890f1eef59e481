// SPDX-License-Identifier: MIT
/// @file
/// @brief DiscountedReturnTracker: the discounted sum of a per-step signal along one stream of
/// steps, reset where an episode ends (HyperX's intrinsic return; docs/baselines.md, "HyperX").
#pragma once
#include <simbelief/core/error.hpp>

#include <cmath>

namespace simbelief {

/// R_t = gamma R_{t-1} + x_t along a stream of steps, with R = 0 again after a step that ends the
/// (BAMDP) episode. HyperX pushes every R_t into a RunningMeanStd and divides its bonuses by that
/// running standard deviation.
class DiscountedReturnTracker {
 public:
  /// @throws ConfigError unless gamma is in [0, 1]
  explicit DiscountedReturnTracker(double gamma = 0.99) : gamma_(gamma) {
    detail::require(gamma >= 0 && gamma <= 1, "DiscountedReturnTracker", "gamma", "must be in [0, 1]", gamma);
  }

  /// Adds step x and returns R after it; with `done` the next step starts from 0.
  double push(double x, bool done) {
    const double r = gamma_ * running_ + x;
    running_ = done ? 0.0 : r;
    return r;
  }
  /// Starts a new stream (R = 0).
  void reset() noexcept { running_ = 0.0; }
  double value() const noexcept { return running_; }
  double gamma() const noexcept { return gamma_; }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("running", running_);
  }

 private:
  double gamma_;
  double running_ = 0.0;
};

}  // namespace simbelief
