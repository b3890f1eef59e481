// SPDX-License-Identifier: MIT
// detail/exact_sqrt.hpp: correctly rounded sqrt and rsqrt in every packet lane and the tail.
#include <doctest/doctest.h>
#include <simbelief/core/random.hpp>
#include <simbelief/detail/exact_sqrt.hpp>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>

namespace sb = simbelief;

// Eigen's default EIGEN_FAST_MATH builds float sqrt/rsqrt packets from the CPU's estimate
// instruction plus a Newton step (wrong in about 4 of 10 floats, and CPU-dependent). Ours must
// equal the correctly rounded scalar result in every lane and in the tail, for every length.
template <class S>
void check_exact_sqrt_bits() {
  sb::Rng rng(11);
  std::uniform_real_distribution<double> log_magnitude(-30.0, 30.0);
  for (sb::Index n : {1, 3, 7, 8, 15, 16, 17, 31, 33, 64, 100, 4099}) {
    Eigen::Array<S, Eigen::Dynamic, 1> x(n);
    for (sb::Index i = 0; i < n; ++i) x[i] = S(std::exp(log_magnitude(rng)));
    const Eigen::Array<S, Eigen::Dynamic, 1> root = sb::detail::exact_sqrt(x);
    const Eigen::Array<S, Eigen::Dynamic, 1> inverse_root = sb::detail::exact_rsqrt(x + S(0));
    sb::Index wrong = 0;
    for (sb::Index i = 0; i < n; ++i) {
      wrong += root[i] != std::sqrt(x[i]);
      wrong += inverse_root[i] != S(1) / std::sqrt(x[i]);
    }
    CHECK_MESSAGE(wrong == 0, "length ", n);
  }
  // Edge values in a packet's lanes and in the tail: 0, -0, the smallest subnormal, inf, -1, NaN.
  Eigen::Array<S, Eigen::Dynamic, 1> edge(19);
  edge.setConstant(S(4));
  const S values[6] = {S(0), S(-0.0), std::numeric_limits<S>::denorm_min(), std::numeric_limits<S>::infinity(),
                       S(-1), std::numeric_limits<S>::quiet_NaN()};
  for (int k = 0; k < 6; ++k) edge[k] = edge[13 + k] = values[k];
  const Eigen::Array<S, Eigen::Dynamic, 1> root = sb::detail::exact_sqrt(edge);
  const Eigen::Array<S, Eigen::Dynamic, 1> inverse_root = sb::detail::exact_rsqrt(edge);
  for (sb::Index i = 0; i < edge.size(); ++i) {
    const S r = std::sqrt(edge[i]), ir = S(1) / std::sqrt(edge[i]);
    CHECK((std::isnan(r) ? bool(std::isnan(root[i])) : std::memcmp(&r, &root[i], sizeof(S)) == 0));
    CHECK((std::isnan(ir) ? bool(std::isnan(inverse_root[i])) : std::memcmp(&ir, &inverse_root[i], sizeof(S)) == 0));
  }
}

TEST_CASE("math: exact_sqrt and exact_rsqrt are correctly rounded in every lane and the tail") {
  check_exact_sqrt_bits<float>();
  check_exact_sqrt_bits<double>();
}
