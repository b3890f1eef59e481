// SPDX-License-Identifier: MIT
// support/allocation_counter.hpp: a scope counts the allocations of every thread by default (a
// worker allocating on the caller's behalf is caught), and only the caller's with this_thread.
#include <doctest/doctest.h>
#include <simbelief/detail/lanes.hpp>

#include <atomic>
#include <cstdlib>
#include <thread>

#include "support/allocation_counter.hpp"

namespace sb = simbelief;

namespace allocation_counter_test {
// Called through a volatile pointer, so the compiler cannot drop the malloc / free pair.
void* (*volatile allocate)(std::size_t) = std::malloc;
void allocate_once() { std::free(allocate(64)); }
}  // namespace allocation_counter_test

TEST_CASE("AllocationScope: an allocation on another std::thread is counted, but not by a this_thread scope") {
  // The thread is started (which allocates on this thread) before the scopes open and allocates
  // once when released; this thread only spins on atomics meanwhile.
  std::atomic<int> stage{0};
  std::thread other([&] {
    while (stage.load() == 0) std::this_thread::yield();
    allocation_counter_test::allocate_once();
    stage.store(2);
  });
  std::size_t every_thread = 0, this_thread = 0;
  {
    const sb::test::AllocationScope all;
    const sb::test::AllocationScope mine(sb::test::AllocationCounting::this_thread);
    stage.store(1);
    while (stage.load() != 2) std::this_thread::yield();
    every_thread = all.count();
    this_thread = mine.count();
  }
  other.join();
  CHECK(every_thread == 1);
  CHECK(this_thread == 0);
  // And on this thread both count it.
  const sb::test::AllocationScope all;
  const sb::test::AllocationScope mine(sb::test::AllocationCounting::this_thread);
  allocation_counter_test::allocate_once();
  const std::size_t counted_by_all = all.count(), counted_by_mine = mine.count();  // before CHECK runs
  CHECK(counted_by_all == 1);
  CHECK(counted_by_mine == 1);
}

TEST_CASE("AllocationScope: an allocation in a job on a WorkerLane is counted") {
  sb::detail::WorkerLane lane;  // its thread is started (and allocated) outside the scope
  auto job = [] { allocation_counter_test::allocate_once(); };
  const sb::test::AllocationScope all;
  const sb::test::AllocationScope mine(sb::test::AllocationCounting::this_thread);
  REQUIRE(lane.try_claim());
  lane.post(job);
  lane.wait();
  const std::size_t counted_by_all = all.count(), counted_by_mine = mine.count();  // before CHECK runs
  CHECK(counted_by_all == 1);
  CHECK(counted_by_mine == 0);
}
