// SPDX-License-Identifier: MIT
// SimBelief on Walker-Rand-Params (MuJoCo; environments.md §2, §6, §9, algorithm.md §6.4, §7): the
// walker's physics (65 numbers) is the task, the reward is the paper's sparse target velocity 1.5.
//   walker_rand_params --preset fast --seed 1 --out results/walker_fast_s1
// Built only with -DSIMBELIEF_WITH_MUJOCO=ON.
#include "common/meta_run.hpp"

#include <simbelief/adapters/mujoco/walker_rand_params.hpp>

namespace sb = simbelief;
using Tasks = sb::WalkerRandParamsTasks;
using Trainer = sb::MetaTrainer<Tasks>;
using OodSets = std::vector<std::pair<std::string, Tasks>>;

namespace {
// The walker has no reference config; the paper's table shares the cheetah column, so these are
// the reference code's cheetah values (online_config/args_cheetah_vel_sparse.py, spec §7).
Trainer::Config reference_preset() {
  Trainer::Config c;
  auto& vae = c.learner.vae;
  vae.encoder.hidden_dim = 128;
  vae.encoder.latent_dim = 10;
  vae.encoder.action_embedding = 16;
  vae.encoder.state_embedding = 32;
  vae.encoder.reward_embedding = 16;
  vae.decoder.state_embedding = 32;
  vae.decoder.hidden = {64, 64};
  vae.kl_weight = 1.0;
  auto& dyn = c.learner.dynamics;
  dyn.reward = {.hidden = {64, 64}};
  dyn.transition = {.hidden = {64}, .output_activation = sb::Activation::relu};  // trunk [64, 64]
  dyn.inverse = {.hidden = {64, 64}};
  dyn.action_embedding = 16;
  dyn.transition_width = 64;
  c.learner.vae_optimizer.lr = 3e-4;
  c.learner.decoder_optimizer.lr = 3e-4;
  c.agent.policy.net = {.hidden = {128, 128, 128}, .init = sb::InitScheme::rlkit, .last_layer_init = 1e-3};
  c.agent.critic.net = {.hidden = {128, 128, 128}, .init = sb::InitScheme::rlkit, .last_layer_init = 3e-3};
  c.agent.policy_optimizer.lr = 3e-4;
  c.agent.critic_optimizer.lr = 3e-4;
  c.agent.gamma = 0.99;
  c.agent.alpha = 0.2;
  c.agent.tau = 0.005;
  c.agent.grad_clip_value = 18;
  c.wrapper.episodes_per_task = 2;
  c.iterations = 1000;
  c.rl_updates_per_iteration = 2000;
  c.vae_updates_per_iteration = 20;
  c.vae_buffer_capacity = 100000;
  c.policy_buffer_capacity = 1000000;
  return c;
}

// Tuned for 2 cores and a 30-minute budget; every difference from `reference` is listed in
// docs/results.md with its reason.
Trainer::Config fast_preset() {
  Trainer::Config c = reference_preset();
  c.iterations = 75;  // about 13 minutes with one thread on the shared 2 cores (docs/results.md, round 4)
  c.initial_rollouts = 1;
  c.rollouts_per_task = 2;
  c.rl_updates_per_iteration = 200;
  c.meta_batch = 8;
  c.batch_per_task = 128;
  c.vae_updates_per_iteration = 5;
  c.vae_sequences_per_task = 1;
  c.vae_buffer_capacity = 20000;
  c.policy_buffer_capacity = 100000;
  // As the cheetah's: the reference's global-norm bisimulation loss spikes; the per-pair (DBC) form
  // is stable (docs/results.md, round 4).
  c.learner.bisim_form = sb::BisimLossForm::per_pair;
  return c;
}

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
  ex.presets = {{"fast", fast_preset}, {"reference", reference_preset}};
  ex.default_eval_every = [](const std::string&) { return 5L; };
  ex.make_tasks = [](const WalkerEnv& env, sb::Rng& rng) { return Tasks(env.tasks, rng); };
  ex.make_ood = [](const WalkerEnv&, const Tasks&) { return OodSets{}; };
  ex.task_parameters = [](const sb::WalkerParams& p) { return std::vector<double>(p.values.begin(), p.values.end()); };
  return example::main(argc, argv, ex);
}
