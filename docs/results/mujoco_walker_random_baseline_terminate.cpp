// SPDX-License-Identifier: MIT
// Random-policy and zero-action baselines of Walker-Rand-Params on seed 1's eval tasks, without and
// with the falling termination (the walker_rand_params `fast` preset's setting): the loop of
// examples/mujoco_random_baseline.cpp's walker part (N = 2, 3 meta-episodes per task; its own
// random stream, so the no-termination figure differs from that program's 22.2 in the last digit).
//   g++ -std=c++20 -O2 -Iinclude -isystem /usr/include/eigen3 \
//       docs/results/mujoco_walker_random_baseline_terminate.cpp -o /tmp/walker_baseline -lmujoco
// Output on the project's machine:
//   walker terminate=0: random 22.26 (400 steps), zero 3.89 (400 steps)
//   walker terminate=1: random -0.51 (400 steps), zero 0.00 (400 steps)
#include <simbelief/adapters/mujoco/mujoco.hpp>
#include <simbelief/env/bamdp_wrapper.hpp>
#include <cstdio>
namespace sb = simbelief;
int main() {
  std::uint64_t seed = 1;
  sb::Rng rng(seed ^ 0x5eedULL);
  for (int term = 0; term < 2; ++term) {
    sb::Rng task_rng(seed);
    sb::WalkerRandParamsTasksConfig cfg{};
    cfg.env.terminate_when_fallen = term == 1;
    const sb::WalkerRandParamsTasks tasks(cfg, task_rng);
    sb::BamdpWrapper<sb::WalkerRandParams> env(tasks.make_environment(), {.episodes_per_task = 2});
    double tot[2] = {0, 0}; double steps[2] = {0, 0};
    Eigen::VectorXd a(env.action_dim());
    for (sb::Index id : tasks.eval_tasks()) for (int r = 0; r < 3; ++r) for (int p = 0; p < 2; ++p) {
      env.set_task(tasks.task(id)); env.reset(rng);
      bool done = false;
      while (!done) {
        for (sb::Index i = 0; i < a.size(); ++i) a[i] = p == 0 ? sb::uniform(rng, -1.0, 1.0) : 0.0;
        auto s = env.step(a); tot[p] += s.reward; steps[p] += 1; done = s.done;
      }
    }
    const double n = double(tasks.eval_tasks().size()) * 3;
    std::printf("walker terminate=%d: random %.2f (%.0f steps), zero %.2f (%.0f steps)\n", term, tot[0]/n, steps[0]/n, tot[1]/n, steps[1]/n);
  }
}
