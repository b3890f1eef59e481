// SPDX-License-Identifier: MIT
/// @file
/// @brief Private: our own AVX-512 float GEMM kernel (own_gemm), where the build has AVX-512F, and
/// what every product path shares with it: the depth of the rounded blocks and the fused stores.
/// The entry points that pick a path are in gemm.hpp.
#pragma once
#include <simbelief/core/types.hpp>
#include <simbelief/detail/portability.hpp>

#include <algorithm>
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
SIMBELIEF_ALWAYS_INLINE inline void prefetch_store_lines(Index p, float* c, Index ldc, const Epilogue& ep) {
  SIMBELIEF_PREFETCH(c + p * ldc, 1);
  if (V > 1) SIMBELIEF_PREFETCH(c + p * ldc + 16, 1);
  if (ep.gate != nullptr) {
    SIMBELIEF_PREFETCH(ep.gate + p * ep.gate_ld, 0);
    if (V > 1) SIMBELIEF_PREFETCH(ep.gate + p * ep.gate_ld + 16, 0);
  }
}

/// Stores a tile's accumulators: c = old + acc (old = 0 with `assign`), or the fused stores of `ep`.
template <int V, int N>
SIMBELIEF_ALWAYS_INLINE inline void store_tile(__m512 (&acc)[V][N], float* c, Index ldc, __mmask16 tail, bool assign,
                                              const Epilogue& ep, bool first, bool last) {
  if (ep.empty()) {
    SIMBELIEF_UNROLL(12)
    for (int j = 0; j < N; ++j)
      SIMBELIEF_UNROLL(2)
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
  SIMBELIEF_UNROLL(12)
  for (int j = 0; j < N; ++j)
    SIMBELIEF_UNROLL(2)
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
  SIMBELIEF_UNROLL(2)
  for (int v = 0; v < V; ++v)
    SIMBELIEF_UNROLL(12)
    for (int j = 0; j < N; ++j) acc[v][j] = _mm512_setzero_ps();
  if (last && k < N) {  // the output lines (written, and read when accumulating) and the gate's
    SIMBELIEF_UNROLL(12)
    for (int j = 0; j < N; ++j) prefetch_store_lines<V>(j, c, ldc, ep);
  }
  const bool spread = last && k >= N;  // one column's lines per step in the first N steps
  constexpr int groups = (N + 2) / 3;
  const float* q[groups];
  SIMBELIEF_UNROLL(4)
  for (int t = 0; t < groups; ++t) q[t] = b + 3 * t * bj;
  const float* row = b;
  const float* ap = a;
  const auto step = SIMBELIEF_ALWAYS_INLINE_LAMBDA {
    __m512 column[V];
    SIMBELIEF_UNROLL(2)
    for (int v = 0; v < V; ++v)
      column[v] = v + 1 == V ? _mm512_maskz_loadu_ps(tail, ap + 16 * v) : _mm512_loadu_ps(ap + 16 * v);
    if constexpr (L != BLayout::unit_cols) {
      // B's rows are strided (a weight gradient: k runs over the batch) and both operands stream
      // from beyond L2: ask for the rows `prefetch_distance` steps ahead (measured 1.3-1.5x on cold
      // operands; it slows the forward shapes, whose B rows are contiguous).
      _mm_prefetch(reinterpret_cast<const char*>(row + prefetch_distance * bk), _MM_HINT_T0);
      _mm_prefetch(reinterpret_cast<const char*>(row + prefetch_distance * bk + (N - 1) * bj), _MM_HINT_T0);
      SIMBELIEF_UNROLL(2)
      for (int v = 0; v < V; ++v)
        _mm_prefetch(reinterpret_cast<const char*>(ap + prefetch_distance * lda + 16 * v), _MM_HINT_T0);
    }
    SIMBELIEF_UNROLL(12)
    for (int j = 0; j < N; ++j) {
      float x;
      if constexpr (L == BLayout::unit_cols) x = q[j / 3][(j % 3) * bj];
      else if constexpr (L == BLayout::unit_rows) x = row[j];
      else x = row[j * bj];
      const __m512 entry = _mm512_set1_ps(x);
      SIMBELIEF_UNROLL(2)
      for (int v = 0; v < V; ++v) acc[v][j] = _mm512_fmadd_ps(column[v], entry, acc[v][j]);
    }
    ap += lda;
    if constexpr (L == BLayout::unit_cols) {
      SIMBELIEF_UNROLL(4)
      for (int t = 0; t < groups; ++t) {
        ++q[t];
        SIMBELIEF_OPAQUE(q[t]);  // opaque, so that GCC keeps these 4 pointers instead of deriving 12
      }
    } else {
      row += bk;
    }
  };
  if constexpr (L == BLayout::unit_cols) {
    // 12 short column streams: every 16 steps, fetch the next column block's line at this depth.
    for (Index p0 = 0; p0 < k; p0 += 16) {
      SIMBELIEF_UNROLL(12)
      for (int j = 0; j < N; ++j) _mm_prefetch(reinterpret_cast<const char*>(b + p0 + (N + j) * bj), _MM_HINT_T0);
      const Index end = std::min<Index>(k, p0 + 16);
      Index p = p0;
      if (p0 == 0 && spread)
        for (; p < N; ++p) {
          prefetch_store_lines<V>(p, c, ldc, ep);
          step();
        }
      SIMBELIEF_UNROLL(1)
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
}  // namespace detail
}  // namespace simbelief
