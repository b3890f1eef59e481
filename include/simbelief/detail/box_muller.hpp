// SPDX-License-Identifier: MIT
/// @file
/// @brief Private: Box-Muller pairs for float outputs, eight at a time on AVX-512, with exactly the
/// floats of the scalar path (fill_standard_normal in core/random.hpp).
///
/// The scalar path computes radius = sqrt(-2 log u1), angle = 2 pi u2 and radius * cos(angle),
/// radius * sin(angle) in double with the C library's log, cos and sin, then rounds to float. Here
/// log, cos and sin are polynomials in double whose relative error is below 2^-50 (the C library's
/// is below 2^-52), so both doubles lie within 2^-44 of each other, relatively. Each result x is
/// then checked: if x (1 - 2^-44) and x (1 + 2^-44) round to the same float, every double in between
/// does (rounding is monotone), the C library's included, and that float is the scalar path's. Where
/// they do not (about one value in a million, near a float rounding midpoint), the pair is computed
/// again by the scalar path. So the output is the scalar path's, bit for bit, at a fraction of its
/// cost (the C library's sincos saves and restores the rounding mode on every call).
#pragma once
#include <simbelief/core/types.hpp>
#include <simbelief/detail/portability.hpp>

#include <cmath>
#include <cstdint>
#include <numbers>

#if defined(__AVX512F__)
#include <immintrin.h>
#define SIMBELIEF_DETAIL_SIMD_BOX_MULLER 1
#endif

namespace simbelief::detail {

/// One Box-Muller pair in double, as the scalar path computes it (the reference for the SIMD path).
inline void box_muller_scalar(double u1, double u2, double& first, double& second) {
  const double radius = std::sqrt(-2.0 * std::log(u1));
  const double angle = 2.0 * std::numbers::pi * u2;
  first = radius * std::cos(angle);
  second = radius * std::sin(angle);
}

#if defined(SIMBELIEF_DETAIL_SIMD_BOX_MULLER)
namespace simd_box_muller {

/// log(u) for u in (0, 1] (normal doubles): u = m 2^k with m in [0.75, 1.5), log m = 2 atanh(s),
/// s = (m - 1) / (m + 1) in [-1/7, 1/5] (m - 1 is exact), atanh by its series to s^25 (the next term
/// is below 2^-60 of the sum), k ln 2 in two parts.
inline __m512d log(__m512d u) {
  const __m512d m = _mm512_getmant_pd(u, _MM_MANT_NORM_p75_1p5, _MM_MANT_SIGN_src);
  __m512d k = _mm512_getexp_pd(u);  // floor(log2 u)
  // getmant halves mantissas in [1.5, 2): their exponent is one more.
  k = _mm512_mask_add_pd(k, _mm512_cmp_pd_mask(m, _mm512_set1_pd(1.0), _CMP_LT_OQ), k, _mm512_set1_pd(1.0));
  const __m512d one = _mm512_set1_pd(1.0);
  const __m512d s = _mm512_div_pd(_mm512_sub_pd(m, one), _mm512_add_pd(m, one));
  const __m512d s2 = _mm512_mul_pd(s, s);
  // 2 atanh(s) = 2 s (1 + s^2/3 + s^4/5 + ... + s^24/25)
  __m512d p = _mm512_set1_pd(1.0 / 25.0);
  for (int n = 23; n >= 3; n -= 2) p = _mm512_fmadd_pd(p, s2, _mm512_set1_pd(1.0 / double(n)));
  p = _mm512_mul_pd(p, s2);                            // s^2/3 + ...
  const __m512d two_s = _mm512_add_pd(s, s);
  const __m512d log_m = _mm512_fmadd_pd(two_s, p, two_s);
  constexpr double ln2_hi = 0x1.62e42fefa3800p-1, ln2_lo = 0x1.ef35793c76730p-45;  // ln2_hi has 43 bits
  return _mm512_fmadd_pd(k, _mm512_set1_pd(ln2_hi), _mm512_fmadd_pd(k, _mm512_set1_pd(ln2_lo), log_m));
}

/// 1/n! for n <= 18, with the sign of the n-th Taylor term of sin (n odd) or cos (n even).
inline constexpr auto taylor_coefficients = [] {
  struct Table { double c[19]; } t{};
  double factorial = 1;
  for (int n = 0; n <= 18; ++n) {
    if (n > 0) factorial *= double(n);
    t.c[n] = ((n / 2) % 2 ? -1.0 : 1.0) / factorial;
  }
  return t;
}();

/// cos and sin of x in [0, 2 pi]: x = q pi/2 + r with pi/2 in three parts (r is accurate relative to
/// itself even next to a multiple of pi/2), Taylor polynomials on |r| <= pi/4 to r^17 and r^18.
inline void sincos(__m512d x, __m512d& c, __m512d& s) {
  constexpr double half_pi_1 = 0x1.921fb54442d18p0, half_pi_2 = 0x1.1a62633145c07p-54,
                   half_pi_3 = -0x1.f1976b7ed8fbcp-110;
  constexpr auto& t = taylor_coefficients.c;
  const __m512d q = _mm512_roundscale_pd(_mm512_mul_pd(x, _mm512_set1_pd(2.0 / std::numbers::pi)),
                                         _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m512d r = _mm512_fnmadd_pd(q, _mm512_set1_pd(half_pi_1), x);
  r = _mm512_fnmadd_pd(q, _mm512_set1_pd(half_pi_2), r);
  r = _mm512_fnmadd_pd(q, _mm512_set1_pd(half_pi_3), r);
  const __m512d r2 = _mm512_mul_pd(r, r);
  __m512d ps = _mm512_set1_pd(t[17]);  // sin r = r + r^3 (t3 + r^2 (t5 + ... + r^2 t17))
  SIMBELIEF_UNROLL(8)
  for (int n = 15; n >= 3; n -= 2) ps = _mm512_fmadd_pd(ps, r2, _mm512_set1_pd(t[n]));
  const __m512d sin_r = _mm512_fmadd_pd(_mm512_mul_pd(ps, r2), r, r);
  __m512d pc = _mm512_set1_pd(t[18]);  // cos r = 1 - r^2/2 + r^4 (t4 + ... + r^2 t18)
  SIMBELIEF_UNROLL(8)
  for (int n = 16; n >= 4; n -= 2) pc = _mm512_fmadd_pd(pc, r2, _mm512_set1_pd(t[n]));
  const __m512d cos_r = _mm512_fmadd_pd(_mm512_mul_pd(pc, r2), r2,
                                        _mm512_fnmadd_pd(r2, _mm512_set1_pd(0.5), _mm512_set1_pd(1.0)));
  // Quadrant q (0..4; 4 is 0): 0 (cos r, sin r), 1 (-sin r, cos r), 2 (-cos r, -sin r), 3 (sin r, -cos r).
  auto is = [&](double v) { return _mm512_cmp_pd_mask(q, _mm512_set1_pd(v), _CMP_EQ_OQ); };
  const __mmask8 q1 = is(1.0), q2 = is(2.0), q3 = is(3.0);
  const __mmask8 odd = q1 | q3, cos_negative = q1 | q2, sin_negative = q2 | q3;
  const __m512i cs = _mm512_castpd_si512(_mm512_mask_blend_pd(odd, cos_r, sin_r));
  const __m512i sn = _mm512_castpd_si512(_mm512_mask_blend_pd(odd, sin_r, cos_r));
  const __m512i sign = _mm512_set1_epi64(std::int64_t(0x8000000000000000ull));
  c = _mm512_castsi512_pd(_mm512_mask_xor_epi64(cs, cos_negative, cs, sign));
  s = _mm512_castsi512_pd(_mm512_mask_xor_epi64(sn, sin_negative, sn, sign));
}

/// Lanes whose float rounding is not decided by a 2^-44 relative interval around x.
inline unsigned undecided(__m512d x) {
  const __m256 lo = _mm512_cvtpd_ps(_mm512_mul_pd(x, _mm512_set1_pd(1.0 - 0x1.0p-44)));
  const __m256 hi = _mm512_cvtpd_ps(_mm512_mul_pd(x, _mm512_set1_pd(1.0 + 0x1.0p-44)));
  return ~unsigned(_mm256_movemask_ps(_mm256_cmp_ps(lo, hi, _CMP_EQ_OQ))) & 0xFFu;
}

}  // namespace simd_box_muller
#endif

/// out[2p], out[2p + 1] = the floats of the Box-Muller pair (u1[p], u2[p]) for p < pairs, as
/// box_muller_scalar rounds them.
inline void box_muller_floats(const double* u1, const double* u2, Index pairs, float* out) {
  Index p = 0;
#if defined(SIMBELIEF_DETAIL_SIMD_BOX_MULLER)
  for (; p + 8 <= pairs; p += 8) {
    const __m512d a = _mm512_loadu_pd(u1 + p), b = _mm512_loadu_pd(u2 + p);
    const __m512d radius = _mm512_sqrt_pd(_mm512_mul_pd(_mm512_set1_pd(-2.0), simd_box_muller::log(a)));
    const __m512d angle = _mm512_mul_pd(_mm512_set1_pd(2.0 * std::numbers::pi), b);
    __m512d c, s;
    simd_box_muller::sincos(angle, c, s);
    const __m512d first = _mm512_mul_pd(radius, c), second = _mm512_mul_pd(radius, s);
    const unsigned redo = simd_box_muller::undecided(first) | simd_box_muller::undecided(second);
    alignas(32) float f[8], g[8];
    _mm256_store_ps(f, _mm512_cvtpd_ps(first));
    _mm256_store_ps(g, _mm512_cvtpd_ps(second));
    for (int i = 0; i < 8; ++i) {
      if (redo & (1u << i)) {
        double x, y;
        box_muller_scalar(u1[p + i], u2[p + i], x, y);
        f[i] = static_cast<float>(x);
        g[i] = static_cast<float>(y);
      }
      out[2 * (p + i)] = f[i];
      out[2 * (p + i) + 1] = g[i];
    }
  }
#endif
  for (; p < pairs; ++p) {
    double x, y;
    box_muller_scalar(u1[p], u2[p], x, y);
    out[2 * p] = static_cast<float>(x);
    out[2 * p + 1] = static_cast<float>(y);
  }
}

}  // namespace simbelief::detail
