// SPDX-License-Identifier: MIT
/// @file
/// @brief Correctly rounded square roots of Eigen array expressions, the same bits on every CPU.
///
/// Why not Eigen's own: Eigen 3.4 defines EIGEN_FAST_MATH to 1 unless the user says otherwise,
/// and then evaluates `sqrt()` and `rsqrt()` of float packets from the CPU's reciprocal-square-root
/// estimate (`vrsqrt14ps` with AVX-512, `rsqrtps` with SSE and AVX) and one Newton step. That result
/// is not correctly rounded. It also differs from the scalar `std::sqrt` that Eigen uses for an
/// array's last few elements, and it depends on the estimate table, which is not the same on AMD and
/// Intel CPUs. So one seed could train differently on two machines with the same build flags. The
/// IEEE square-root instructions (`vsqrtps`, `sqrtps`, NEON `fsqrt`) are correctly rounded
/// everywhere. The cost difference is negligible here: these run on parameter vectors and per-row
/// or per-column statistics, never on whole activation matrices.
#pragma once
#include <Eigen/Core>
#include <cmath>
#if defined(__SSE2__) || defined(_M_X64)
#include <immintrin.h>
#endif
#if defined(__aarch64__)
#include <arm_neon.h>
#endif

namespace simbelief::detail {

/// Any packet type without an intrinsic below: lane by lane through std::sqrt (correctly rounded).
template <class Packet>
Packet packet_sqrt(const Packet& x) {
  using Scalar = typename Eigen::internal::unpacket_traits<Packet>::type;
  constexpr int lanes = Eigen::internal::unpacket_traits<Packet>::size;
  alignas(64) Scalar v[lanes];
  Eigen::internal::pstoreu(v, x);
  for (int i = 0; i < lanes; ++i) v[i] = std::sqrt(v[i]);
  return Eigen::internal::ploadu<Packet>(v);
}
#if defined(__SSE2__) || defined(_M_X64)
inline __m128 packet_sqrt(const __m128& x) { return _mm_sqrt_ps(x); }
inline __m128d packet_sqrt(const __m128d& x) { return _mm_sqrt_pd(x); }
#endif
#if defined(__AVX__)
inline __m256 packet_sqrt(const __m256& x) { return _mm256_sqrt_ps(x); }
inline __m256d packet_sqrt(const __m256d& x) { return _mm256_sqrt_pd(x); }
#endif
#if defined(__AVX512F__)
inline __m512 packet_sqrt(const __m512& x) { return _mm512_sqrt_ps(x); }
inline __m512d packet_sqrt(const __m512d& x) { return _mm512_sqrt_pd(x); }
#endif
#if defined(__aarch64__)
inline float32x2_t packet_sqrt(const float32x2_t& x) { return vsqrt_f32(x); }
inline float32x4_t packet_sqrt(const float32x4_t& x) { return vsqrtq_f32(x); }
inline float64x2_t packet_sqrt(const float64x2_t& x) { return vsqrtq_f64(x); }
#endif

/// sqrt(x), correctly rounded in every lane and in the scalar tail.
struct ExactSqrtOp {
  template <class S>
  S operator()(const S& x) const {
    return std::sqrt(x);
  }
  template <class Packet>
  Packet packetOp(const Packet& x) const {
    return packet_sqrt(x);
  }
};

/// 1 / sqrt(x) as two correctly rounded operations (what PyTorch's `rsqrt` and `1 / sqrt` give).
struct ExactRsqrtOp {
  template <class S>
  S operator()(const S& x) const {
    return S(1) / std::sqrt(x);
  }
  template <class Packet>
  Packet packetOp(const Packet& x) const {
    using Scalar = typename Eigen::internal::unpacket_traits<Packet>::type;
    return Eigen::internal::pdiv(Eigen::internal::pset1<Packet>(Scalar(1)), packet_sqrt(x));
  }
};

/// Element-wise correctly rounded sqrt of an Eigen array expression (use instead of `.sqrt()`).
template <class Derived>
auto exact_sqrt(const Eigen::ArrayBase<Derived>& x) {
  return x.unaryExpr(ExactSqrtOp{});
}
/// Element-wise 1 / sqrt, each step correctly rounded (use instead of `.rsqrt()`).
template <class Derived>
auto exact_rsqrt(const Eigen::ArrayBase<Derived>& x) {
  return x.unaryExpr(ExactRsqrtOp{});
}

}  // namespace simbelief::detail

namespace Eigen::internal {
template <>
struct functor_traits<simbelief::detail::ExactSqrtOp> {
  enum { Cost = 5 * NumTraits<float>::MulCost, PacketAccess = 1 };
};
template <>
struct functor_traits<simbelief::detail::ExactRsqrtOp> {
  enum { Cost = 6 * NumTraits<float>::MulCost, PacketAccess = 1 };
};
}  // namespace Eigen::internal
