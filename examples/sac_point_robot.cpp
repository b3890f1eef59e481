// SPDX-License-Identifier: MIT
// SAC on the dense, single-goal point robot: a small end-to-end demo of the RL core with progress
// lines and a results file. Usage: sac_point_robot [--steps N] [--seed S] [--out DIR]
#include "common/cli.hpp"

#include <simbelief/simbelief.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

namespace sb = simbelief;
using Agent = sb::SAC<sb::TanhGaussianPolicy<sb::MLP>, sb::TwinCritic<sb::MLP>>;

namespace {
double evaluate(Agent& agent, sb::PointRobot env, const Eigen::Vector2d& goal, sb::Rng& rng, int episodes) {
  double total = 0;
  Eigen::VectorXf obs(2);
  for (int e = 0; e < episodes; ++e) {
    obs = env.reset(rng).cast<float>();
    bool done = false;
    while (!done) {
      const Eigen::VectorXd a = agent.policy().mean_action(obs).col(0).cast<double>();
      done = env.step(0.1 * a).done;
      obs = env.observation().cast<float>();
    }
    total += (env.observation() - goal).norm();
  }
  return total / episodes;
}
}  // namespace

int main(int argc, char** argv) {
  long steps = 12000, seed = 1;
  std::string out = "results/sac_point_robot";
  CLI::App app("SAC on the dense, single-goal point robot.", "sac_point_robot");
  example::prepare_app(app);
  example::integer_flag(app, "--steps", "N", "environment steps (default 12000)", [&](long v) { steps = v; }, 2000);
  example::integer_flag(app, "--seed", "S", "the seed (default 1)", [&](long v) { seed = v; }, 0);
  example::path_flag(app, "--out", "DIR", "folder of progress.csv (default " + out + ")", out);
  example::parse_flags(app, argc, argv, "sac_point_robot");
  std::filesystem::create_directories(out);

  sb::Rng rng(static_cast<std::uint64_t>(seed));
  sb::PointRobot env({.sparse = false});
  const Eigen::Vector2d goal(0.4, 0.8);
  env.set_task(goal);
  Agent::Config config;
  config.policy.net = {.hidden = {64, 64}};
  config.critic.net = {.hidden = {64, 64}};
  config.gamma = 0.95;
  config.auto_entropy = true;
  config.policy_optimizer.lr = config.critic_optimizer.lr = config.alpha_optimizer.lr = 1e-3;
  Agent agent({.obs = 2, .act = 2}, config, rng);
  sb::ReplayBuffer buffer(2, 2, 1'000'000);
  sb::Batch<float> batch;
  std::ofstream csv(out + "/progress.csv");
  csv << "env_steps,wall_seconds,final_distance,q_loss,alpha\n";
  const auto start = std::chrono::steady_clock::now();
  Eigen::VectorXd obs = env.reset(rng), action(2);
  sb::SACStats stats;
  std::printf("SAC, dense point robot, goal (%.1f, %.1f), %ld steps, seed %ld\n", goal.x(), goal.y(), steps, seed);
  double distance = 0;
  for (long t = 0; t < steps; ++t) {
    if (t < 1000) {
      for (int d = 0; d < 2; ++d) action[d] = sb::uniform(rng, -1, 1);
    } else {
      const Eigen::VectorXf o = obs.cast<float>();
      action = agent.policy().sample_detached(o, rng).action.col(0).cast<double>();
    }
    const sb::StepResult r = env.step(0.1 * action);
    buffer.add(obs, action, r.reward, env.observation(), false);
    obs = r.done ? env.reset(rng) : env.observation();
    if (t >= 1000) {
      buffer.sample(256, rng, batch);
      stats = agent.update(batch, rng);
    }
    if ((t + 1) % 2000 == 0) {
      distance = evaluate(agent, env, goal, rng, 10);
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::printf("steps %6ld | %6.1f s | final distance %.4f | Q loss %.4f | alpha %.4f\n", t + 1, secs, distance,
                  stats.q_loss, stats.alpha);
      std::fflush(stdout);
      csv << t + 1 << ',' << secs << ',' << distance << ',' << stats.q_loss << ',' << stats.alpha << '\n';
    }
  }
  std::printf("done: final distance %.4f; results in %s/progress.csv\n", distance, out.c_str());
  return 0;
}
