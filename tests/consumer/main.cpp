// A consumer that only includes the one door and runs a few SAC updates.
#include <simbelief/simbelief.hpp>

#include <cstdio>

int main() {
  namespace sb = simbelief;
  sb::Rng rng(1);
  using Agent = sb::SAC<sb::TanhGaussianPolicy<sb::MLP>, sb::TwinCritic<sb::MLP>>;
  Agent agent({.obs = 3, .act = 2}, {.policy = {.net = {.hidden = {32}}}, .critic = {.net = {.hidden = {32}}}}, rng);
  sb::Batch<float> batch;
  batch.resize(3, 2, 16);
  sb::fill_standard_normal(batch.obs, rng);
  sb::fill_standard_normal(batch.next_obs, rng);
  sb::fill_uniform(batch.action, rng, -1, 1);
  batch.reward.setOnes();
  batch.terminal.setZero();
  const sb::SACStats stats = agent.update(batch, rng);
  std::printf("simbelief %s consumer: one SAC update, finite = %d\n", sb::version(), int(stats.finite));
  return stats.finite ? 0 : 1;
}
