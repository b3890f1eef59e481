// SPDX-License-Identifier: MIT
/// @file
/// @brief Private: the compiler-specific hints the kernels use (loop unrolling, forced inlining,
/// register opacity, prefetching, spin-wait pauses), each spelled for GCC and clang and empty (or
/// the portable equivalent) elsewhere.
///
/// All of them are hints: they change how fast the code runs, never what it computes. On GCC each
/// expands to exactly the pragma, attribute or builtin the kernels were written with, so the
/// generated code does not depend on whether a kernel spells it directly or through this header.
#pragma once

#if defined(_MSC_VER) && !defined(__clang__)
#include <intrin.h>
#endif

#define SIMBELIEF_DETAIL_STRINGIFY(x) #x

/// Unroll the next loop N times: `#pragma GCC unroll N` on GCC, `#pragma unroll N` on clang (which
/// also parses the GCC spelling but documents this one), nothing elsewhere. Goes where the pragma
/// would: on the line before the loop, also between a loop header and a nested loop.
#if defined(__clang__)
#define SIMBELIEF_UNROLL(N) _Pragma(SIMBELIEF_DETAIL_STRINGIFY(unroll N))
#elif defined(__GNUC__)
#define SIMBELIEF_UNROLL(N) _Pragma(SIMBELIEF_DETAIL_STRINGIFY(GCC unroll N))
#else
#define SIMBELIEF_UNROLL(N)
#endif

/// Inline this function (or lambda) even where the compiler's heuristics would not: the kernels'
/// small store and prefetch helpers, whose call overhead would sit inside the hottest loops.
#if defined(__GNUC__) || defined(__clang__)
#define SIMBELIEF_ALWAYS_INLINE [[gnu::always_inline]]
#elif defined(_MSC_VER)
#define SIMBELIEF_ALWAYS_INLINE [[msvc::forceinline]]
#else
#define SIMBELIEF_ALWAYS_INLINE
#endif

/// The introducer of a lambda that captures by reference, takes no arguments and is always inlined:
/// `const auto step = SIMBELIEF_ALWAYS_INLINE_LAMBDA { ... };`. GCC takes the attribute before the
/// parameter list (C++23's position, which clang 14 accepts only as an extension); clang takes the
/// GNU attribute after it, where it applies to the call operator.
#if defined(__clang__)
#define SIMBELIEF_ALWAYS_INLINE_LAMBDA [&]() __attribute__((always_inline))
#elif defined(__GNUC__)
#define SIMBELIEF_ALWAYS_INLINE_LAMBDA [&] [[gnu::always_inline]] ()
#else
#define SIMBELIEF_ALWAYS_INLINE_LAMBDA [&]()
#endif

/// Makes the compiler forget what it knows about the value of `x` (a pointer or integer held in a
/// register), so that it keeps `x` as it is instead of deriving other values from it: an empty
/// asm statement that claims to read and write the register. No instruction is emitted.
#if defined(__GNUC__) || defined(__clang__)
#define SIMBELIEF_OPAQUE(x) asm("" : "+r"(x))
#else
#define SIMBELIEF_OPAQUE(x) ((void)0)
#endif

/// Prefetch the cache line at `address`, for a write (`rw` 1) or a read (`rw` 0), into all levels.
#if defined(__GNUC__) || defined(__clang__)
#define SIMBELIEF_PREFETCH(address, rw) __builtin_prefetch((address), (rw))
#else
#define SIMBELIEF_PREFETCH(address, rw) ((void)(address))
#endif

namespace simbelief::detail {
/// The body of a spin-wait loop: tells the CPU this is a spin (x86 `pause`, ARM `yield`) so that it
/// saves power and yields pipeline resources to the other hardware thread of the core.
inline void cpu_relax() noexcept {
#if defined(__GNUC__) || defined(__clang__)
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  asm volatile("yield");
#endif
#elif defined(_MSC_VER)
#if defined(_M_X64) || defined(_M_IX86)
  _mm_pause();
#elif defined(_M_ARM64)
  __yield();
#endif
#endif
}
}  // namespace simbelief::detail
