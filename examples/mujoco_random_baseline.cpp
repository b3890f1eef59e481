// SPDX-License-Identifier: MIT
// The baselines of the MuJoCo examples' results: mean meta-episode return (N = 2 episodes of H = 200)
// of the uniform random policy and of the zero action on the eval tasks of the task set that
// `cheetah_vel_sparse` / `walker_rand_params` build from the same --seed (default task configs).
//   mujoco_random_baseline --seed 1 [--velocity-range LO HI]... [--repeats R]
// Built only with -DSIMBELIEF_WITH_MUJOCO=ON.
#include "common/cli.hpp"

#include <simbelief/adapters/mujoco/mujoco.hpp>
#include <simbelief/env/bamdp_wrapper.hpp>

#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace sb = simbelief;

namespace {
// Mean meta-episode return over `ids` of `tasks`, `repeats` meta-episodes per task.
template <class Tasks>
std::pair<double, double> returns(const Tasks& tasks, const std::vector<sb::Index>& ids, int repeats, sb::Rng& rng) {
  sb::BamdpWrapper<typename Tasks::Environment> env(tasks.make_environment(), {.episodes_per_task = 2});
  double random_total = 0, zero_total = 0;
  Eigen::VectorXd a(env.action_dim());
  for (sb::Index id : ids) {
    for (int r = 0; r < repeats; ++r) {
      for (int policy = 0; policy < 2; ++policy) {
        env.set_task(tasks.task(id));
        env.reset(rng);
        double total = 0;
        bool done = false;
        while (!done) {
          for (sb::Index i = 0; i < a.size(); ++i) a[i] = policy == 0 ? sb::uniform(rng, -1.0, 1.0) : 0.0;
          const sb::StepResult s = env.step(a);
          total += s.reward;
          done = s.done;
        }
        (policy == 0 ? random_total : zero_total) += total;
      }
    }
  }
  const double n = double(ids.size()) * repeats;
  return {random_total / n, zero_total / n};
}
}  // namespace

int main(int argc, char** argv) {
  std::uint64_t seed = 1;
  int repeats = 3;
  std::vector<std::pair<double, double>> ranges;
  CLI::App app("Random-policy and zero-action baselines of cheetah_vel_sparse and walker_rand_params.",
               "mujoco_random_baseline");
  example::prepare_app(app);
  example::integer_flag(app, "--seed", "S", "the seed of the task sets (default 1)", [&](long v) { seed = std::uint64_t(v); }, 0);
  example::integer_flag(app, "--repeats", "R", "meta-episodes per task and policy (default 3)", [&](long v) { repeats = int(v); },
                        1, std::numeric_limits<int>::max());
  app.add_option_function<std::vector<std::string>>(
         "--velocity-range",
         [&](const std::vector<std::string>& v) {
           const std::string flag = "--velocity-range";
           for (std::size_t i = 0; i + 1 < v.size(); i += 2) {
             const double lo = example::parse_finite(flag, v[i]), hi = example::parse_finite(flag, v[i + 1]);
             if (!(hi >= lo)) throw example::FlagError(example::invalid_value(flag, v[i] + " " + v[i + 1], "LO <= HI"));
             ranges.emplace_back(lo, hi);
           }
         },
         "also an OOD Cheetah-Vel-Sparse task set with target velocities in [LO, HI) (repeatable)")
      ->type_size(2)
      ->allow_extra_args(false)
      ->type_name("LO HI");
  example::parse_flags(app, argc, argv, "mujoco_random_baseline");
  sb::Rng rng(seed ^ 0x5eedULL);
  {
    sb::Rng task_rng(seed);
    const sb::CheetahVelSparseTasks tasks({}, task_rng);
    const auto [rnd, zero] = returns(tasks, tasks.eval_tasks(), repeats, rng);
    std::printf("CheetahVelSparse eval tasks (seed %llu): random policy %.2f, zero action %.2f (meta-episode return)\n",
                static_cast<unsigned long long>(seed), rnd, zero);
    // The examples' "train" evaluation split: the first min(20, #train) training tasks.
    const std::vector<sb::Index> train_head(tasks.train_tasks().begin(), tasks.train_tasks().begin() + 20);
    const auto [rt, zt] = returns(tasks, train_head, repeats, rng);
    std::printf("CheetahVelSparse train split (first 20 train tasks): random policy %.2f, zero action %.2f\n", rt, zt);
    std::printf("  eval v*:");
    for (sb::Index id : tasks.eval_tasks()) std::printf(" %.2f", tasks.task(id));
    std::printf("\n  train-split v*:");
    for (sb::Index id : train_head) std::printf(" %.2f", tasks.task(id));
    std::printf("\n");
    for (const auto& [lo, hi] : ranges) {
      const auto ood = tasks.with_velocity_range(lo, hi);
      const auto [r2, z2] = returns(ood, ood.eval_tasks(), repeats, rng);
      std::printf("CheetahVelSparse OOD v in [%g, %g): random policy %.2f, zero action %.2f\n", lo, hi, r2, z2);
    }
  }
  {
    sb::Rng task_rng(seed);
    const sb::WalkerRandParamsTasks tasks({}, task_rng);
    const auto [rnd, zero] = returns(tasks, tasks.eval_tasks(), repeats, rng);
    std::printf("WalkerRandParams eval tasks (seed %llu): random policy %.2f, zero action %.2f (meta-episode return)\n",
                static_cast<unsigned long long>(seed), rnd, zero);
    const std::vector<sb::Index> train_head(tasks.train_tasks().begin(), tasks.train_tasks().begin() + 20);
    const auto [rt, zt] = returns(tasks, train_head, repeats, rng);
    std::printf("WalkerRandParams train split (first 20 train tasks): random policy %.2f, zero action %.2f\n", rt, zt);
  }
  return 0;
}
