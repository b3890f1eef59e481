// SPDX-License-Identifier: MIT
// SimBelief on Panda-Pick-And-Place (environments.md §3, §5, §6, algorithm.md §6.5, §7) on the Bullet
// backend: train, evaluate; `--baselines` prints the random, zero-action and scripted policies' success.
//   panda_pick_and_place --preset fast --seed 1 --out results/panda_pick_and_place_fast_s1
//   panda_pick_and_place --baselines --seed 1
// Built with -DSIMBELIEF_WITH_BULLET=ON only. Presets: reference (N = 3, 4000 iterations) and fast.
#include "common/panda_example.hpp"

namespace pe = panda_example;

int main(int argc, char** argv) {
  pe::Spec spec;
  spec.program = "panda_pick_and_place";
  spec.environment = "PandaPickAndPlace";
  spec.default_out = "results/panda_pick_and_place";
  spec.task = pe::Task::pick_and_place;
  spec.default_backend = "bullet";
  spec.backends = {"bullet"};
  spec.usage = "[--backend bullet]   [--obs-position-scale X]\n       [--baselines]   (random and scripted policies' "
               "success on the seed's eval tasks)";
  const std::string backend = pe::backend_from_args(argc, argv, spec.default_backend);
  if (backend == "bullet") return pe::run<simbelief::BulletPandaPickAndPlaceTasks>(argc, argv, spec, backend);
  example::fail(spec.program, pe::backend_error(spec, "invalid --backend", backend), spec.usage);
}
