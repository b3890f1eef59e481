// SPDX-License-Identifier: MIT
// SimBelief on Point-Robot-Sparse (spec §6.2, §7): train, evaluate in and out of distribution.
//   point_robot_sparse --preset fast --seed 1 --out results/point_fast_s1
#include "common/meta_run.hpp"

namespace sb = simbelief;
using Tasks = sb::PointRobotTasks;
using Trainer = sb::MetaTrainer<Tasks>;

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
  c.iterations = 250;
  c.rl_updates_per_iteration = 150;
  c.batch_per_task = 64;
  c.vae_updates_per_iteration = 10;
  c.agent.policy_optimizer.lr = 3e-4;
  c.agent.critic_optimizer.lr = 3e-4;
  c.fix_warmup_actions = true;  // B5: the reference's warm-up moves only +-0.01 per step
  return c;
}

std::string config_json(const Trainer::Config& c, const example::Options& o, long eval_every) {
  using example::Json;
  Json j;
  j.str("environment", "PointRobotSparse").str("preset", o.preset).num("seed", double(o.seed))
      .str("ablation", o.ablation).num("threads", double(c.threads)).num("eval_every", double(eval_every))
      .num("num_tasks", 100).num("num_train", 80).num("num_eval", 20)
      .num("episodes_per_task", double(c.wrapper.episodes_per_task)).boolean("fix_inner_boundary", c.wrapper.fix_inner_boundary)
      .num("iterations", double(c.iterations)).num("initial_rollouts", double(c.initial_rollouts))
      .num("tasks_per_iteration", double(c.tasks_per_iteration)).num("rollouts_per_task", double(c.rollouts_per_task))
      .num("rl_updates_per_iteration", double(c.rl_updates_per_iteration))
      .num("vae_updates_per_iteration", double(c.vae_updates_per_iteration)).num("meta_batch", double(c.meta_batch))
      .num("batch_per_task", double(c.batch_per_task)).num("vae_sequences_per_task", double(c.vae_sequences_per_task))
      .num("policy_buffer_capacity", double(c.policy_buffer_capacity)).num("vae_buffer_capacity", double(c.vae_buffer_capacity))
      .boolean("fix_reset_after_encode", c.fix_reset_after_encode).boolean("fix_warmup_actions", c.fix_warmup_actions)
      .boolean("fix_eval_prior", c.fix_eval_prior)
      .num("latent_dim", double(c.learner.vae.encoder.latent_dim)).num("gru_hidden", double(c.learner.vae.encoder.hidden_dim))
      .num("action_embedding", double(c.learner.vae.encoder.action_embedding))
      .num("state_embedding", double(c.learner.vae.encoder.state_embedding))
      .num("reward_embedding", double(c.learner.vae.encoder.reward_embedding))
      .add("reward_decoder_layers", example::vec_json(c.learner.vae.decoder.hidden)).num("kl_weight", c.learner.vae.kl_weight)
      .num("vae_lr", c.learner.vae_optimizer.lr).num("decoder_lr", c.learner.decoder_optimizer.lr)
      .num("latent_belief_lr", c.learner.latent_belief_optimizer.lr).num("state_encoder_lr", c.learner.state_encoder_optimizer.lr)
      .num("inverse_lr", c.learner.inverse_optimizer.lr).num("inverse_weight_decay", c.learner.inverse_optimizer.weight_decay)
      .boolean("latent_belief", c.learner.latent_belief).boolean("inverse_dynamics", c.learner.inverse_dynamics)
      .num("mixture_weight_specific", c.learner.belief.weight_specific).num("mixture_weight_latent", c.learner.belief.weight_latent)
      .num("offset_mode", double(int(c.learner.belief.offset))).num("bisim_weight", c.learner.bisim_weight)
      .num("latent_kl_weight", c.learner.kl_weight).num("dynamics_weight", c.learner.dynamics_weight)
      .num("bisim_form", double(int(c.learner.bisim_form))).num("bisim_w2", double(int(c.learner.bisim_w2)))
      .num("bisim_pairing", double(int(c.learner.bisim_pairing)))
      .add("policy_layers", example::vec_json(c.agent.policy.net.hidden)).add("critic_layers", example::vec_json(c.agent.critic.net.hidden))
      .num("actor_lr", c.agent.policy_optimizer.lr).num("critic_lr", c.agent.critic_optimizer.lr).num("gamma", c.agent.gamma)
      .num("alpha", c.agent.alpha).boolean("auto_entropy", c.agent.auto_entropy).num("tau", c.agent.tau)
      .num("grad_clip_value", c.agent.grad_clip_value);
  for (double r : o.ood_radii) j.num("ood_radius_" + std::to_string(r), r);
  return j.text();
}
}  // namespace

int main(int argc, char** argv) {
  const example::Options o = example::parse(argc, argv, "results/point_robot_sparse");
  Trainer::Config c = o.preset == "reference" ? reference_preset() : fast_preset();
  if (o.iterations > 0) c.iterations = o.iterations;
  if (o.rl_updates >= 0) c.rl_updates_per_iteration = o.rl_updates;
  if (o.vae_updates >= 0) c.vae_updates_per_iteration = o.vae_updates;
  c.threads = o.threads;
  example::apply_ablation(o.ablation, c.learner);
  const long eval_every = o.eval_every > 0 ? o.eval_every : (o.preset == "reference" ? 20 : 10);
  sb::Rng task_rng(o.seed);  // the task set and its split are a function of the seed
  Tasks tasks({.num_tasks = 100, .num_train = 80, .num_eval = 20}, task_rng);
  std::vector<std::pair<std::string, Tasks>> ood;
  for (double r : o.ood_radii) {
    char name[32];
    std::snprintf(name, sizeof name, "%g", r);
    ood.emplace_back(name, tasks.with_radius(r));
  }
  sb::Rng init_rng(o.seed + 1);
  try {
    Trainer trainer(tasks, c, init_rng);
    std::printf("SimBelief, Point-Robot-Sparse, preset %s, seed %llu, %ld iterations, %ld threads, ablation %s\n",
                o.preset.c_str(), static_cast<unsigned long long>(o.seed), long(c.iterations), long(c.threads),
                o.ablation.c_str());
    return example::run(trainer, o, eval_every, ood, config_json(c, o, eval_every));
  } catch (const sb::ConfigError& e) {
    std::fprintf(stderr, "point_robot_sparse: invalid configuration: %s\n", e.what());
    return 2;
  }
}
