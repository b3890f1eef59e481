// SPDX-License-Identifier: MIT
/// @file
/// @brief RunningMeanStd: the running mean and variance of a stream of values, updated a batch at
/// a time (HyperX's normaliser of its exploration bonuses; docs/baselines.md, "HyperX").
#pragma once
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>

#include <cmath>

namespace simbelief {

/// Running mean and variance, merged a batch at a time by the parallel-variance formula (Chan et
/// al.): with the batch's mean m_b, *unbiased* variance v_b (torch's default) and size n,
///   delta = m_b - mean,  total = count + n,
///   mean <- mean + delta n / total,
///   var  <- (var count + v_b n + delta^2 count n / total) / total,  count <- total.
/// It starts from mean 0, variance 1 and count 1e-4, as HyperX's does, so that the first batch
/// dominates without a division by zero. A batch of one value has no unbiased variance; its v_b is
/// taken as 0 (torch gives NaN there; HyperX never updates with fewer than two values).
class RunningMeanStd {
 public:
  /// Merges the n values at `values` (n >= 1). Non-finite values make the statistics non-finite,
  /// which finite() reports.
  void update(const double* values, Index n) {
    detail::require(n >= 1, "RunningMeanStd", "n", "must be >= 1", n);
    double sum = 0;
    for (Index i = 0; i < n; ++i) sum += values[i];
    const double batch_mean = sum / double(n);
    double squares = 0;
    for (Index i = 0; i < n; ++i) squares += (values[i] - batch_mean) * (values[i] - batch_mean);
    const double batch_var = n > 1 ? squares / double(n - 1) : 0.0;
    const double delta = batch_mean - mean_, total = count_ + double(n);
    mean_ += delta * double(n) / total;
    var_ = (var_ * count_ + batch_var * double(n) + delta * delta * count_ * double(n) / total) / total;
    count_ = total;
  }

  double mean() const noexcept { return mean_; }
  double variance() const noexcept { return var_; }
  double count() const noexcept { return count_; }
  /// x / sqrt(variance + 1e-8): HyperX's normalised bonus (the mean is not subtracted).
  double scale(double x) const noexcept { return x / std::sqrt(var_ + 1e-8); }
  bool finite() const noexcept { return std::isfinite(mean_) && std::isfinite(var_); }

  template <class Archive>
  void serialize(Archive& ar) {
    ar("mean", mean_);
    ar("variance", var_);
    ar("count", count_);
  }

 private:
  double mean_ = 0.0, var_ = 1.0, count_ = 1e-4;
};

}  // namespace simbelief
