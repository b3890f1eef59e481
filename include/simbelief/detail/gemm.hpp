// SPDX-License-Identifier: MIT
/// @file
/// @brief Private: matrix products that never touch the heap, on our own AVX-512 float kernel where
/// the build has AVX-512F (own_gemm below) and on Eigen's GEMM otherwise; on bfloat16 operands
/// (bf16_gemm) where the thread's ProductPrecision asks for it and the build has AVX512-BF16.
///
/// Eigen's GEMM takes its packing scratch from the heap once a block exceeds
/// EIGEN_STACK_ALLOCATION_LIMIT (128 KiB by default), which a 128-wide layer at batch 1024 (float)
/// or 256 (double) already does. Cutting the product into panels that fit the stack scratch keeps
/// hot paths allocation-free; the panels are as large as Eigen's own blocking would pick at these
/// sizes, so the speed is unchanged (measured in bench_mlp / bench_gru).
#pragma once
#include <simbelief/core/types.hpp>
#include <simbelief/detail/product_precision.hpp>

#include <algorithm>
#include <cmath>
#include <type_traits>
#include <utility>
#include <vector>

// Our own float kernel (below) needs AVX-512F; define SIMBELIEF_EIGEN_GEMM to use Eigen's products
// everywhere instead (e.g. to compare the two).
#if defined(__AVX512F__) && !defined(SIMBELIEF_EIGEN_GEMM)
#define SIMBELIEF_DETAIL_OWN_GEMM 1
#include <immintrin.h>
#endif

namespace simbelief {
namespace detail {
/// Whether the one-column products below round a * b + c once (std::fma, where the target has an
/// FMA instruction) or twice (no FMA instruction: the compiler cannot contract either).
#if defined(__FMA__) || defined(__FP_FAST_FMAF) || defined(__FP_FAST_FMA)
inline constexpr bool gemv_fused = true;
#else
inline constexpr bool gemv_fused = false;
#endif
template <class S>
inline S fused_multiply_add(S a, S b, S c) {
  if constexpr (gemv_fused) return std::fma(a, b, c);
  else return a * b + c;
}

/// Depth (along k) of the blocks whose sums are rounded into the destination: shared by the
/// one-column path and our own kernel, which must round alike (and by the exported policy's loop).
inline constexpr Index product_depth = 256;

/// What our own kernel's stores do besides c += acc (dense.hpp fuses its layer passes here,
/// so that an output is written once instead of filled, accumulated and rewritten):
/// - `bias` (first k-block only): start from bias[i] instead of C's contents, i.e. c = bias + acc;
///   the bits of filling C with the broadcast bias and accumulating onto it.
/// - `relu` (last k-block): c = max(0, c), operands in the order of Eigen's pmax, so the bits of
///   `y.max(0)` including -0 and NaN.
/// - `gate` (last k-block; relu and elu only): c *= act'(x) written through the activation's output
///   y = gate[i + j * gate_ld], as multiply_activation_derivative does: relu y > 0 ? c : 0, elu
///   y > 0 ? c : c * (y + 1).
struct ProductEpilogue {
  const float* bias = nullptr;
  bool relu = false;
  const float* gate = nullptr;
  Index gate_ld = 0;
  bool gate_elu = false;
  bool empty() const noexcept { return bias == nullptr && !relu && gate == nullptr; }
  /// The same epilogue for the block whose first row is i0 and first column j0.
  ProductEpilogue at(Index i0, Index j0) const noexcept {
    ProductEpilogue e = *this;
    if (bias != nullptr) e.bias = bias + i0;
    if (gate != nullptr) e.gate = gate + i0 + j0 * gate_ld;
    return e;
  }
};

#if defined(SIMBELIEF_DETAIL_OWN_GEMM)
/// Float products on AVX-512: C(m x n, column-major) += A(m x k) * B(k x n).
///
/// Why not Eigen's: at the layer shapes of an RL update (m, k of 4 to 128, n = 4,096 columns, or
/// k = 4,096 for a weight gradient) Eigen's GEMM reaches 0.55-0.65 of one core's FMA peak and packs
/// both operands on every call; this kernel reaches about 0.9 (bench_mlp). It never packs B: each
/// step of the micro-kernel loads 32 rows of one column of A into two registers and broadcasts 12
/// entries of one row of B straight from memory (any strides), into 24 accumulators. A is packed only
/// where its rows are not contiguous (a transposed weight), 32 rows x 256 deep at a time on the stack.
///
/// Rounding is fixed per element, independent of the blocking, the cut into lanes and the shape of
/// the rest of the product: for each block of 256 along k, acc = fma(a_ip, b_pj, acc) from 0 in
/// order of p, then c_ij += acc -- exactly the one-column order of gemm_accumulate, so a batch
/// column gives the bits of the same column computed alone, at any width.
namespace own_gemm {
using Epilogue = ProductEpilogue;
inline constexpr Index depth = product_depth;  // the one-column path's depth: same rounding
inline constexpr Index block_cols = 12;
inline constexpr Index chunk_cols = 96;  // columns of B per chunk (accumulate)
inline constexpr Index prefetch_distance = 24;  // steps along k (measured best of 8, 16, 24, 32)

/// Strided read-only view: element (i, j) at data[i * row_stride + j * col_stride].
struct View {
  const float* data;
  Index row_stride, col_stride;
};

template <class E>
constexpr bool direct_access =
    (Eigen::internal::traits<std::remove_cvref_t<E>>::Flags & Eigen::DirectAccessBit) != 0;

template <class E>
View view_of(const E& e) {
  if constexpr (std::remove_cvref_t<E>::IsRowMajor) return {e.data(), e.outerStride(), e.innerStride()};
  else return {e.data(), e.innerStride(), e.outerStride()};
}

inline __mmask16 rows_mask(Index rows) {  // rows in 1..16
  return rows >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << unsigned(rows)) - 1u);
}

/// The fused store of one accumulator vector (see Epilogue): `first`/`last` say whether this is the
/// first/last block along k; `row` is the vector's first row within the block.
inline __m512 finish(__m512 old, __m512 acc, const Epilogue& ep, bool first, bool last, Index row, Index col,
                     __mmask16 mask) {
  if (first && ep.bias != nullptr) old = _mm512_maskz_loadu_ps(mask, ep.bias + row);
  __m512 v = _mm512_add_ps(old, acc);
  if (last) {
    if (ep.relu) v = _mm512_max_ps(_mm512_setzero_ps(), v);
    if (ep.gate != nullptr) {
      const __m512 y = _mm512_maskz_loadu_ps(mask, ep.gate + row + col * ep.gate_ld);
      const __mmask16 positive = _mm512_cmp_ps_mask(y, _mm512_setzero_ps(), _CMP_GT_OQ);
      const __m512 below = ep.gate_elu ? _mm512_mul_ps(v, _mm512_add_ps(y, _mm512_set1_ps(1.0f))) : _mm512_setzero_ps();
      v = _mm512_mask_blend_ps(positive, below, v);
    }
  }
  return v;
}

/// In the last block along k, ahead of a tile's stores: fetch column p's output lines (written, and
/// read when accumulating) and the gate's (read), so that the stores do not wait on them.
template <int V>
[[gnu::always_inline]] inline void prefetch_store_lines(Index p, float* c, Index ldc, const Epilogue& ep) {
  __builtin_prefetch(c + p * ldc, 1);
  if (V > 1) __builtin_prefetch(c + p * ldc + 16, 1);
  if (ep.gate != nullptr) {
    __builtin_prefetch(ep.gate + p * ep.gate_ld, 0);
    if (V > 1) __builtin_prefetch(ep.gate + p * ep.gate_ld + 16, 0);
  }
}

/// Stores a tile's accumulators: c = old + acc (old = 0 with `assign`), or the fused stores of `ep`.
template <int V, int N>
[[gnu::always_inline]] inline void store_tile(__m512 (&acc)[V][N], float* c, Index ldc, __mmask16 tail, bool assign,
                                              const Epilogue& ep, bool first, bool last) {
  if (ep.empty()) {
#pragma GCC unroll 12
    for (int j = 0; j < N; ++j)
#pragma GCC unroll 2
      for (int v = 0; v < V; ++v) {
        float* out = c + j * ldc + 16 * v;
        if (v + 1 == V) {
          const __m512 old = assign ? _mm512_setzero_ps() : _mm512_maskz_loadu_ps(tail, out);
          _mm512_mask_storeu_ps(out, tail, _mm512_add_ps(old, acc[v][j]));
        } else {
          _mm512_storeu_ps(out, _mm512_add_ps(assign ? _mm512_setzero_ps() : _mm512_loadu_ps(out), acc[v][j]));
        }
      }
    return;
  }
  const bool skip_load = assign || (first && ep.bias != nullptr);
#pragma GCC unroll 12
  for (int j = 0; j < N; ++j)
#pragma GCC unroll 2
    for (int v = 0; v < V; ++v) {
      float* out = c + j * ldc + 16 * v;
      const __mmask16 mask = v + 1 == V ? tail : __mmask16(0xFFFF);
      const __m512 old = skip_load ? _mm512_setzero_ps() : _mm512_maskz_loadu_ps(mask, out);
      _mm512_mask_storeu_ps(out, mask, finish(old, acc[v][j], ep, first, last, 16 * v, j, mask));
    }
}

/// How the micro-kernel reaches B's entries b_pj = b[p * bk + j * bj].
enum class BLayout {
  unit_cols,  ///< bk == 1: B's columns are contiguous (a forward product or an input gradient)
  unit_rows,  ///< bj == 1: B's rows are contiguous (a weight gradient, B = X^T, k along the batch)
  general,    ///< any strides
};

/// C[0:16*V, 0:N] += A[0:16*V, 0:k] * B[0:k, 0:N]; the last of the V row vectors is masked by `tail`.
///
/// Each step of k costs 2 loads of A, N broadcasts of B and 2N FMAs, and nothing else may compete
/// for the load ports: with N = 12 column offsets j * bj, GCC kept 12 addresses and spilled them,
/// so every broadcast came with a reload from the stack (Intel Ice Lake, 2 load ports: 0.55 of
/// peak hot in cache). Here the columns are reached in groups of three from 4 pointers and one
/// stride register (q[t][0], q[t][bj], q[t][2 bj]), and the rare work (prefetching the output lines,
/// and B's next lines for contiguous columns, every 16 steps) sits outside the step. The arithmetic
/// is that of one step after the other, so the bits do not depend on any of it.
template <int V, int N, BLayout L>
inline void micro_kernel(Index k, const float* a, Index lda, const float* b, Index bk, Index bj, float* c,
                         Index ldc, __mmask16 tail, bool assign, const Epilogue& ep, bool first, bool last) {
  __m512 acc[V][N];
#pragma GCC unroll 2
  for (int v = 0; v < V; ++v)
#pragma GCC unroll 12
    for (int j = 0; j < N; ++j) acc[v][j] = _mm512_setzero_ps();
  if (last && k < N) {  // the output lines (written, and read when accumulating) and the gate's
#pragma GCC unroll 12
    for (int j = 0; j < N; ++j) prefetch_store_lines<V>(j, c, ldc, ep);
  }
  const bool spread = last && k >= N;  // one column's lines per step in the first N steps
  constexpr int groups = (N + 2) / 3;
  const float* q[groups];
#pragma GCC unroll 4
  for (int t = 0; t < groups; ++t) q[t] = b + 3 * t * bj;
  const float* row = b;
  const float* ap = a;
  const auto step = [&] [[gnu::always_inline]] () {
    __m512 column[V];
#pragma GCC unroll 2
    for (int v = 0; v < V; ++v)
      column[v] = v + 1 == V ? _mm512_maskz_loadu_ps(tail, ap + 16 * v) : _mm512_loadu_ps(ap + 16 * v);
    if constexpr (L != BLayout::unit_cols) {
      // B's rows are strided (a weight gradient: k runs over the batch) and both operands stream
      // from beyond L2: ask for the rows `prefetch_distance` steps ahead (measured 1.3-1.5x on cold
      // operands; it slows the forward shapes, whose B rows are contiguous).
      _mm_prefetch(reinterpret_cast<const char*>(row + prefetch_distance * bk), _MM_HINT_T0);
      _mm_prefetch(reinterpret_cast<const char*>(row + prefetch_distance * bk + (N - 1) * bj), _MM_HINT_T0);
#pragma GCC unroll 2
      for (int v = 0; v < V; ++v)
        _mm_prefetch(reinterpret_cast<const char*>(ap + prefetch_distance * lda + 16 * v), _MM_HINT_T0);
    }
#pragma GCC unroll 12
    for (int j = 0; j < N; ++j) {
      float x;
      if constexpr (L == BLayout::unit_cols) x = q[j / 3][(j % 3) * bj];
      else if constexpr (L == BLayout::unit_rows) x = row[j];
      else x = row[j * bj];
      const __m512 entry = _mm512_set1_ps(x);
#pragma GCC unroll 2
      for (int v = 0; v < V; ++v) acc[v][j] = _mm512_fmadd_ps(column[v], entry, acc[v][j]);
    }
    ap += lda;
    if constexpr (L == BLayout::unit_cols) {
#pragma GCC unroll 4
      for (int t = 0; t < groups; ++t) {
        ++q[t];
        asm("" : "+r"(q[t]));  // opaque, so that GCC keeps these 4 pointers instead of deriving 12
      }
    } else {
      row += bk;
    }
  };
  if constexpr (L == BLayout::unit_cols) {
    // 12 short column streams: every 16 steps, fetch the next column block's line at this depth.
    for (Index p0 = 0; p0 < k; p0 += 16) {
#pragma GCC unroll 12
      for (int j = 0; j < N; ++j) _mm_prefetch(reinterpret_cast<const char*>(b + p0 + (N + j) * bj), _MM_HINT_T0);
      const Index end = std::min<Index>(k, p0 + 16);
      Index p = p0;
      if (p0 == 0 && spread)
        for (; p < N; ++p) {
          prefetch_store_lines<V>(p, c, ldc, ep);
          step();
        }
#pragma GCC unroll 1
      for (; p < end; ++p) step();
    }
  } else {
    Index p = 0;
    if (spread)
      for (; p < N; ++p) {
        prefetch_store_lines<V>(p, c, ldc, ep);
        step();
      }
    for (; p < k; ++p) step();
  }
  store_tile<V, N>(acc, c, ldc, tail, assign, ep, first, last);
}

template <int V, BLayout L, int... N>
inline void narrow_block(Index cols, std::integer_sequence<int, N...>, Index k, const float* a, Index lda,
                         const float* b, Index bk, Index bj, float* c, Index ldc, __mmask16 tail, bool assign,
                         const Epilogue& ep, bool first, bool last) {
  // cols in 1..11: picks micro_kernel<V, cols, L> (the sequence is 1..11).
  ((cols == N + 1 ? micro_kernel<V, N + 1, L>(k, a, lda, b, bk, bj, c, ldc, tail, assign, ep, first, last) : void()),
   ...);
}

template <int V, BLayout L>
inline void row_block_with(Index n, Index k, const float* a, Index lda, const float* b, Index bk, Index bj, float* c,
                           Index ldc, __mmask16 tail, bool assign, const Epilogue& ep, bool first, bool last) {
  Index j = 0;
  for (; j + block_cols <= n; j += block_cols)
    micro_kernel<V, block_cols, L>(k, a, lda, b + j * bj, bk, bj, c + j * ldc, ldc, tail, assign, ep.at(0, j), first,
                                   last);
  if (j < n)
    narrow_block<V, L>(n - j, std::make_integer_sequence<int, block_cols - 1>{}, k, a, lda, b + j * bj, bk, bj,
                       c + j * ldc, ldc, tail, assign, ep.at(0, j), first, last);
}

/// One row block (16 * V rows, the last vector masked) against all n columns.
template <int V>
inline void row_block(Index n, Index k, const float* a, Index lda, const float* b, Index bk, Index bj, float* c,
                      Index ldc, __mmask16 tail, bool assign, const Epilogue& ep, bool first, bool last) {
  if (bk == 1) row_block_with<V, BLayout::unit_cols>(n, k, a, lda, b, bk, bj, c, ldc, tail, assign, ep, first, last);
  else if (bj == 1) row_block_with<V, BLayout::unit_rows>(n, k, a, lda, b, bk, bj, c, ldc, tail, assign, ep, first, last);
  else row_block_with<V, BLayout::general>(n, k, a, lda, b, bk, bj, c, ldc, tail, assign, ep, first, last);
}

/// C (column-major, leading dimension ldc) += A * B for A, B given as strided views; with `assign`,
/// C = A * B without reading C (the first block's sums are stored as 0 + acc: the bits of += on zeros).
/// `ep` fuses the layer passes around the product into its stores (Epilogue).
///
/// Within each block along k, where B's columns are contiguous (a forward or input gradient) and A
/// has several row blocks, the columns go in chunks of `chunk_cols`, each chunk through every row
/// block: a chunk of B is then read from beyond L2 once and not once per row block (Ice Lake,
/// 128 x 4096 x 128 forward: 1.40 -> 1.32 ms; 48 to 384 columns alike). A's row blocks are packed
/// for the whole k-block where its rows are strided. The order of the tiles does not change any sum.
inline void accumulate(Index m, Index n, Index k, View a, View b, float* c, Index ldc, bool assign,
                       const Epilogue& ep = {}) {
  const bool pack = a.row_stride != 1;
  const Index row_blocks = (m + 31) / 32;
  thread_local std::vector<float> packed;  // A's row blocks of one k-block when its rows are strided
  if (pack && Index(packed.size()) < row_blocks * 32 * depth) packed.resize(std::size_t(row_blocks * 32 * depth));
  const Index chunk = b.row_stride == 1 && row_blocks > 1 ? chunk_cols : n;
  for (Index p0 = 0; p0 < k; p0 += depth) {
    const Index kb = std::min(depth, k - p0);
    if (pack)
      for (Index r = 0; r < row_blocks; ++r) {
        const Index i0 = 32 * r, rows = std::min<Index>(32, m - i0);
        const float* block = a.data + i0 * a.row_stride + p0 * a.col_stride;
        float* panel = packed.data() + r * 32 * depth;
        for (Index p = 0; p < kb; ++p)
          for (Index i = 0; i < rows; ++i) panel[p * 32 + i] = block[i * a.row_stride + p * a.col_stride];
      }
    const bool zero = assign && p0 == 0, first = p0 == 0, last = p0 + kb >= k;
    for (Index j0 = 0; j0 < n; j0 += chunk) {
      const Index cols = std::min(chunk, n - j0);
      const float* b_block = b.data + p0 * b.row_stride + j0 * b.col_stride;
      for (Index r = 0; r < row_blocks; ++r) {
        const Index i0 = 32 * r, rows = std::min<Index>(32, m - i0);
        const float* block = pack ? packed.data() + r * 32 * depth : a.data + i0 * a.row_stride + p0 * a.col_stride;
        const Index lda = pack ? 32 : a.col_stride;
        float* c_block = c + i0 + j0 * ldc;
        const Epilogue e = ep.at(i0, j0);
        if (rows > 16)
          row_block<2>(cols, kb, block, lda, b_block, b.row_stride, b.col_stride, c_block, ldc, rows_mask(rows - 16),
                       zero, e, first, last);
        else
          row_block<1>(cols, kb, block, lda, b_block, b.row_stride, b.col_stride, c_block, ldc, rows_mask(rows), zero,
                       e, first, last);
      }
    }
  }
}
}  // namespace own_gemm
#endif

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
#pragma GCC unroll 2
  for (int v = 0; v < V; ++v)
#pragma GCC unroll 12
    for (int j = 0; j < N; ++j) acc[v][j] = _mm512_setzero_ps();
  for (Index q = 0; q < kp; ++q) {
    __m512bh column[V];
#pragma GCC unroll 2
    for (int v = 0; v < V; ++v) column[v] = (__m512bh)_mm512_loadu_si512(a + q * 32 + 16 * v);
    const std::uint32_t* pairs = b + q * bq;
    if (bq == 1 && (q & 15) == 0) {
#pragma GCC unroll 12
      for (int j = 0; j < N; ++j) _mm_prefetch(reinterpret_cast<const char*>(pairs + (N + j) * bj), _MM_HINT_T0);
    }
    if (q < N && last) own_gemm::prefetch_store_lines<V>(q, c, ldc, ep);
#pragma GCC unroll 12
    for (int j = 0; j < N; ++j) {
      const __m512bh entry = (__m512bh)_mm512_set1_epi32(int(pairs[j * bj]));
#pragma GCC unroll 2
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

/// Runs dst (+)= lhs * rhs on our own kernel (gemm.hpp, own_gemm) where it applies: float, AVX-512F,
/// operands with direct access, a column-major destination with contiguous columns, at least 4 rows
/// (fewer leave most of each 16-lane vector idle; Eigen is faster there) and k >= 1, with `epilogue`
/// fused into its stores. False otherwise.
template <class Dst, class Lhs, class Rhs>
bool own_gemm_product([[maybe_unused]] Eigen::MatrixBase<Dst>& dst, [[maybe_unused]] const Eigen::MatrixBase<Lhs>& lhs,
                      [[maybe_unused]] const Eigen::MatrixBase<Rhs>& rhs, [[maybe_unused]] bool assign,
                      [[maybe_unused]] const ProductEpilogue& epilogue = {}) {
#if defined(SIMBELIEF_DETAIL_OWN_GEMM)
  if constexpr (std::is_same_v<typename Dst::Scalar, float> && own_gemm::direct_access<Dst> &&
                own_gemm::direct_access<Lhs> && own_gemm::direct_access<Rhs> &&
                !std::remove_cvref_t<Dst>::IsRowMajor) {
    const Index m = lhs.rows(), k = lhs.cols(), n = rhs.cols();
    if (m >= 4 && n >= 1 && k >= 1 && dst.derived().innerStride() == 1) {
#if defined(SIMBELIEF_DETAIL_BF16_GEMM)
      if (thread_product_precision() == ProductPrecision::bfloat16) {
        bf16_gemm::accumulate(m, n, k, own_gemm::view_of(lhs.derived()), own_gemm::view_of(rhs.derived()),
                              dst.derived().data(), dst.derived().outerStride(), assign, epilogue);
        return true;
      }
#endif
      own_gemm::accumulate(m, n, k, own_gemm::view_of(lhs.derived()), own_gemm::view_of(rhs.derived()),
                           dst.derived().data(), dst.derived().outerStride(), assign, epilogue);
      return true;
    }
  }
#endif
  return false;
}

/// dst += lhs * rhs without touching the heap. Where our own float kernel applies (own_gemm_product)
/// it runs; otherwise Eigen's GEMM. Eigen's GEMM packs both operands into scratch panels
/// and takes them from the heap as soon as one exceeds EIGEN_STACK_ALLOCATION_LIMIT (128 KiB by
/// default: a 384 x 128 float weight already does), so the product is cut into blocks whose packed
/// panels stay under that limit. Each block is an ordinary Eigen product; the blocks only regroup
/// the sums. A single column takes an explicit loop of known rounding instead (see below).
/// Deterministic: equal shapes take equal paths, so equal inputs give bitwise-equal results.
template <class Dst, class Lhs, class Rhs>
void gemm_accumulate(Eigen::MatrixBase<Dst>& dst, const Eigen::MatrixBase<Lhs>& lhs,
                     const Eigen::MatrixBase<Rhs>& rhs) {
  using S = typename Dst::Scalar;
  const Index m = lhs.rows(), k = lhs.cols(), n = rhs.cols();
  if (m == 0 || n == 0 || k == 0) return;
  if (n == 1) {
    // One column (acting, batch 1): a fully specified order instead of Eigen's GEMV, whose scalar
    // row tails round as the compiler's FMA heuristics decide. Per block of 256 columns (the GEMM's
    // depth below), acc_i = fma(lhs_ij, rhs_j, acc_i) from 0 over j in order, then dst_i += acc_i:
    // the per-element order of our own kernel, so a single column gives the bits of a batch column at
    // any width where that kernel runs (and at widths a multiple of 128 with Eigen's). The exported
    // policy (export/policy_export.hpp) mirrors it.
    constexpr Index depth = product_depth;
    Eigen::Matrix<S, Eigen::Dynamic, 1, 0, 4096, 1> acc;  // on the stack for up to 4096 rows
    for (Index i0 = 0; i0 < m; i0 += 4096) {
      const Index rows = std::min<Index>(4096, m - i0);
      for (Index p = 0; p < k; p += depth) {
        acc.setZero(rows);
        for (Index j = p; j < std::min(k, p + depth); ++j) {
          const S x = rhs.coeff(j, 0);
          for (Index i = 0; i < rows; ++i) acc[i] = fused_multiply_add(lhs.coeff(i0 + i, j), x, acc[i]);
        }
        for (Index i = 0; i < rows; ++i) dst.coeffRef(i0 + i, 0) += acc[i];
      }
    }
    return;
  }
  if (own_gemm_product(dst, lhs, rhs, false)) return;
  constexpr Index cap = Index(EIGEN_STACK_ALLOCATION_LIMIT / sizeof(S));  // elements per packed panel
  if constexpr (cap < 256) {
    dst.noalias() += lhs * rhs;  // stack scratch disabled by the user: nothing to gain by blocking
  } else {
    const Index kc = std::min<Index>(k, cap / 128);  // 256 floats or 128 doubles deep
    const Index mc = std::min<Index>(m, cap / kc), nc = std::min<Index>(n, cap / kc);
    for (Index j = 0; j < n; j += nc) {
      const Index nb = std::min(nc, n - j);
      for (Index p = 0; p < k; p += kc) {
        const Index kb = std::min(kc, k - p);
        for (Index i = 0; i < m; i += mc) {
          const Index mb = std::min(mc, m - i);
          dst.block(i, j, mb, nb).noalias() += lhs.block(i, p, mb, kb) * rhs.block(p, j, kb, nb);
        }
      }
    }
  }
}

/// dst = lhs * rhs without touching the heap (dst already has the right shape); see gemm_accumulate.
template <class Dst, class Lhs, class Rhs>
void gemm_assign(Eigen::MatrixBase<Dst>& dst, const Eigen::MatrixBase<Lhs>& lhs, const Eigen::MatrixBase<Rhs>& rhs) {
  if (rhs.cols() > 1 && own_gemm_product(dst, lhs, rhs, true)) return;  // writes every element, no zero-fill
  dst.setZero();
  gemm_accumulate(dst, lhs, rhs);
}
}  // namespace detail
}  // namespace simbelief
