// SPDX-License-Identifier: MIT
/// @file
/// @brief Compute: how the products of one call run (on this thread alone or with a second lane,
/// float32 or bfloat16 operands), handed explicitly to every forward and backward that has products.
#pragma once
#include <simbelief/core/types.hpp>

namespace simbelief {
namespace detail {
class WorkerLane;
struct ComputeAccess;
}  // namespace detail

/// How one call's products run: a small value passed down through every forward, backward and
/// update that multiplies matrices, so that nothing about it is hidden in thread state.
///
/// `Compute{}` (the default argument everywhere) runs everything on the calling thread with float32
/// products. An ExecutionContext hands out the others (`ExecutionContext::compute()`): with 2 or
/// more threads it carries the context's product lane, on which each large product runs half of its
/// columns or rows (cut where the shapes say, so the bits are the same either way), and it carries
/// the context's product precision. Copy it freely; it does not own the lane, so it is valid while
/// its context lives and is used by one caller at a time.
class Compute {
 public:
  constexpr Compute() noexcept = default;

  /// Precision of the float products (float32 unless an ExecutionContext says otherwise).
  constexpr ProductPrecision products() const noexcept { return products_; }
  /// Whether large products may hand half of their work to a second core.
  constexpr bool has_lane() const noexcept { return lane_ != nullptr; }
  /// The same precision with no lane: for work that itself runs on the lane (nothing nests).
  constexpr Compute without_lane() const noexcept {
    Compute c = *this;
    c.lane_ = nullptr;
    return c;
  }

 private:
  friend struct detail::ComputeAccess;
  detail::WorkerLane* lane_ = nullptr;
  ProductPrecision products_ = ProductPrecision::float32;
};

namespace detail {
/// The library's own door to a Compute's parts (the kernels and the ExecutionContext).
struct ComputeAccess {
  static WorkerLane* lane(const Compute& c) noexcept { return c.lane_; }
  static constexpr Compute make(WorkerLane* lane, ProductPrecision products) noexcept {
    Compute c;
    c.lane_ = lane;
    c.products_ = products;
    return c;
  }
};
}  // namespace detail
}  // namespace simbelief
