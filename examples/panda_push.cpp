// SPDX-License-Identifier: MIT
// SimBelief on Panda-Push (environments.md §3, §5, §6, algorithm.md §6.5, §7) on the Bullet backend:
// train, evaluate; `--baselines` prints the random, zero-action and scripted policies' success.
//   panda_push --preset fast --seed 1 --out results/panda_push_fast_s1
//   panda_push --baselines --seed 1 [--z-remap off]
// The reference wrapper's z remap (a_z -> always down) is on by default, as in the reference;
// `--z-remap off` gives the plain action (the scripted pusher's setting). Built with
// -DSIMBELIEF_WITH_BULLET=ON only. Presets: reference (N = 3, 2000 iterations) and fast.
#include "common/panda_example.hpp"

namespace pe = panda_example;

int main(int argc, char** argv) {
  pe::Spec spec;
  spec.program = "panda_push";
  spec.environment = "PandaPush";
  spec.default_out = "results/panda_push";
  spec.task = pe::Task::push;
  spec.default_backend = "bullet";
  spec.backends = {"bullet"};
  spec.usage = "[--backend bullet]   [--z-remap on|off]   (the reference's always-down z; default on)   "
               "[--obs-position-scale X]\n       [--baselines]   (random and scripted policies' success on the seed's "
               "eval tasks)";
  const std::string backend = pe::backend_from_args(argc, argv, spec.default_backend);
  if (backend == "bullet") return pe::run<simbelief::BulletPandaPushTasks>(argc, argv, spec, backend);
  example::fail(spec.program, pe::backend_error(spec, "invalid --backend", backend), spec.usage);
}
