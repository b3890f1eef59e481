// SPDX-License-Identifier: MIT
/// @file
/// @brief ExecutionContext: how many threads the library's work may use and at which precision its
/// float products run, as one explicit object that the trainer owns and a user may create for any
/// component (e.g. SAC::update outside a trainer); it hands out the Compute that every call takes.
#pragma once
#include <simbelief/core/compute.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/detail/lanes.hpp>
#include <simbelief/detail/product_precision.hpp>  // bf16_products_available

#include <memory>
#include <utility>

namespace simbelief {

/// The numbers of an ExecutionContext.
struct ExecutionConfig {
  /// Threads the work may use, in [1, max_threads]. Results are bit-identical for every value: work
  /// is cut where the shapes say, never where the threads are (detail/lanes.hpp).
  Index threads = 1;
  /// Precision of the float products run inside the context (float32: the reference's arithmetic;
  /// bfloat16: operands rounded to bfloat16, sums in float; needs AVX512-BF16).
  ProductPrecision products = ProductPrecision::float32;
};

/// How work is spread over threads, and the products' precision, for the calls given its Compute.
///
/// `compute()` is the Compute to hand to a component's calls (e.g. `sac.update(batch, rng,
/// context.compute())`). With `threads` = 1 it runs everything on the calling thread. With 2 or
/// more it carries one product lane: each large product is cut in two halves (disjoint output
/// columns or rows) that run side by side, and a component may run an independent step beside its
/// own (the trainer's critic step beside the latent step). `run_beside(side, main)` runs a long
/// side job (the trainer's VAE updates) on a worker of its own while `main` runs here. The cuts are
/// two-way, so threads beyond 2 give the same bits and, today, no further speed-up
/// (docs/execution.md says how the design would spread over N cores). A call given `Compute{}`
/// (every call's default) uses neither the lane nor the precision.
///
/// Not copyable (it owns threads); one context serves one caller at a time, and the Computes it
/// hands out are valid while it lives.
class ExecutionContext {
 public:
  static constexpr Index max_threads = 256;

  explicit ExecutionContext(ExecutionConfig config = {}) : config_(validated(config)) {}
  ExecutionContext(const ExecutionContext&) = delete;
  ExecutionContext& operator=(const ExecutionContext&) = delete;

  /// Throws ConfigError naming `where` (the Config that carries these fields) unless `threads` is in
  /// [1, max_threads] and `products` is available in this build.
  static void check(Index threads, ProductPrecision products, const char* where) {
    detail::require(threads >= 1 && threads <= max_threads, where, "threads", "must be in [1, 256]", threads);
    detail::require(products == ProductPrecision::float32 || detail::bf16_products_available, where, "products",
                    "bfloat16 needs a build whose target has AVX512-BF16 (e.g. -march=native on AMD Zen 4/5 or Intel "
                    "Sapphire Rapids), and this build has not", "bfloat16");
  }

  Index threads() const noexcept { return config_.threads; }
  ProductPrecision products() const noexcept { return config_.products; }
  const ExecutionConfig& config() const noexcept { return config_; }

  /// The Compute of this context for calls made on the calling thread: its product lane (threads >
  /// 1; started on the first call) and its product precision.
  Compute compute() {
    if (config_.threads > 1 && !product_lane_) product_lane_ = std::make_unique<detail::WorkerLane>();
    return detail::ComputeAccess::make(config_.threads > 1 ? product_lane_.get() : nullptr, config_.products);
  }

  /// Runs side() on the context's side worker while main() runs here (threads > 1), else main() then
  /// side(). The side job must give its calls a Compute without this context's lane (e.g.
  /// `Compute{}`, as the trainer's VAE updates do), write state disjoint from main's and use its own
  /// random stream, so that the order cannot change a bit. Rethrows what either threw.
  template <class Side, class Main>
  void run_beside(Side&& side, Main&& main) {
    if (config_.threads <= 1) {
      main();
      side();
      return;
    }
    if (!side_worker_) side_worker_ = std::make_unique<detail::WorkerLane>();
    auto job = [&] { side(); };
    while (!side_worker_->try_claim()) {}  // idle between calls: only this context posts to it
    side_worker_->post(job);
    try {
      main();
    } catch (...) {
      if (!side_worker_->try_cancel()) side_worker_->wait();
      throw;
    }
    if (side_worker_->try_cancel()) job();  // never started (busy machine): run it here
    else side_worker_->wait();
  }

 private:
  static ExecutionConfig validated(ExecutionConfig c) {
    check(c.threads, c.products, "ExecutionConfig");
    return c;
  }

  ExecutionConfig config_;
  std::unique_ptr<detail::WorkerLane> product_lane_;  // threads > 1: the second core's share of products
  std::unique_ptr<detail::WorkerLane> side_worker_;   // threads > 1: long side jobs (VAE updates)
};

}  // namespace simbelief
