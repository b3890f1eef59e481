// SPDX-License-Identifier: MIT
// SimBelief on Panda-Reach (docs/environments.md §3-§6, docs/algorithm.md §6.5, §7): train, evaluate;
// `--baselines` prints the random, zero-action and scripted policies' success.
//   panda_reach --backend kinematic --preset fast --seed 1 --out results/panda_reach_fast_s1
//   panda_reach --backend bullet --preset fast --seed 1 --out results/panda_reach_bullet_fast_s1
//   panda_reach --backend mujoco --preset fast --seed 1 --out results/panda_reach_mujoco_fast_s1
//   panda_reach --baselines --seed 1 [--backend bullet|mujoco]
// Backends: kinematic (dependency-free, the default) and, when built with -DSIMBELIEF_WITH_BULLET=ON,
// bullet; when built with -DSIMBELIEF_WITH_MUJOCO=ON, mujoco. Presets: reference (the reference code's N = 2, see examples/common/panda_example.hpp) and fast.
#include "common/panda_example.hpp"

namespace pe = panda_example;

int main(int argc, char** argv) {
  pe::Spec spec;
  spec.program = "panda_reach";
  spec.environment = "PandaReach";
  spec.default_out = "results/panda_reach";
  spec.task = pe::Task::reach;
  spec.default_backend = "kinematic";
  spec.backends = {"kinematic"};
  for (const std::string& name : pe::physics_backends()) spec.backends.push_back(name);
  spec.usage = "[--backend kinematic|bullet|mujoco]   (bullet needs -DSIMBELIEF_WITH_BULLET=ON, mujoco "
               "-DSIMBELIEF_WITH_MUJOCO=ON)   [--obs-position-scale X]   "
               "(positions in the observation times X; 1 = the reference)\n       [--baselines]   (random and scripted "
               "policies' success on the seed's eval tasks)";
  const std::string backend = pe::backend_from_args(argc, argv, spec.default_backend);
  if (backend == "kinematic") return pe::run<simbelief::KinematicPandaReachTasks>(argc, argv, spec, backend);
#if defined(SIMBELIEF_WITH_BULLET) && SIMBELIEF_WITH_BULLET
  if (backend == "bullet") return pe::run<simbelief::BulletPandaReachTasks>(argc, argv, spec, backend);
#endif
#if defined(SIMBELIEF_WITH_MUJOCO) && SIMBELIEF_WITH_MUJOCO
  if (backend == "mujoco") return pe::run<simbelief::MujocoPandaReachTasks>(argc, argv, spec, backend);
#endif
  example::fail(spec.program, pe::backend_error(spec, "invalid --backend", backend), spec.usage);
}
