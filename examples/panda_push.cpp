// SPDX-License-Identifier: MIT
// SimBelief on Panda-Push (docs/environments.md §3-§6, docs/algorithm.md §6.5, §7) on the Bullet or the MuJoCo
// backend: train, evaluate; `--baselines` prints the random, zero-action and scripted policies' success.
//   panda_push --preset fast --seed 1 --out results/panda_push_fast_s1
//   panda_push --backend mujoco --preset fast --seed 1 --out results/panda_push_mujoco_fast_s1
//   panda_push --baselines --seed 1 [--backend bullet|mujoco] [--z-remap off]
// The reference wrapper's z remap (a_z -> always down) is on by default, as in the reference;
// `--z-remap off` gives the plain action (the scripted pusher's setting). Built with
// -DSIMBELIEF_WITH_BULLET=ON (backend bullet, the default) or -DSIMBELIEF_WITH_MUJOCO=ON (backend mujoco)
// only. Presets: reference (N = 3, 2000 iterations) and fast.
#include "common/panda_example.hpp"

namespace pe = panda_example;

int main(int argc, char** argv) {
  pe::Spec spec;
  spec.program = "panda_push";
  spec.environment = "PandaPush";
  spec.default_out = "results/panda_push";
  spec.task = pe::Task::push;
  spec.backends = pe::physics_backends();  // bullet and/or mujoco, as built; the first is the default
  spec.default_backend = spec.backends.front();
  spec.usage = "[--backend bullet|mujoco]   [--z-remap on|off]   (the reference's always-down z; default on)   "
               "[--obs-position-scale X]\n       [--baselines]   (random and scripted policies' success on the seed's "
               "eval tasks)";
  const std::string backend = pe::backend_from_args(argc, argv, spec.default_backend);
#if defined(SIMBELIEF_WITH_BULLET) && SIMBELIEF_WITH_BULLET
  if (backend == "bullet") return pe::run<simbelief::BulletPandaPushTasks>(argc, argv, spec, backend);
#endif
#if defined(SIMBELIEF_WITH_MUJOCO) && SIMBELIEF_WITH_MUJOCO
  if (backend == "mujoco") return pe::run<simbelief::MujocoPandaPushTasks>(argc, argv, spec, backend);
#endif
  example::fail(spec.program, pe::backend_error(spec, "invalid --backend", backend), spec.usage);
}
