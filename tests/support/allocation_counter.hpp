// SPDX-License-Identifier: MIT
// Counts heap allocations made by the current thread (global operator new is replaced in main.cpp),
// so tests can assert that hot paths allocate nothing after warm-up.
#pragma once
#include <cstddef>

namespace simbelief::test {
std::size_t allocation_count() noexcept;  // defined in tests/main.cpp

/// Allocations made while this object is alive: `AllocationScope s; f(); CHECK(s.count() == 0);`
class AllocationScope {
 public:
  AllocationScope() noexcept : start_(allocation_count()) {}
  std::size_t count() const noexcept { return allocation_count() - start_; }

 private:
  std::size_t start_;
};
}  // namespace simbelief::test
