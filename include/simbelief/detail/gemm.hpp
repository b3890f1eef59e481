// SPDX-License-Identifier: MIT
/// @file
/// @brief Private: matrix products that never touch the heap, on our own AVX-512 float kernel where
/// the build has AVX-512F (own_gemm below) and on Eigen's GEMM otherwise.
///
/// Eigen's GEMM takes its packing scratch from the heap once a block exceeds
/// EIGEN_STACK_ALLOCATION_LIMIT (128 KiB by default), which a 128-wide layer at batch 1024 (float)
/// or 256 (double) already does. Cutting the product into panels that fit the stack scratch keeps
/// hot paths allocation-free; the panels are as large as Eigen's own blocking would pick at these
/// sizes, so the speed is unchanged (measured in bench_mlp / bench_gru).
#pragma once
#include <simbelief/core/types.hpp>

#include <algorithm>
#include <cmath>
#include <type_traits>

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

/// C[0:16*V, 0:N] += A[0:16*V, 0:k] * B[0:k, 0:N]; the last of the V row vectors is masked by `tail`.
template <int V, int N>
inline void micro_kernel(Index k, const float* a, Index lda, const float* b, Index bk, Index bj, float* c,
                         Index ldc, __mmask16 tail, bool assign, bool prefetch, const Epilogue& ep, bool first,
                         bool last) {
  __m512 acc[V][N];
#pragma GCC unroll 2
  for (int v = 0; v < V; ++v)
#pragma GCC unroll 12
    for (int j = 0; j < N; ++j) acc[v][j] = _mm512_setzero_ps();
  for (Index p = 0; p < k; ++p) {
    __m512 column[V];
#pragma GCC unroll 2
    for (int v = 0; v < V; ++v)
      column[v] = v + 1 == V ? _mm512_maskz_loadu_ps(tail, a + p * lda + 16 * v) : _mm512_loadu_ps(a + p * lda + 16 * v);
    const float* row = b + p * bk;
    if (prefetch) {
      // B's rows are strided (a weight gradient: k runs over the batch) and both operands stream
      // from beyond L2: ask for the rows `prefetch_distance` steps ahead (measured 1.3-1.5x on cold
      // operands; it slows the forward shapes, whose B rows are contiguous, hence the flag).
      _mm_prefetch(reinterpret_cast<const char*>(row + prefetch_distance * bk), _MM_HINT_T0);
      _mm_prefetch(reinterpret_cast<const char*>(row + prefetch_distance * bk + (N - 1) * bj), _MM_HINT_T0);
#pragma GCC unroll 2
      for (int v = 0; v < V; ++v)
        _mm_prefetch(reinterpret_cast<const char*>(a + (p + prefetch_distance) * lda + 16 * v), _MM_HINT_T0);
    }
    else if ((p & 15) == 0) {
      // Contiguous B rows (a forward product: 12 short column streams); fetch the next column
      // block's line at this depth, one line per column every 16 steps.
#pragma GCC unroll 12
      for (int j = 0; j < N; ++j) _mm_prefetch(reinterpret_cast<const char*>(row + (N + j) * bj), _MM_HINT_T0);
    }
    if (p < N && last) {
      // The stores' lines (written, and read when accumulating) and the gate's (read), one column
      // per step, so that the epilogue does not wait on them.
      __builtin_prefetch(c + p * ldc, 1);
      if (V > 1) __builtin_prefetch(c + p * ldc + 16, 1);
      if (ep.gate != nullptr) {
        __builtin_prefetch(ep.gate + p * ep.gate_ld, 0);
        if (V > 1) __builtin_prefetch(ep.gate + p * ep.gate_ld + 16, 0);
      }
    }
#pragma GCC unroll 12
    for (int j = 0; j < N; ++j) {
      const __m512 entry = _mm512_set1_ps(row[j * bj]);
#pragma GCC unroll 2
      for (int v = 0; v < V; ++v) acc[v][j] = _mm512_fmadd_ps(column[v], entry, acc[v][j]);
    }
  }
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

template <int V, int... N>
inline void narrow_block(Index cols, std::integer_sequence<int, N...>, Index k, const float* a, Index lda,
                         const float* b, Index bk, Index bj, float* c, Index ldc, __mmask16 tail, bool assign,
                         bool prefetch, const Epilogue& ep, bool first, bool last) {
  // cols in 1..11: picks micro_kernel<V, cols> (the sequence is 1..11).
  ((cols == N + 1 ? micro_kernel<V, N + 1>(k, a, lda, b, bk, bj, c, ldc, tail, assign, prefetch, ep, first, last)
                  : void()),
   ...);
}

/// One row block (16 * V rows, the last vector masked) against all n columns.
template <int V>
inline void row_block(Index n, Index k, const float* a, Index lda, const float* b, Index bk, Index bj, float* c,
                      Index ldc, __mmask16 tail, bool assign, const Epilogue& ep, bool first, bool last) {
  const bool prefetch = bk != 1;
  Index j = 0;
  for (; j + block_cols <= n; j += block_cols)
    micro_kernel<V, block_cols>(k, a, lda, b + j * bj, bk, bj, c + j * ldc, ldc, tail, assign, prefetch, ep.at(0, j),
                                first, last);
  if (j < n)
    narrow_block<V>(n - j, std::make_integer_sequence<int, block_cols - 1>{}, k, a, lda, b + j * bj, bk, bj,
                    c + j * ldc, ldc, tail, assign, prefetch, ep.at(0, j), first, last);
}

/// C (column-major, leading dimension ldc) += A * B for A, B given as strided views; with `assign`,
/// C = A * B without reading C (the first block's sums are stored as 0 + acc: the bits of += on zeros).
/// `ep` fuses the layer passes around the product into its stores (Epilogue).
inline void accumulate(Index m, Index n, Index k, View a, View b, float* c, Index ldc, bool assign,
                       const Epilogue& ep = {}) {
  alignas(64) float packed[32 * depth];  // 32 KB: a row block of A when its rows are not contiguous
  const bool pack = a.row_stride != 1;
  for (Index p0 = 0; p0 < k; p0 += depth) {
    const Index kb = std::min(depth, k - p0);
    for (Index i0 = 0; i0 < m;) {
      const Index rows = std::min<Index>(32, m - i0);
      const float* block = a.data + i0 * a.row_stride + p0 * a.col_stride;
      Index lda = a.col_stride;
      if (pack) {
        for (Index p = 0; p < kb; ++p)
          for (Index i = 0; i < rows; ++i) packed[p * 32 + i] = block[i * a.row_stride + p * a.col_stride];
        block = packed;
        lda = 32;
      }
      const float* b_block = b.data + p0 * b.row_stride;
      float* c_block = c + i0;
      const bool zero = assign && p0 == 0, first = p0 == 0, last = p0 + kb >= k;
      const Epilogue e = ep.at(i0, 0);
      if (rows > 16)
        row_block<2>(n, kb, block, lda, b_block, b.row_stride, b.col_stride, c_block, ldc, rows_mask(rows - 16), zero,
                     e, first, last);
      else
        row_block<1>(n, kb, block, lda, b_block, b.row_stride, b.col_stride, c_block, ldc, rows_mask(rows), zero, e,
                     first, last);
      i0 += rows;
    }
  }
}
}  // namespace own_gemm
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
