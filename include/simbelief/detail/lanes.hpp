// SPDX-License-Identifier: MIT
/// @file
/// @brief Private: a second lane of execution, so that one large product (or one long job) can use
/// the second core without changing a single bit of the result.
///
/// The rule that keeps results independent of the thread count: *where* work is cut depends only on
/// the shapes, never on whether a lane is available. Kernels cut their work into two halves whose
/// arithmetic does not depend on the cut (disjoint output columns or rows); the halves then run one
/// after the other on one thread, or side by side on two. A lane comes with the caller's Compute
/// (core/compute.hpp); work handed to the lane gets the Compute without it, so nothing nests.
#pragma once
#include <simbelief/core/compute.hpp>
#include <simbelief/detail/portability.hpp>  // cpu_relax

#include <Eigen/Core>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <exception>
#include <thread>
#include <utility>

namespace simbelief::detail {

/// One worker thread that runs one job at a time. A caller claims the idle lane (try_claim), posts
/// a job, and later either takes the job back if the lane has not started it (try_cancel: the
/// caller then runs it itself, so an unscheduled worker on a busy machine never stalls the caller),
/// or waits for it. The lane frees itself when the job ends, so a long job (a critic step) and short
/// product halves share it without extra coordination.
class WorkerLane {
 public:
  WorkerLane() {
    Eigen::initParallel();
    thread_ = std::thread([this] { loop(); });
  }
  ~WorkerLane() {
    while (!try_claim()) std::this_thread::yield();
    stop_ = true;
    post_claimed(nullptr, nullptr);
    thread_.join();
  }
  WorkerLane(const WorkerLane&) = delete;
  WorkerLane& operator=(const WorkerLane&) = delete;

  /// Takes the lane if it is idle; false if a job is running or another caller holds it.
  bool try_claim() noexcept {
    bool expected = false;
    return busy_.compare_exchange_strong(expected, true);
  }

  /// Runs `job` on the lane (which the caller has claimed); returns at once. `job` must stay alive
  /// until try_cancel() returned true or wait() returned.
  template <class Job>
  void post(Job& job) {
    post_claimed(&job, [](void* p) { (*static_cast<Job*>(p))(); });
  }

  /// Takes the posted job back if the lane has not started it; the caller must then run it.
  bool try_cancel() noexcept {
    int expected = posted;
    return state_.compare_exchange_strong(expected, cancelled);
  }

  /// Blocks until the posted job has finished; rethrows what it threw.
  void wait() {
    for (int spin = 0;; ++spin) {
      const std::uint64_t seen = finished_.load();
      if (seen >= ticket_) break;
      if (spin < (1 << 12)) cpu_relax();
      else finished_.wait(seen);
    }
    if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
  }

 private:
  enum : int { idle = 0, posted = 1, running = 2, cancelled = 3 };

  void post_claimed(void* context, void (*invoke)(void*)) {
    context_ = context;
    invoke_ = invoke;
    ticket_ = posted_.load() + 1;
    state_.store(posted);
    posted_.store(ticket_);
    posted_.notify_one();
  }

  void loop() {
    std::uint64_t done = 0;
    for (;;) {
      // Spin briefly (the next product half usually follows within microseconds), then sleep.
      const auto spin_until = std::chrono::steady_clock::now() + std::chrono::microseconds(50);
      for (int i = 0; posted_.load() == done; ++i) {
        if ((i & 63) == 63 && std::chrono::steady_clock::now() > spin_until) posted_.wait(done);
        else cpu_relax();
      }
      done = posted_.load();
      if (stop_) return;
      int expected = posted;
      if (state_.compare_exchange_strong(expected, running)) {  // not taken back by the caller
        try {
          invoke_(context_);
        } catch (...) {
          error_ = std::current_exception();
        }
      }
      finished_.store(done);
      finished_.notify_one();
      state_.store(idle);
      busy_.store(false);
    }
  }

  std::atomic<bool> busy_{false};
  std::atomic<int> state_{idle};
  std::atomic<std::uint64_t> posted_{0}, finished_{0};
  std::uint64_t ticket_ = 0;
  void* context_ = nullptr;
  void (*invoke_)(void*) = nullptr;
  std::exception_ptr error_;
  bool stop_ = false;
  std::thread thread_;
};

/// Work (multiply-adds) below which a product half is not worth a hand-over to the lane.
inline constexpr double lane_min_work = double(1 << 18);

/// Runs a side job on the compute's lane (if it has one and it is idle) beside a main job here, with
/// a gate in each:
/// the lane runs side_first(), then waits until
/// main_first() has returned here, then runs side_second(); this thread runs main_first(), opens the
/// gate, then runs main_second(). side_second may read what main_first wrote (the gate orders it);
/// everything else must read shared inputs and write disjoint state, with its own random stream.
/// Without a lane the order is main_first, side_first, side_second, main_second, so the results
/// cannot depend on it. Use it where the side job's first part is long and needs nothing from here:
/// it starts at once instead of after main_first. The side job's products must run with
/// `compute.without_lane()` (the lane is then its own thread).
template <class SideFirst, class SideSecond, class MainFirst, class MainSecond>
void run_beside_gated(const Compute& compute, SideFirst&& side_first, SideSecond&& side_second,
                      MainFirst&& main_first, MainSecond&& main_second) {
  WorkerLane* lane = ComputeAccess::lane(compute);
  if (lane == nullptr || !lane->try_claim()) {
    main_first();
    side_first();
    side_second();
    main_second();
    return;
  }
  std::atomic<int> gate{0};  // 1: main_first returned; 2: it threw (the lane skips side_second)
  auto side = [&] {
    side_first();
    int seen = gate.load(std::memory_order_acquire);
    for (int spin = 0; seen == 0; seen = gate.load(std::memory_order_acquire)) {
      if (++spin < (1 << 12)) cpu_relax();
      else gate.wait(0, std::memory_order_acquire);
    }
    if (seen == 1) side_second();
  };
  lane->post(side);
  auto open = [&](int state) {
    gate.store(state, std::memory_order_release);
    gate.notify_one();
  };
  try {
    main_first();
  } catch (...) {
    open(2);
    if (!lane->try_cancel()) lane->wait();
    throw;
  }
  open(1);
  try {
    main_second();
  } catch (...) {
    if (!lane->try_cancel()) lane->wait();
    throw;
  }
  if (lane->try_cancel()) side();  // the lane never started it (busy machine): run it here, gate open
  else lane->wait();
}

/// Runs `side` on the compute's lane (if it has one and it is idle) while `main` runs here, else
/// side() then main(): for two jobs that read shared inputs and write disjoint state, each with its
/// own random stream, so that the order cannot change a bit of the result. `side`'s products must
/// run with `compute.without_lane()` (they run whole); `main`'s may take the lane's half again once
/// `side` is done (the lane is then idle).
template <class Side, class Main>
void run_beside(const Compute& compute, Side& side, Main&& main) {
  run_beside_gated(compute, side, [] {}, [] {}, main);  // nothing before the gate: it opens at once
}

/// Runs half(0) and half(1), side by side when the compute has an idle lane and `work` is large
/// enough, else one after the other. The halves must write disjoint data.
template <class Half>
void run_halves(const Compute& compute, double work, Half&& half) {
  if (!compute.has_lane() || work < 2 * lane_min_work) {
    half(0);
    half(1);
    return;
  }
  auto second = [&] { half(1); };
  run_beside(compute, second, [&] { half(0); });
}

/// Where to cut n columns in two so that each side's blocked product is cut exactly as the whole
/// would be (gemm.hpp blocks columns by 256): 0 when n is too small to cut.
inline Eigen::Index column_cut(Eigen::Index n) noexcept {
  if (n < 512) return 0;
  return ((n / 2 + 255) / 256) * 256;
}

/// Where to cut m output rows of a weight gradient (a reduction over the batch) in two: rows are
/// independent sums, so the halves write disjoint rows. 0: do not cut.
inline Eigen::Index row_cut(Eigen::Index m, Eigen::Index batch) noexcept {
  if (m < 64 || batch < 512) return 0;
  return ((m / 2 + 15) / 16) * 16;
}

}  // namespace simbelief::detail
