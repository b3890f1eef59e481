// SPDX-License-Identifier: MIT
// SimBelief (or a baseline: --algorithm) on Point-Robot-Sparse (docs/algorithm.md §6.2, §7): train,
// evaluate in and out of distribution.
//   point_robot_sparse --preset fast --seed 1 --out results/point_fast_s1
//   point_robot_sparse --algorithm varibad --preset fast --seed 1 --out results/point_varibad_fast_s1
//   point_robot_sparse --algorithm hyperx --preset fast --seed 1 --out results/point_hyperx_fast_s1
//   point_robot_sparse --algorithm pearl --preset fast --seed 1 --out results/point_pearl_fast_s1
//   point_robot_sparse --algorithm rl2 --preset fast --seed 1 --out results/point_rl2_fast_s1
//   point_robot_sparse --algorithm metacure --preset fast --seed 1 --out results/point_metacure_fast_s1
#include "common/meta_run.hpp"

#include <simbelief/presets/point_robot.hpp>

namespace sb = simbelief;
using Tasks = sb::PointRobotTasks;
using OodSets = std::vector<std::pair<std::string, Tasks>>;

namespace {
// The environment part of the config ("tasks" in config.json): the task family and the OOD sets.
struct PointRobotEnv {
  sb::PointRobotTasksConfig tasks{.num_tasks = 100, .num_train = 80, .num_eval = 20};
  std::vector<double> ood_radii;  // goal semicircle radii of the out-of-distribution task sets
};
template <class V, class C>
  requires std::same_as<std::remove_const_t<C>, PointRobotEnv>
void describe(V& v, C& c) {
  v("task_set", c.tasks);
  v("ood_radii", c.ood_radii);
}
}  // namespace

int main(int argc, char** argv) {
  example::Example<Tasks, PointRobotEnv> ex;
  ex.program = "point_robot_sparse";
  ex.environment = "PointRobotSparse";
  ex.default_out = "results/point_robot_sparse";
  ex.presets = {{"fast", sb::presets::point_robot::fast},  // include/simbelief/presets/point_robot.hpp
                {"reference", sb::presets::point_robot::reference}};
  ex.native_presets = {{"varibad", sb::presets::point_robot::varibad_native}};  // presets/varibad.hpp
  ex.pearl_native = sb::presets::point_robot::pearl_native;                    // presets/pearl.hpp
  ex.rl2_native = sb::presets::point_robot::rl2_native;                        // presets/rl2.hpp
  ex.metacure_native = sb::presets::point_robot::metacure_native;              // presets/metacure.hpp
  ex.default_eval_every = [](const std::string& preset) { return preset == "fast" ? 10L : 20L; };
  ex.env_flags = {"--ood-radius"};
  ex.env_usage = "[--ood-radius R]...   (an OOD task set with goals on the semicircle of radius R; repeatable)";
  ex.apply_env_flag = [](const std::string& flag, const std::vector<std::string>& values, PointRobotEnv& env) {
    env.ood_radii.clear();
    for (const auto& v : values) env.ood_radii.push_back(example::parse_positive(flag, v));
  };
  ex.make_tasks = [](const PointRobotEnv& env, sb::Rng& rng) { return Tasks(env.tasks, rng); };
  ex.make_ood = [](const PointRobotEnv& env, const Tasks& tasks) {
    OodSets ood;
    for (double r : env.ood_radii) {
      char name[32];
      std::snprintf(name, sizeof name, "%g", r);
      ood.emplace_back(name, tasks.with_radius(r));
    }
    return ood;
  };
  return example::main(argc, argv, ex);
}
