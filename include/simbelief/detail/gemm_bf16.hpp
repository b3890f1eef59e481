// SPDX-License-Identifier: MIT
/// @file
/// @brief Private: float products on bfloat16 operands (bf16_gemm) on AVX512-BF16, where the
/// caller's ProductPrecision asks for them (dispatch in gemm.hpp); stores through own_gemm's tiles.
#pragma once
#include <simbelief/core/types.hpp>
#include <simbelief/detail/gemm_kernel.hpp>
#include <simbelief/detail/portability.hpp>
#include <simbelief/detail/product_precision.hpp>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

namespace simbelief {
namespace detail {
#if defined(SIMBELIEF_DETAIL_BF16_GEMM)
/// Float products on bfloat16 operands (ProductPrecision::bfloat16): C += A * B with every entry of
/// A and B rounded to bfloat16 (round to nearest even; the instruction treats float denormals as 0)
/// and the products summed in float by AVX512-BF16's `vdpbf16ps`, which multiplies and adds two
/// pairs along k per lane: twice the multiply-adds of a float FMA per instruction (measured 425
/// against 213 GFLOP/s, bench_peak-style loop) and half the operand bytes.
///
/// Both operands are converted per block, into thread-local scratch that grows on demand: A's
/// block of 256 along k as 32-row panels of pairs [pair][row] (read by the micro-kernel as two
/// vectors per pair), B's as panels of 192 columns whose pairs are laid out along k where B's
/// columns run along k (a forward or input gradient: one broadcast per column and pair), or along
/// the columns where B's rows are contiguous (a weight gradient, B = X^T). The rounding is fixed
/// per element, as in own_gemm: per block of 256 along k, sums from 0 in order of the pairs, then
/// c += sum; so the result does not depend on the blocking, the lanes or the rest of the shape.
/// The fused stores (Epilogue) are own_gemm's.
namespace bf16_gemm {
using own_gemm::Epilogue;
using own_gemm::View;
inline constexpr Index depth = product_depth;  // floats along k per block (128 pairs)
inline constexpr Index panel_cols = 192;       // B panel: 128 pairs x 192 columns x 4 B = 96 KB
inline constexpr Index block_cols = 12;

struct Scratch {
  std::vector<std::uint32_t> a, b;
};
inline Scratch& scratch() {
  thread_local Scratch s;
  return s;
}
inline std::uint32_t* room(std::vector<std::uint32_t>& v, std::size_t n) {
  if (v.size() < n) v.resize(n);  // grows on demand, then stays
  return v.data();
}

/// Interleaves the bfloat16 roundings of lo[0..15] and hi[0..15] into 16 pairs (lo in the low half).
inline __m512i pairs_of(__m512 lo, __m512 hi) {
  const __m512i both = (__m512i)_mm512_cvtne2ps_pbh(hi, lo);  // words 0-15: lo, 16-31: hi
  const __m512i order = _mm512_set_epi16(31, 15, 30, 14, 29, 13, 28, 12, 27, 11, 26, 10, 25, 9, 24, 8, 23, 7, 22, 6,
                                         21, 5, 20, 4, 19, 3, 18, 2, 17, 1, 16, 0);
  return _mm512_permutexvar_epi16(order, both);
}
/// The bfloat16 roundings of x[0, count) (count in 1..32; zeros beyond) as the pairs (x0, x1), (x2, x3), ...
inline __m512i consecutive_pairs(const float* x, Index count) {
  const __m512 lo = _mm512_maskz_loadu_ps(own_gemm::rows_mask(std::min<Index>(count, 16)), x);
  const __m512 hi = count > 16 ? _mm512_maskz_loadu_ps(own_gemm::rows_mask(count - 16), x + 16) : _mm512_setzero_ps();
  return (__m512i)_mm512_cvtne2ps_pbh(hi, lo);
}
/// One pair (lo, hi), rounded by the same instruction as the vectors.
inline std::uint32_t pair_of(float lo, float hi) {
  alignas(16) std::uint32_t out[4];
  _mm_store_si128(reinterpret_cast<__m128i*>(out), (__m128i)_mm_cvtne2ps_pbh(_mm_set_ss(hi), _mm_set_ss(lo)));
  return (out[0] & 0xFFFFu) | ((out[2] & 0xFFFFu) << 16);  // word 0: lo, word 4: hi
}

/// Packs A's rows [0, m) x k-range [p0, p0 + kb) into 32-row panels of pairs: panel r holds
/// out[r * 32 * kp + q * 32 + i] = (A(32 r + i, p0 + 2q), A(32 r + i, p0 + 2q + 1)), zero beyond.
inline void pack_a(Index m, Index p0, Index kb, View a, std::uint32_t* out) {
  const Index kp = (kb + 1) / 2, panels = (m + 31) / 32;
  for (Index r = 0; r < panels; ++r) {
    const Index i0 = 32 * r, rows = std::min<Index>(32, m - i0);
    std::uint32_t* panel = out + r * 32 * kp;
    if (a.row_stride == 1) {  // columns of A are contiguous (a weight, or dZ of a weight gradient)
      for (Index q = 0; q < kp; ++q) {
        const float* c0 = a.data + i0 + (p0 + 2 * q) * a.col_stride;
        const bool second = 2 * q + 1 < kb;
        for (Index v = 0; v < 2; ++v) {
          const Index n = rows - 16 * v;
          const __mmask16 mask = n >= 16 ? __mmask16(0xFFFF) : n > 0 ? own_gemm::rows_mask(n) : __mmask16(0);
          const __m512 lo = _mm512_maskz_loadu_ps(mask, c0 + 16 * v);
          const __m512 hi = second ? _mm512_maskz_loadu_ps(mask, c0 + a.col_stride + 16 * v) : _mm512_setzero_ps();
          _mm512_storeu_si512(panel + q * 32 + 16 * v, pairs_of(lo, hi));
        }
      }
    } else if (a.col_stride == 1) {  // rows of A are contiguous (a transposed weight): pairs along a row
      for (Index i = 0; i < 32; ++i) {
        if (i >= rows) {
          for (Index q = 0; q < kp; ++q) panel[q * 32 + i] = 0;
          continue;
        }
        const float* row = a.data + (i0 + i) * a.row_stride + p0;
        for (Index q0 = 0; q0 < kp; q0 += 16) {
          alignas(64) std::uint32_t pairs[16];
          _mm512_store_si512(pairs, consecutive_pairs(row + 2 * q0, std::min<Index>(32, kb - 2 * q0)));
          for (Index q = q0; q < std::min(kp, q0 + 16); ++q) panel[q * 32 + i] = pairs[q - q0];
        }
      }
    } else {
      for (Index q = 0; q < kp; ++q)
        for (Index i = 0; i < 32; ++i) {
          const float* e = a.data + (i0 + i) * a.row_stride + (p0 + 2 * q) * a.col_stride;
          panel[q * 32 + i] = i >= rows ? 0 : pair_of(e[0], 2 * q + 1 < kb ? e[a.col_stride] : 0.0f);
        }
    }
  }
}

/// Converts B's k-range [p0, p0 + kb) x columns [j0, j0 + nb) into pairs; returns the pair strides
/// (along k, along the columns) of the layout it chose.
inline std::pair<Index, Index> pack_b(Index p0, Index kb, Index j0, Index nb, View b, std::uint32_t* out) {
  const Index kp = (kb + 1) / 2;
  if (b.col_stride == 1 && b.row_stride != 1) {  // rows contiguous (B = X^T): pairs laid out along the columns
    for (Index q = 0; q < kp; ++q) {
      const float* r0 = b.data + (p0 + 2 * q) * b.row_stride + j0;
      const bool second = 2 * q + 1 < kb;
      for (Index j = 0; j < nb; j += 16) {
        const __mmask16 mask = own_gemm::rows_mask(std::min<Index>(16, nb - j));
        const __m512 lo = _mm512_maskz_loadu_ps(mask, r0 + j);
        const __m512 hi = second ? _mm512_maskz_loadu_ps(mask, r0 + b.row_stride + j) : _mm512_setzero_ps();
        _mm512_mask_storeu_epi32(out + q * nb + j, mask, pairs_of(lo, hi));
      }
    }
    return {nb, 1};
  }
  for (Index j = 0; j < nb; ++j) {  // pairs laid out along k, one column after the other
    std::uint32_t* column = out + j * kp;
    if (b.row_stride == 1) {
      const float* x = b.data + p0 + (j0 + j) * b.col_stride;
      for (Index q0 = 0; q0 < kp; q0 += 16) {
        const Index count = std::min<Index>(32, kb - 2 * q0);
        _mm512_mask_storeu_epi32(column + q0, own_gemm::rows_mask(std::min<Index>(16, kp - q0)),
                                 consecutive_pairs(x + 2 * q0, count));
      }
    } else {
      for (Index q = 0; q < kp; ++q) {
        const float* e = b.data + (p0 + 2 * q) * b.row_stride + (j0 + j) * b.col_stride;
        column[q] = pair_of(e[0], 2 * q + 1 < kb ? e[b.row_stride] : 0.0f);
      }
    }
  }
  return {1, kp};
}

/// C[0:16*V, 0:N] += A * B over kp pairs: a is a packed 32-row panel, b the pairs at strides bq, bj.
template <int V, int N>
inline void micro_kernel(Index kp, const std::uint32_t* a, const std::uint32_t* b, Index bq, Index bj, float* c,
                         Index ldc, __mmask16 tail, bool assign, const Epilogue& ep, bool first, bool last) {
  __m512 acc[V][N];
  SIMBELIEF_UNROLL(2)
  for (int v = 0; v < V; ++v)
    SIMBELIEF_UNROLL(12)
    for (int j = 0; j < N; ++j) acc[v][j] = _mm512_setzero_ps();
  for (Index q = 0; q < kp; ++q) {
    __m512bh column[V];
    SIMBELIEF_UNROLL(2)
    for (int v = 0; v < V; ++v) column[v] = (__m512bh)_mm512_loadu_si512(a + q * 32 + 16 * v);
    const std::uint32_t* pairs = b + q * bq;
    if (bq == 1 && (q & 15) == 0) {
      SIMBELIEF_UNROLL(12)
      for (int j = 0; j < N; ++j) _mm_prefetch(reinterpret_cast<const char*>(pairs + (N + j) * bj), _MM_HINT_T0);
    }
    if (q < N && last) own_gemm::prefetch_store_lines<V>(q, c, ldc, ep);
    SIMBELIEF_UNROLL(12)
    for (int j = 0; j < N; ++j) {
      const __m512bh entry = (__m512bh)_mm512_set1_epi32(int(pairs[j * bj]));
      SIMBELIEF_UNROLL(2)
      for (int v = 0; v < V; ++v) acc[v][j] = _mm512_dpbf16_ps(acc[v][j], column[v], entry);
    }
  }
  own_gemm::store_tile<V, N>(acc, c, ldc, tail, assign, ep, first, last);
}

template <int V, int... N>
inline void narrow_block(Index cols, std::integer_sequence<int, N...>, Index kp, const std::uint32_t* a,
                         const std::uint32_t* b, Index bq, Index bj, float* c, Index ldc, __mmask16 tail, bool assign,
                         const Epilogue& ep, bool first, bool last) {
  ((cols == N + 1 ? micro_kernel<V, N + 1>(kp, a, b, bq, bj, c, ldc, tail, assign, ep, first, last) : void()), ...);
}

template <int V>
inline void row_block(Index n, Index kp, const std::uint32_t* a, const std::uint32_t* b, Index bq, Index bj, float* c,
                      Index ldc, __mmask16 tail, bool assign, const Epilogue& ep, bool first, bool last) {
  Index j = 0;
  for (; j + block_cols <= n; j += block_cols)
    micro_kernel<V, block_cols>(kp, a, b + j * bj, bq, bj, c + j * ldc, ldc, tail, assign, ep.at(0, j), first, last);
  if (j < n)
    narrow_block<V>(n - j, std::make_integer_sequence<int, block_cols - 1>{}, kp, a, b + j * bj, bq, bj, c + j * ldc,
                    ldc, tail, assign, ep.at(0, j), first, last);
}

/// own_gemm::accumulate on bfloat16 operands (same arguments, same fused stores).
inline void accumulate(Index m, Index n, Index k, View a, View b, float* c, Index ldc, bool assign,
                       const Epilogue& ep = {}) {
  Scratch& s = scratch();
  const Index panels = (m + 31) / 32;
  for (Index p0 = 0; p0 < k; p0 += depth) {
    const Index kb = std::min(depth, k - p0), kp = (kb + 1) / 2;
    std::uint32_t* packed_a = room(s.a, std::size_t(panels * 32 * kp));
    pack_a(m, p0, kb, a, packed_a);
    const bool first = p0 == 0, last = p0 + kb >= k, zero = assign && first;
    for (Index j0 = 0; j0 < n; j0 += panel_cols) {
      const Index nb = std::min(panel_cols, n - j0);
      std::uint32_t* packed_b = room(s.b, std::size_t(kp * nb));
      const auto [bq, bj] = pack_b(p0, kb, j0, nb, b, packed_b);
      for (Index r = 0; r < panels; ++r) {
        const Index i0 = 32 * r, rows = std::min<Index>(32, m - i0);
        const Epilogue e = ep.at(i0, j0);
        float* c_block = c + i0 + j0 * ldc;
        if (rows > 16)
          row_block<2>(nb, kp, packed_a + r * 32 * kp, packed_b, bq, bj, c_block, ldc, own_gemm::rows_mask(rows - 16),
                       zero, e, first, last);
        else
          row_block<1>(nb, kp, packed_a + r * 32 * kp, packed_b, bq, bj, c_block, ldc, own_gemm::rows_mask(rows), zero,
                       e, first, last);
      }
    }
  }
}
}  // namespace bf16_gemm
#endif
}  // namespace detail
}  // namespace simbelief
