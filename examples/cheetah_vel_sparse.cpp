// SPDX-License-Identifier: MIT
// SimBelief on Cheetah-Vel-Sparse (MuJoCo; docs/environments.md §6, docs/algorithm.md §6.3, §7): train,
// evaluate in distribution and on out-of-distribution target-velocity ranges (the paper's [3, 4], [4, 5]).
//   cheetah_vel_sparse --preset fast --seed 1 --velocity-range 3 4 --velocity-range 4 5 --out results/cheetah_fast_s1
// Built only with -DSIMBELIEF_WITH_MUJOCO=ON.
#include "common/meta_run.hpp"

#include <simbelief/adapters/mujoco/cheetah_vel_sparse.hpp>
#include <simbelief/presets/cheetah_vel_sparse.hpp>

#include <cstring>
#include <stdexcept>

namespace sb = simbelief;
using Tasks = sb::CheetahVelSparseTasks;
using Trainer = sb::MetaTrainer<Tasks>;
using OodSets = std::vector<std::pair<std::string, Tasks>>;

namespace {
// The environment part of the config ("tasks" in config.json): the task family and the OOD sets.
struct CheetahEnv {
  sb::CheetahVelSparseTasksConfig tasks{};
  std::vector<double> ood_velocity_ranges;  // pairs lo, hi of the out-of-distribution task sets
};

// The environment part of the fast preset (presets::cheetah_vel_sparse::fast_tasks).
void fast_env(CheetahEnv& env) { sb::presets::cheetah_vel_sparse::fast_tasks(env.tasks); }
template <class V, class C>
  requires std::same_as<std::remove_const_t<C>, CheetahEnv>
void describe(V& v, C& c) {
  v("num_tasks", c.tasks.num_tasks);
  v("num_train", c.tasks.num_train);
  v("num_eval", c.tasks.num_eval);
  v("velocity_low", c.tasks.velocity_low);
  v("velocity_high", c.tasks.velocity_high);
  v("episode_length", c.tasks.env.episode_length);
  v("frame_skip", c.tasks.env.frame_skip);
  v("band", c.tasks.env.band);
  v("band_reward", c.tasks.env.band_reward);
  v("ctrl_cost_weight", c.tasks.env.ctrl_cost_weight);
  v("reset_qpos_noise", c.tasks.env.reset_qpos_noise);
  v("reset_qvel_noise", c.tasks.env.reset_qvel_noise);
  v("model_path", c.tasks.env.model_path);
  v("obs_velocity_scale", c.tasks.env.obs_velocity_scale);
  v("observe_x_position", c.tasks.env.observe_x_position);
  v("ood_velocity_ranges", c.ood_velocity_ranges);
}

// `--velocity-range LO HI` takes two values; the driver's environment flags take one, so the pair is
// joined into "LO HI" before parsing.
std::vector<char*> join_range_flags(int argc, char** argv, std::vector<std::string>& storage) {
  std::vector<char*> out;
  storage.reserve(std::size_t(argc));
  for (int i = 0; i < argc; ++i) {
    if (std::strcmp(argv[i], "--velocity-range") == 0 && i + 2 < argc) {
      out.push_back(argv[i]);
      storage.push_back(std::string(argv[i + 1]) + " " + argv[i + 2]);
      out.push_back(storage.back().data());
      i += 2;
    } else {
      out.push_back(argv[i]);
    }
  }
  out.push_back(nullptr);
  return out;
}

// The --preset flag's value ("fast", the first preset, when absent).
std::string preset_named(int argc, char** argv) {
  std::string name = "fast";
  for (int i = 1; i + 1 < argc; ++i)
    if (std::strcmp(argv[i], "--preset") == 0) name = argv[i + 1];
  return name;
}

double parse_number(const std::string& text, const std::string& what) {
  std::size_t used = 0;
  double x = 0;
  try {
    x = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || !std::isfinite(x))
    throw std::invalid_argument("invalid value '" + text + "' for " + what + " (a finite number)");
  return x;
}
}  // namespace

int main(int argc, char** argv) {
  example::Example<Tasks, CheetahEnv> ex;
  ex.program = "cheetah_vel_sparse";
  ex.environment = "CheetahVelSparse";
  ex.default_out = "results/cheetah_vel_sparse";
  ex.presets = {{"fast", sb::presets::cheetah_vel_sparse::fast<Trainer::Config>},  // presets/cheetah_vel_sparse.hpp
                {"reference", sb::presets::cheetah_vel_sparse::reference<Trainer::Config>}};
  ex.hyperx_bonus = sb::presets::cheetah_vel_sparse::hyperx_bonus;  // presets/hyperx.hpp
  ex.rl2_native = sb::presets::cheetah_vel_sparse::rl2_native<sb::Rl2Trainer<Tasks>::Config>;  // presets/rl2.hpp
  ex.metacure_native = sb::presets::cheetah_vel_sparse::metacure_native<sb::MetacureTrainer<Tasks>::Config>;  // presets/metacure.hpp
  // The environment defaults follow the preset (the driver's presets hold the trainer part only);
  // a --config file's "tasks" section still overrides them.
  if (preset_named(argc, argv) != "reference") fast_env(ex.env);
  ex.default_eval_every = [](const std::string&) { return 5L; };
  ex.env_flags = {"--velocity-range"};
  ex.env_usage = "[--velocity-range LO HI]...   (an OOD task set with target velocities in [LO, HI); repeatable)";
  ex.apply_env_flag = [](const std::string& flag, const std::vector<std::string>& values, CheetahEnv& env) {
    env.ood_velocity_ranges.clear();
    for (const auto& v : values) {
      const auto space = v.find(' ');
      if (space == std::string::npos) throw std::invalid_argument(flag + " needs two values, LO HI");
      const double lo = parse_number(v.substr(0, space), flag), hi = parse_number(v.substr(space + 1), flag);
      if (!(hi >= lo)) throw std::invalid_argument("invalid " + flag + " " + v + " (need LO <= HI)");
      env.ood_velocity_ranges.push_back(lo);
      env.ood_velocity_ranges.push_back(hi);
    }
  };
  ex.make_tasks = [](const CheetahEnv& env, sb::Rng& rng) { return Tasks(env.tasks, rng); };
  ex.make_ood = [](const CheetahEnv& env, const Tasks& tasks) {
    if (env.ood_velocity_ranges.size() % 2 != 0)
      throw sb::ConfigError("tasks.ood_velocity_ranges must hold pairs lo, hi, got " +
                            std::to_string(env.ood_velocity_ranges.size()) + " numbers");
    OodSets ood;
    for (std::size_t i = 0; i + 1 < env.ood_velocity_ranges.size(); i += 2) {
      const double lo = env.ood_velocity_ranges[i], hi = env.ood_velocity_ranges[i + 1];
      char name[64];
      std::snprintf(name, sizeof name, "v%g-%g", lo, hi);
      ood.emplace_back(name, tasks.with_velocity_range(lo, hi));
    }
    return ood;
  };
  ex.task_parameters = [](const double& v) { return std::vector<double>{v}; };
  std::vector<std::string> storage;
  std::vector<char*> args = join_range_flags(argc, argv, storage);
  return example::main(int(args.size()) - 1, args.data(), ex);
}
