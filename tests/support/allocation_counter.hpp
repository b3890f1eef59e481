// SPDX-License-Identifier: MIT
// Counts heap allocations (the malloc family is replaced in tests/main.cpp), so tests can assert
// that hot paths allocate nothing after warm-up. By default a scope counts every thread of the
// process, so an allocation made by a worker (detail/lanes.hpp WorkerLane) on the caller's behalf
// is caught too; AllocationCounting::this_thread counts only the calling thread's.
#pragma once
#include <cstddef>

namespace simbelief::test {
std::size_t allocation_count() noexcept;         // every thread, since the process started (tests/main.cpp)
std::size_t thread_allocation_count() noexcept;  // the calling thread only (tests/main.cpp)

enum class AllocationCounting { process, this_thread };

/// Allocations made while this object is alive: `AllocationScope s; f(); CHECK(s.count() == 0);`
class AllocationScope {
 public:
  explicit AllocationScope(AllocationCounting counting = AllocationCounting::process) noexcept
      : counting_(counting), start_(now()) {}
  std::size_t count() const noexcept { return now() - start_; }

 private:
  std::size_t now() const noexcept {
    return counting_ == AllocationCounting::process ? allocation_count() : thread_allocation_count();
  }
  AllocationCounting counting_;
  std::size_t start_;
};
}  // namespace simbelief::test
