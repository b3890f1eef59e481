// SPDX-License-Identifier: MIT
// The single doctest runner: prints library and Eigen versions before running, and replaces the
// malloc family to count allocations, per process and per thread (tests/support/allocation_counter.hpp).
#define DOCTEST_CONFIG_IMPLEMENT
#include <doctest/doctest.h>
#include <simbelief/version.hpp>

#include <Eigen/Core>
#include <atomic>
#include <cstdio>
#include <cstdlib>

#include "support/allocation_counter.hpp"

// Every heap allocation (operator new and Eigen's aligned_malloc alike) ends in glibc's malloc
// family, so the counter interposes those symbols and forwards to glibc's internal entry points.
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
}
namespace {
// Relaxed: a scope reads the count after the work it watches has finished, and whatever handed that
// work back (a join, WorkerLane::wait) orders the worker's increments before the read.
std::atomic<std::size_t> process_allocations{0};
__thread std::size_t thread_allocations = 0;
inline void count_allocation() noexcept {
  process_allocations.fetch_add(1, std::memory_order_relaxed);
  ++thread_allocations;
}
}  // namespace
std::size_t simbelief::test::allocation_count() noexcept { return process_allocations.load(std::memory_order_relaxed); }
std::size_t simbelief::test::thread_allocation_count() noexcept { return thread_allocations; }

extern "C" {
void* malloc(std::size_t n) {
  count_allocation();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t m) {
  count_allocation();
  return __libc_calloc(n, m);
}
void* realloc(void* p, std::size_t n) {
  count_allocation();
  return __libc_realloc(p, n);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t n) {
  count_allocation();
  *out = __libc_memalign(alignment, n);
  return *out ? 0 : 12;  // ENOMEM
}
void* aligned_alloc(std::size_t alignment, std::size_t n) {
  count_allocation();
  return __libc_memalign(alignment, n);
}
}

int main(int argc, char** argv) {
  std::printf("simbelief %s, Eigen %d.%d.%d; every test case seeds its own Rng\n", simbelief::version(),
              EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION);
  doctest::Context context(argc, argv);
  return context.run();
}
