// SPDX-License-Identifier: MIT
// core/random.hpp: reproducible streams and the moments of the library samplers.
#include <doctest/doctest.h>
#include <simbelief/core/random.hpp>

#include <algorithm>
#include <cmath>

namespace sb = simbelief;

TEST_CASE("random: library samplers are reproducible and have the right moments") {
  sb::Rng a(5), b(5);
  for (int i = 0; i < 100; ++i) CHECK(sb::standard_normal(a) == sb::standard_normal(b));
  sb::Rng rng(11);
  Eigen::VectorXd x(200000);
  sb::fill_standard_normal(x, rng);
  CHECK(std::abs(x.mean()) < 0.01);
  CHECK(std::abs((x.array() - x.mean()).square().mean() - 1.0) < 0.01);
  double lo = 1, hi = 0;
  for (int i = 0; i < 10000; ++i) {
    const double u = sb::uniform01(rng);
    lo = std::min(lo, u);
    hi = std::max(hi, u);
  }
  CHECK(lo >= 0.0);
  CHECK(hi < 1.0);
  int counts[3] = {0, 0, 0};
  for (int i = 0; i < 30000; ++i) ++counts[sb::uniform_index(rng, 3)];
  for (int c : counts) CHECK(std::abs(c - 10000) < 400);
}
