// SPDX-License-Identifier: MIT
// SimBelief on Point-Robot-Sparse (spec §6.2, §7): train, evaluate in and out of distribution.
//   point_robot_sparse --preset fast --seed 1 --out results/point_fast_s1
#include "common/meta_run.hpp"

namespace sb = simbelief;
using Tasks = sb::PointRobotTasks;
using Trainer = sb::MetaTrainer<Tasks>;
using OodSets = std::vector<std::pair<std::string, Tasks>>;

namespace {
// The reference code's values (online_config/args_point_robot_sparse.py, spec §7 column 1).
Trainer::Config reference_preset() {
  Trainer::Config c;
  auto& vae = c.learner.vae;
  vae.encoder.hidden_dim = 128;
  vae.encoder.latent_dim = 10;
  vae.encoder.action_embedding = 0;  // the point robot does not encode actions
  vae.encoder.state_embedding = 32;
  vae.encoder.reward_embedding = 8;
  vae.decoder.state_embedding = 32;
  vae.decoder.hidden = {64, 32};
  vae.kl_weight = 0.1;
  auto& dyn = c.learner.dynamics;
  dyn.reward = {.hidden = {64, 32}};
  dyn.transition = {.hidden = {64}, .output_activation = sb::Activation::relu};  // trunk [64, 32]
  dyn.inverse = {.hidden = {64, 64}};
  dyn.action_embedding = 0;
  dyn.transition_width = 32;
  c.learner.vae_optimizer.lr = 1e-3;
  c.learner.decoder_optimizer.lr = 1e-3;
  c.agent.policy.net = {.hidden = {128, 128}, .init = sb::InitScheme::rlkit, .last_layer_init = 1e-3};
  c.agent.critic.net = {.hidden = {128, 128}, .init = sb::InitScheme::rlkit, .last_layer_init = 3e-3};
  c.agent.policy_optimizer.lr = 7e-5;
  c.agent.critic_optimizer.lr = 7e-5;
  c.agent.gamma = 0.9;
  c.agent.alpha = 0.01;
  c.agent.tau = 0.005;
  c.agent.grad_clip_value = 18;
  c.wrapper.episodes_per_task = 2;
  c.iterations = 4000;
  c.rl_updates_per_iteration = 1000;
  c.vae_updates_per_iteration = 25;
  c.vae_buffer_capacity = 50000;
  c.policy_buffer_capacity = 1000000;
  return c;
}

// Tuned for 2 cores and a 20-minute budget; every difference from `reference` is listed in
// docs/results.md with its reason.
Trainer::Config fast_preset() {
  Trainer::Config c = reference_preset();
  c.iterations = 300;
  c.rl_updates_per_iteration = 150;
  c.batch_per_task = 64;
  c.vae_updates_per_iteration = 10;
  c.agent.policy_optimizer.lr = 3e-4;
  c.agent.critic_optimizer.lr = 3e-4;
  c.fix_warmup_actions = true;  // B5: the reference's warm-up moves only +-0.01 per step
  // Actor and critic rates fall linearly from iteration 150 to 0.1x at 300 (not in the reference):
  // the last six evaluations then average 0.90 against 0.85 at a constant rate (docs/results.md).
  c.sac_lr_decay_start = 0.5;
  c.sac_lr_final_scale = 0.1;
  return c;
}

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
  ex.presets = {{"fast", fast_preset}, {"reference", reference_preset}};
  ex.default_eval_every = [](const std::string& preset) { return preset == "reference" ? 20L : 10L; };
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
