// SPDX-License-Identifier: MIT
// SimBelief on Walker-Rand-Params (MuJoCo; docs/environments.md §2, §6, §9, docs/algorithm.md §6.4, §7): the
// walker's physics (65 numbers) is the task, the reward is the paper's sparse target velocity 1.5.
//   walker_rand_params --preset fast --seed 1 --out results/walker_fast_s1
// Built only with -DSIMBELIEF_WITH_MUJOCO=ON.
#include "common/meta_run.hpp"

#include <simbelief/adapters/mujoco/walker_rand_params.hpp>
#include <simbelief/presets/walker_rand_params.hpp>

namespace sb = simbelief;
using Tasks = sb::WalkerRandParamsTasks;
using Trainer = sb::MetaTrainer<Tasks>;
using OodSets = std::vector<std::pair<std::string, Tasks>>;

namespace {
// The environment part of the config ("tasks" in config.json).
struct WalkerEnv {
  sb::WalkerRandParamsTasksConfig tasks{};
};
template <class V, class C>
  requires std::same_as<std::remove_const_t<C>, WalkerEnv>
void describe(V& v, C& c) {
  v("num_tasks", c.tasks.num_tasks);
  v("num_train", c.tasks.num_train);
  v("num_eval", c.tasks.num_eval);
  v("log_scale_limit", c.tasks.log_scale_limit);
  v("mass_base", c.tasks.mass_base);
  v("inertia_base", c.tasks.inertia_base);
  v("damping_base", c.tasks.damping_base);
  v("friction_base", c.tasks.friction_base);
  v("episode_length", c.tasks.env.episode_length);
  v("frame_skip", c.tasks.env.frame_skip);
  v("target_velocity", c.tasks.env.target_velocity);
  v("band", c.tasks.env.band);
  v("band_reward", c.tasks.env.band_reward);
  v("ctrl_cost_weight", c.tasks.env.ctrl_cost_weight);
  v("reset_noise", c.tasks.env.reset_noise);
  v("velocity_clip", c.tasks.env.velocity_clip);
  v("terminate_when_fallen", c.tasks.env.terminate_when_fallen);
  v("healthy_height_low", c.tasks.env.healthy_height_low);
  v("healthy_height_high", c.tasks.env.healthy_height_high);
  v("healthy_angle", c.tasks.env.healthy_angle);
  v("model_path", c.tasks.env.model_path);
  v("obs_velocity_scale", c.tasks.env.obs_velocity_scale);
}
}  // namespace

int main(int argc, char** argv) {
  example::Example<Tasks, WalkerEnv> ex;
  ex.program = "walker_rand_params";
  ex.environment = "WalkerRandParams";
  ex.default_out = "results/walker_rand_params";
  ex.presets = {{"fast", sb::presets::walker_rand_params::fast<Trainer::Config>},  // presets/walker_rand_params.hpp
                {"reference", sb::presets::walker_rand_params::reference<Trainer::Config>}};
  ex.hyperx_bonus = sb::presets::walker_rand_params::hyperx_bonus;  // presets/hyperx.hpp
  ex.rl2_native = sb::presets::walker_rand_params::rl2_native<sb::Rl2Trainer<Tasks>::Config>;  // presets/rl2.hpp
  ex.metacure_native = sb::presets::walker_rand_params::metacure_native<sb::MetacureTrainer<Tasks>::Config>;  // presets/metacure.hpp
  ex.metacure_suite = sb::presets::walker_rand_params::metacure_suite<sb::MetacureTrainer<Tasks>::Config>;
  // PEARL's walker config (oyster's walker_rand_params.json) puts the next observation in the context.
  ex.pearl_suite = [](sb::PearlTrainer<Tasks>::Config& c) { c.context_next_obs = true; };
  ex.default_eval_every = [](const std::string&) { return 5L; };
  ex.make_tasks = [](const WalkerEnv& env, sb::Rng& rng) { return Tasks(env.tasks, rng); };
  ex.make_ood = [](const WalkerEnv&, const Tasks&) { return OodSets{}; };
  ex.task_parameters = [](const sb::WalkerParams& p) { return std::vector<double>(p.values.begin(), p.values.end()); };
  return example::main(argc, argv, ex);
}
