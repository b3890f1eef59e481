// A whole SimBelief run in a program of your own (README, "Use it in your program"): training with
// evaluations in and out of distribution, the run folder's files, checkpoints, exact resume.
//   user_program RUN_DIR ITERATIONS [--resume]
#include <simbelief/simbelief.hpp>

#include <cstdio>
#include <string>

int main(int argc, char** argv) try {
  namespace sb = simbelief;
  if (argc < 3) return std::fprintf(stderr, "usage: %s RUN_DIR ITERATIONS [--resume]\n", argv[0]), 2;
  const std::uint64_t seed = 1;
  sb::Rng task_rng(seed);  // the task set and its train/eval split come from the seed
  sb::PointRobotTasks tasks({.num_tasks = 100, .num_train = 80, .num_eval = 20}, task_rng);
  auto config = sb::presets::point_robot::fast();
  config.iterations = std::stol(argv[2]);
  sb::MetaRun<sb::MetaTrainer<sb::PointRobotTasks>> run(
      tasks, config, {.out = argv[1], .seed = seed, .eval_every = 10, .checkpoint_every = 2, .preset = "fast"});
  run.add_ood_tasks("1.5", tasks.with_radius(1.5));  // goals beyond the training semicircle
  if (argc > 3 && std::string(argv[3]) == "--resume") run.resume();
  else run.train();
} catch (const std::exception& e) {
  std::fprintf(stderr, "user_program: %s\n", e.what());
  return 1;
}
