// SPDX-License-Identifier: MIT
// detail/box_muller.hpp: the vectorised float normals have the bits of the scalar path.
#include <doctest/doctest.h>
#include <simbelief/core/random.hpp>
#include <simbelief/detail/box_muller.hpp>

#include <cstring>
#include <vector>

namespace sb = simbelief;

TEST_CASE("random: float normals (eight Box-Muller pairs at a time) have the scalar path's bits") {
  // fill_standard_normal<float> computes log/cos/sin as its own polynomials and falls back to the C
  // library's where the float rounding is undecided (detail/box_muller.hpp); every float must be the
  // scalar path's: double Box-Muller with std::log/cos/sin, rounded once. 3 million values and odd
  // sizes (the pair loop's tail), then inputs at the edges: u1 = 1 (radius 0, -0 from sqrt(-0)),
  // the smallest u1, and angles on the quadrant boundaries.
  auto scalar_fill = [](sb::Index n, sb::Rng& rng) {
    std::vector<float> out(static_cast<std::size_t>(n));
    sb::Index i = 0;
    for (; i + 1 < n; i += 2) {
      const double u1 = 1.0 - sb::uniform01(rng), u2 = sb::uniform01(rng);
      double x, y;
      sb::detail::box_muller_scalar(u1, u2, x, y);
      out[std::size_t(i)] = float(x);
      out[std::size_t(i + 1)] = float(y);
    }
    if (i < n) out[std::size_t(i)] = float(sb::standard_normal(rng));
    return out;
  };
  sb::Rng a(91), b(91);
  sb::Index checked = 0;
  for (sb::Index n : {1, 2, 3, 15, 16, 17, 127, 128, 129, 1000001, 2000000}) {
    sb::Matrix<float> m(1, n);
    sb::fill_standard_normal(m, a);
    const std::vector<float> expected = scalar_fill(n, b);
    CHECK(std::memcmp(m.data(), expected.data(), sizeof(float) * std::size_t(n)) == 0);
    CHECK(a() == b());  // the same number of draws
    checked += n;
  }
  CHECK(checked > 3000000);
  std::vector<double> u1(64, 0.5), u2(64);
  for (std::size_t p = 0; p < u2.size(); ++p) u2[p] = double(p % 9) / 8.0;  // 0, 1/8, ..., 1 (angles k pi/4)
  u1[0] = 1.0;
  u1[1] = 0x1.0p-53;
  u1[2] = 1.0 - 0x1.0p-53;
  u2[3] = 1.0 - 0x1.0p-53;
  u2[4] = 0.25 - 0x1.0p-55;
  u2[5] = 0.75 + 0x1.0p-54;
  std::vector<float> fast(128);
  sb::detail::box_muller_floats(u1.data(), u2.data(), 64, fast.data());
  for (std::size_t p = 0; p < 64; ++p) {
    CAPTURE(p);
    double x, y;
    sb::detail::box_muller_scalar(u1[p], u2[p], x, y);
    const float fx = float(x), fy = float(y);
    CHECK(std::memcmp(&fast[2 * p], &fx, sizeof(float)) == 0);
    CHECK(std::memcmp(&fast[2 * p + 1], &fy, sizeof(float)) == 0);
  }
}
