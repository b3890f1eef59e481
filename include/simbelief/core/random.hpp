// SPDX-License-Identifier: MIT
/// @file
/// @brief Library-owned samplers (uniform, normal) that give bitwise-identical streams on every
/// standard library, unlike std::normal_distribution.
#pragma once
#include <simbelief/core/types.hpp>
#include <simbelief/detail/box_muller.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <type_traits>

namespace simbelief {

/// Uniform double in [0, 1) from the top 53 bits of one Rng draw.
inline double uniform01(Rng& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

/// Uniform double in [lo, hi).
inline double uniform(Rng& rng, double lo, double hi) { return lo + (hi - lo) * uniform01(rng); }

/// Uniform integer in [0, n) (n > 0), by rejection so it is unbiased.
inline std::uint64_t uniform_index(Rng& rng, std::uint64_t n) {
  const std::uint64_t limit = (~std::uint64_t(0)) - (~std::uint64_t(0)) % n;
  std::uint64_t x = rng();
  while (x >= limit) x = rng();
  return x % n;
}

/// Standard normal by Box-Muller; consumes exactly two Rng draws per call.
inline double standard_normal(Rng& rng) {
  const double u1 = 1.0 - uniform01(rng);  // (0, 1]: log is finite
  const double u2 = uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

/// Fills m with independent standard normals, two per Box-Muller pair (column-major order).
template <class Derived>
void fill_standard_normal(Eigen::DenseBase<Derived>& m, Rng& rng) {
  using S = typename Derived::Scalar;
  const Index n = m.size();
  S* data = m.derived().data();
  Index i = 0;
  if constexpr (std::is_same_v<S, float>) {
    // The same draws in the same order, the log/cos/sin eight pairs at a time: the same floats
    // (detail/box_muller.hpp says why), at a fraction of the C library's cost.
    constexpr Index chunk = 64;
    double u1[chunk], u2[chunk];
    while (i + 1 < n) {
      const Index pairs = std::min<Index>(chunk, (n - i) / 2);
      for (Index p = 0; p < pairs; ++p) {
        u1[p] = 1.0 - uniform01(rng);
        u2[p] = uniform01(rng);
      }
      detail::box_muller_floats(u1, u2, pairs, data + i);
      i += 2 * pairs;
    }
  }
  for (; i + 1 < n; i += 2) {
    const double u1 = 1.0 - uniform01(rng);
    const double u2 = uniform01(rng);
    const double radius = std::sqrt(-2.0 * std::log(u1));
    const double angle = 2.0 * std::numbers::pi * u2;
    data[i] = static_cast<S>(radius * std::cos(angle));
    data[i + 1] = static_cast<S>(radius * std::sin(angle));
  }
  if (i < n) data[i] = static_cast<S>(standard_normal(rng));
}

/// Fills m with independent uniforms in [lo, hi).
template <class Derived>
void fill_uniform(Eigen::DenseBase<Derived>& m, Rng& rng, double lo, double hi) {
  using S = typename Derived::Scalar;
  S* data = m.derived().data();
  for (Index i = 0; i < m.size(); ++i) data[i] = static_cast<S>(uniform(rng, lo, hi));
}

}  // namespace simbelief
