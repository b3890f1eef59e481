// SPDX-License-Identifier: MIT
// SimBelief on Panda-Reach (environments.md §4-§6, algorithm.md §6.5, §7) on the dependency-free
// kinematic backend: train, evaluate; `--baselines` prints the random and scripted policies' success.
//   panda_reach --backend kinematic --preset fast --seed 1 --out results/panda_reach_fast_s1
//   panda_reach --baselines --seed 1
// Only --backend kinematic exists so far; the bullet and mujoco backends are not built yet.
#include "common/meta_run.hpp"

#include <simbelief/env/panda/kinematic_reach.hpp>

#include <cstring>
#include <stdexcept>

namespace sb = simbelief;
namespace pa = simbelief::panda;
using Tasks = sb::KinematicPandaReachTasks;
using Trainer = sb::MetaTrainer<Tasks>;
using OodSets = std::vector<std::pair<std::string, Tasks>>;

namespace {
// The reference code's values (online_config/args_panda_reach.py, spec §7 panda_reach column).
// N = 2 episodes per task, the code's value (the paper's table says 3): spec §8 B14 says to follow the
// code and record the choice; the reference's 2000 iterations (paper: 1000) likewise.
Trainer::Config reference_preset() {
  Trainer::Config c;
  auto& vae = c.learner.vae;
  vae.encoder.hidden_dim = 128;
  vae.encoder.latent_dim = 5;
  vae.encoder.action_embedding = 16;
  vae.encoder.state_embedding = 32;
  vae.encoder.reward_embedding = 16;
  vae.decoder.state_embedding = 32;
  vae.decoder.hidden = {64, 32};
  vae.kl_weight = 0.1;
  auto& dyn = c.learner.dynamics;
  dyn.reward = {.hidden = {64, 32}};
  dyn.transition = {.hidden = {64}, .output_activation = sb::Activation::relu};  // trunk [64, 64]
  dyn.inverse = {.hidden = {64, 64}};
  dyn.action_embedding = 16;
  dyn.transition_width = 64;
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
  c.iterations = 2000;
  c.rl_updates_per_iteration = 1000;
  c.vae_updates_per_iteration = 25;
  c.vae_buffer_capacity = 50000;
  c.policy_buffer_capacity = 1000000;
  return c;
}

// Tuned for 2 cores and a 30-minute budget; every difference from `reference` is listed in
// docs/results.md with its reason.
Trainer::Config fast_preset() {
  Trainer::Config c = reference_preset();
  c.iterations = 150;
  c.rl_updates_per_iteration = 150;
  c.batch_per_task = 64;
  c.vae_updates_per_iteration = 10;
  c.agent.policy_optimizer.lr = 3e-4;
  c.agent.critic_optimizer.lr = 3e-4;
  c.vae_buffer_capacity = 20000;
  c.policy_buffer_capacity = 100000;
  return c;
}

// The environment part of the config ("tasks" in config.json): the backend and the task family.
struct PandaReachEnv {
  std::string backend = "kinematic";
  Tasks::Config tasks{};
};
template <class V, class C>
  requires std::same_as<std::remove_const_t<C>, PandaReachEnv>
void describe(V& v, C& c) {
  v("backend", c.backend);
  v("num_tasks", c.tasks.num_tasks);
  v("num_train", c.tasks.num_train);
  v("num_eval", c.tasks.num_eval);
  v("goal_in_obs", c.tasks.env.goal_in_obs);
  v("distance_threshold", c.tasks.env.distance_threshold);
  v("episode_length", c.tasks.env.episode_length);
  v("obs_position_scale", c.tasks.env.obs_position_scale);
  v("ee_step", c.tasks.env.action.ee_step);
  v("min_target_z", c.tasks.env.action.min_target_z);
  v("ik_damping", c.tasks.env.action.ik.damping);
  v("ik_max_iterations", c.tasks.env.action.ik.max_iterations);
  v("ik_position_tolerance", c.tasks.env.action.ik.position_tolerance);
  v("ik_orientation_tolerance", c.tasks.env.action.ik.orientation_tolerance);
  v("substeps", c.tasks.backend.substeps);
  v("substep_dt", c.tasks.backend.substep_dt);
  v("position_gain", c.tasks.backend.position_gain);
}

std::string backend_error(const std::string& where, const std::string& name) {
  return where + " '" + name + "': only the kinematic backend is available; the bullet and mujoco Panda backends are "
         "not built yet (use --backend kinematic)";
}

// Success (goal held after any step, as MetaTrainer::evaluate counts it) of a policy over the eval
// tasks, one meta-episode of N episodes each.
template <class Policy>
double baseline_success(const Tasks& tasks, sb::Index episodes, sb::Rng& rng, Policy&& policy) {
  sb::BamdpWrapper<sb::KinematicPandaReach> env(tasks.make_environment(), {.episodes_per_task = episodes});
  double successes = 0;
  Eigen::VectorXd a(3);
  for (sb::Index id : tasks.eval_tasks()) {
    env.set_task(tasks.task(id));
    env.reset(rng);
    bool success = false;
    while (!env.done()) {
      policy(env.inner(), a, rng);
      success = env.step(a).success || success;
    }
    successes += success ? 1.0 : 0.0;
  }
  return successes / double(tasks.eval_tasks().size());
}

// `panda_reach --baselines [--seed S]`: the random and scripted policies on the seed's eval tasks.
int print_baselines(std::uint64_t seed) {
  sb::Rng task_rng(seed);
  const Tasks tasks({}, task_rng);
  sb::Rng rng(seed + 2);
  const sb::Index n = reference_preset().wrapper.episodes_per_task;
  const double random = baseline_success(tasks, n, rng, [](const sb::KinematicPandaReach&, Eigen::VectorXd& a, sb::Rng& r) {
    for (int d = 0; d < 3; ++d) a(d) = sb::uniform(r, -1.0, 1.0);
  });
  const double scripted = baseline_success(tasks, n, rng, [](const sb::KinematicPandaReach& e, Eigen::VectorXd& a, sb::Rng&) {
    a = pa::scripted_reach_action(e.ee_position(), e.goal());
  });
  const double idle = baseline_success(tasks, n, rng, [](const sb::KinematicPandaReach&, Eigen::VectorXd& a, sb::Rng&) {
    a.setZero();
  });
  std::printf("{\"seed\": %llu, \"eval_tasks\": %zu, \"episodes_per_task\": %ld, \"random\": %.4f, \"zero_action\": %.4f, "
              "\"scripted\": %.4f}\n",
              static_cast<unsigned long long>(seed), tasks.eval_tasks().size(), long(n), random, idle, scripted);
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--baselines") == 0) {
      std::uint64_t seed = 1;
      for (int j = 1; j + 1 < argc; ++j) {
        if (std::strcmp(argv[j], "--seed") == 0) seed = std::strtoull(argv[j + 1], nullptr, 10);
      }
      return print_baselines(seed);
    }
  }
  example::Example<Tasks, PandaReachEnv> ex;
  ex.program = "panda_reach";
  ex.environment = "PandaReach";
  ex.default_out = "results/panda_reach";
  ex.presets = {{"fast", fast_preset}, {"reference", reference_preset}};
  ex.default_eval_every = [](const std::string&) { return 10L; };
  ex.env_flags = {"--backend", "--obs-position-scale"};
  ex.env_usage = "[--backend kinematic]   (bullet and mujoco are not built yet)   [--obs-position-scale X]   (positions in "
                 "the observation times X; 1 = the reference)\n       [--baselines]   (random and scripted policies' success "
                 "on the seed's eval tasks)";
  ex.apply_env_flag = [](const std::string& flag, const std::vector<std::string>& values, PandaReachEnv& env) {
    for (const auto& v : values) {
      if (flag == "--obs-position-scale") {
        env.tasks.env.obs_position_scale = example::parse_positive(flag, v);
      } else {
        if (v != "kinematic") throw std::invalid_argument(backend_error("invalid " + flag, v));
        env.backend = v;
      }
    }
  };
  ex.make_tasks = [](const PandaReachEnv& env, sb::Rng& rng) {
    if (env.backend != "kinematic") throw sb::ConfigError(backend_error("tasks.backend", env.backend));
    return Tasks(env.tasks, rng);
  };
  ex.make_ood = [](const PandaReachEnv&, const Tasks&) { return OodSets{}; };
  return example::main(argc, argv, ex);
}
