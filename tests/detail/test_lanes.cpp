// SPDX-License-Identifier: MIT
// detail/lanes.hpp: the worker lane's job protocol and run_beside_gated's ordering.
#include <doctest/doctest.h>
#include <simbelief/detail/lanes.hpp>

#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>

namespace sb = simbelief;

TEST_CASE("WorkerLane: runs, takes back unstarted jobs, and reports what a job throws") {
  sb::detail::WorkerLane lane;
  int value = 0;
  auto job = [&] { value += 1; };
  for (int i = 0; i < 100; ++i) {
    while (!lane.try_claim()) std::this_thread::yield();  // it frees itself just after wait() returns
    lane.post(job);
    if (lane.try_cancel()) job();
    else lane.wait();
    while (!lane.try_claim()) std::this_thread::yield();  // the lane frees itself after a cancelled job too
    lane.post(job);
    lane.wait();
  }
  CHECK(value == 200);
  auto bad = [] { throw std::runtime_error("job failed"); };
  while (!lane.try_claim()) std::this_thread::yield();
  lane.post(bad);
  CHECK_THROWS_WITH(lane.wait(), "job failed");
}

TEST_CASE("run_beside_gated: the gate orders side_second after main_first; a throw skips side_second") {
  for (const bool with_lane : {true, false}) {
    CAPTURE(with_lane);
    sb::detail::WorkerLane lane;
    const sb::Compute compute = sb::detail::ComputeAccess::make(with_lane ? &lane : nullptr, sb::ProductPrecision::float32);
    for (int round = 0; round < 50; ++round) {
      std::atomic<int> clock{0};
      int main_first_at = -1, side_second_at = -1, side_first_runs = 0, main_second_runs = 0;
      sb::detail::run_beside_gated(compute, [&] { ++side_first_runs; },
                                   [&] { side_second_at = clock.fetch_add(1); },
                                   [&] {
                                     if (round % 2 == 0) std::this_thread::sleep_for(std::chrono::microseconds(200));
                                     main_first_at = clock.fetch_add(1);
                                   },
                                   [&] { ++main_second_runs; });
      CHECK(side_first_runs == 1);
      CHECK(main_second_runs == 1);
      CHECK(main_first_at >= 0);
      CHECK(side_second_at > main_first_at);
    }
    int side_second_runs = 0, main_second_runs = 0;
    CHECK_THROWS_WITH(sb::detail::run_beside_gated(compute, [] {}, [&] { ++side_second_runs; },
                                                   [] { throw std::runtime_error("main_first failed"); },
                                                   [&] { ++main_second_runs; }),
                      "main_first failed");
    CHECK(side_second_runs == 0);
    CHECK(main_second_runs == 0);
  }
}
