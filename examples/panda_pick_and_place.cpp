// SPDX-License-Identifier: MIT
// SimBelief on Panda-Pick-And-Place (docs/environments.md §3-§6, docs/algorithm.md §6.5, §7) on the Bullet or the
// MuJoCo backend: train, evaluate; `--baselines` prints the random, zero-action and scripted policies'
// success.
//   panda_pick_and_place --preset fast --seed 1 --out results/panda_pick_and_place_fast_s1
//   panda_pick_and_place --backend mujoco --preset fast --seed 1 --out results/panda_pick_and_place_mujoco_fast_s1
//   panda_pick_and_place --baselines --seed 1 [--backend bullet|mujoco]
// Built with -DSIMBELIEF_WITH_BULLET=ON (backend bullet, the default) or -DSIMBELIEF_WITH_MUJOCO=ON
// (backend mujoco) only. Presets: reference (N = 3, 4000 iterations) and fast.
#include "common/panda_example.hpp"

namespace pe = panda_example;

int main(int argc, char** argv) {
  pe::Spec spec;
  spec.program = "panda_pick_and_place";
  spec.environment = "PandaPickAndPlace";
  spec.default_out = "results/panda_pick_and_place";
  spec.task = pe::Task::pick_and_place;
  spec.backends = pe::physics_backends();  // bullet and/or mujoco, as built; the first is the default
  spec.default_backend = spec.backends.front();
  spec.usage = "[--backend bullet|mujoco]   [--obs-position-scale X]\n       [--baselines]   (random and scripted policies' "
               "success on the seed's eval tasks)";
  const std::string backend = pe::backend_from_args(argc, argv, spec.default_backend);
#if defined(SIMBELIEF_WITH_BULLET) && SIMBELIEF_WITH_BULLET
  if (backend == "bullet") return pe::run<simbelief::BulletPandaPickAndPlaceTasks>(argc, argv, spec, backend);
#endif
#if defined(SIMBELIEF_WITH_MUJOCO) && SIMBELIEF_WITH_MUJOCO
  if (backend == "mujoco") return pe::run<simbelief::MujocoPandaPickAndPlaceTasks>(argc, argv, spec, backend);
#endif
  example::fail(spec.program, pe::backend_error(spec, "invalid --backend", backend), spec.usage);
}
