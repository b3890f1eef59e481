// SPDX-License-Identifier: MIT
// core/math.hpp: hand values of the scalar helpers.
#include <doctest/doctest.h>
#include <simbelief/core/math.hpp>

#include <cmath>

namespace sb = simbelief;

TEST_CASE("math: Huber (beta = 1) hand values, docs/algorithm.md §9 item 5") {
  CHECK(sb::huber(0.5) == doctest::Approx(0.125));
  CHECK(sb::huber(2.0) == doctest::Approx(1.5));
  CHECK(sb::huber(-1.0) == doctest::Approx(0.5));
  CHECK(sb::huber_derivative(0.5) == doctest::Approx(0.5));
  CHECK(sb::huber_derivative(-3.0) == doctest::Approx(-1.0));
  CHECK(sb::sigmoid(0.0) == doctest::Approx(0.5));
  CHECK(sb::log_sum_exp(1000.0, 1000.0) == doctest::Approx(1000.0 + std::log(2.0)));
}
