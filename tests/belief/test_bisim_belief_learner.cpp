// SPDX-License-Identifier: MIT
// belief/bisim_belief_learner.hpp: gradient routing of L_dyn + L_KL into psi_l (central differences),
// stop-gradients (the GRU never moves under latent losses), ablations, and the offset network
// trained by the critic loss.
#include <doctest/doctest.h>
#include <simbelief/belief/bisim_belief_learner.hpp>
#include <simbelief/core/execution_context.hpp>
#include <simbelief/rl/sac.hpp>
#include <simbelief/rl/tanh_gaussian_policy.hpp>
#include <simbelief/rl/twin_critic.hpp>

#include "support/allocation_counter.hpp"
#include "support/gradcheck.hpp"

#include <tuple>

namespace sb = simbelief;

namespace learner_test {
template <class S>
using LearnerT = sb::BisimBeliefLearner<sb::BasicGRU<S>,
                                        sb::LatentDynamics<sb::BasicMLP<S>, sb::BasicMLP<S>, sb::BasicBatchNormMLP<S>>,
                                        sb::BasicGaussianMixtureBelief<S>>;

template <class S>
typename LearnerT<S>::Config small_config() {
  typename LearnerT<S>::Config c;
  c.vae.encoder = {.hidden_dim = 8, .latent_dim = 3, .action_embedding = 0, .state_embedding = 4, .reward_embedding = 2};
  c.vae.decoder = {.state_embedding = 4, .hidden = {6}};
  c.dynamics.reward = {.hidden = {6}};
  c.dynamics.transition = {.hidden = {6}, .output_activation = sb::Activation::relu};
  c.dynamics.inverse = {.hidden = {6}};
  c.dynamics.state_encoder_hidden = {6};
  c.dynamics.latent_state_dim = 5;
  c.dynamics.augmented_embedding = 4;
  c.dynamics.action_embedding = 0;
  c.dynamics.transition_width = 5;
  c.latent_belief_hidden = {6};
  c.belief.offset_hidden = {6};
  return c;
}

// Augmented rows [o | mu_r | lv_r | mu_l | lv_l | h] with random content, task-major.
template <class S>
sb::Batch<S> random_rows(const sb::AugmentedLayout& layout, sb::Index act, sb::Index rows, sb::Rng& rng) {
  sb::Batch<S> b;
  b.resize(layout.size(), act, rows);
  sb::fill_standard_normal(b.obs, rng);
  sb::fill_standard_normal(b.next_obs, rng);
  b.obs.middleRows(layout.lv_r(), layout.latent) *= S(0.3);
  b.next_obs.middleRows(layout.lv_r(), layout.latent) *= S(0.3);
  sb::fill_uniform(b.action, rng, -1, 1);
  sb::fill_standard_normal(b.reward, rng);
  b.terminal.setZero();
  return b;
}
}  // namespace learner_test
using namespace learner_test;

TEST_CASE("latent learner: psi_l gradients of L_dyn + L_KL through the reparameterised samples (double)") {
  sb::Rng rng(4);
  auto config = small_config<double>();
  config.bisim_weight = 0;  // the bisimulation target depends on psi_l under stop-gradient; see below
  config.kl_weight = 0.7;
  LearnerT<double> learner({.obs = 3, .act = 2}, config, rng);
  const sb::Batch<double> batch = random_rows<double>(learner.layout(), 2, 6, rng);
  Eigen::MatrixXd x, x_next;
  sb::LatentStats stats;
  sb::Rng r = rng;
  learner.build_agent_inputs(batch, x, x_next);
  learner.latent_gradients(batch, 2, 3, r, stats);
  CHECK(stats.kl > 0);
  CHECK(stats.dynamics != 0);
  const Eigen::VectorXd analytic = learner.latent_network().gradients();
  auto loss = [&] {
    sb::Rng rr = rng;
    sb::LatentStats s;
    learner.build_agent_inputs(batch, x, x_next);
    return learner.latent_gradients(batch, 2, 3, rr, s);
  };
  CHECK(sb::test::check_gradient(loss, learner.latent_network().parameters(), analytic, 1e-5).relative_error < 1e-6);
}

TEST_CASE("latent learner: L_bisim reaches psi_l, never the GRU; ablations switch the losses off") {
  sb::Rng rng(9);
  auto config = small_config<float>();
  config.dynamics_weight = 0;
  config.kl_weight = 0;
  LearnerT<float> learner({.obs = 3, .act = 2}, config, rng);
  const sb::Batch<float> batch = random_rows<float>(learner.layout(), 2, 8, rng);
  sb::Matrix<float> x, x_next;
  learner.build_agent_inputs(batch, x, x_next);
  sb::LatentStats stats;
  learner.latent_gradients(batch, 2, 4, rng, stats);
  CHECK(stats.bisim > 0);
  CHECK(learner.latent_network().gradients().norm() > 0);  // bisim alone trains psi_l

  std::vector<sb::Vector<float>> encoder_before;
  for (std::size_t i = 0; i < learner.vae().num_parameter_blocks(); ++i) encoder_before.push_back(learner.vae().parameters(i));
  const sb::Vector<float> psi_before = learner.latent_network().parameters();
  learner.build_agent_inputs(batch, x, x_next);
  const sb::LatentStats s = learner.latent_update(batch, 2, 4, rng);
  CHECK(s.finite);
  CHECK(learner.latent_network().parameters() != psi_before);
  for (std::size_t i = 0; i < encoder_before.size(); ++i) CHECK(learner.vae().parameters(i) == encoder_before[i]);

  auto off = small_config<float>();
  off.latent_belief = false;
  LearnerT<float> varibad({.obs = 3, .act = 2}, off, rng);
  const sb::Batch<float> rows = random_rows<float>(varibad.layout(), 2, 4, rng);
  varibad.build_agent_inputs(rows, x, x_next);
  // The agent sees b_r only: the belief part of x is (mu_r, lv_r) (lv_r is inside the clamp).
  CHECK(x.middleRows(3, 3).isApprox(rows.obs.middleRows(varibad.layout().mu_r(), 3)));
  CHECK(x.bottomRows(3).isApprox(rows.obs.middleRows(varibad.layout().lv_r(), 3)));
  const sb::Vector<float> psi = varibad.latent_network().parameters();
  const sb::LatentStats none = varibad.latent_update(rows, 2, 2, rng);
  CHECK(none.dynamics == 0);
  CHECK(none.bisim == 0);
  CHECK(varibad.latent_network().parameters() == psi);

  auto no_inverse = small_config<float>();
  no_inverse.inverse_dynamics = false;
  LearnerT<float> ni({.obs = 3, .act = 2}, no_inverse, rng);
  ni.build_agent_inputs(rows, x, x_next);
  const sb::LatentStats si = ni.latent_update(rows, 2, 2, rng);
  CHECK(si.inverse == 0);
  CHECK(si.dynamics == doctest::Approx(si.transition + si.reward));
}

TEST_CASE("offset network: trained by the critic loss only when an offset mode is on (paper eq. 9)") {
  for (auto mode : {sb::OffsetMode::none, sb::OffsetMode::outside, sb::OffsetMode::inside}) {
    CAPTURE(int(mode));
    sb::Rng rng(12);
    auto config = small_config<float>();
    config.belief.offset = mode;
    config.offset_kl_loss = false;  // isolate L_Q
    LearnerT<float> learner({.obs = 3, .act = 2}, config, rng);
    using Agent = sb::SAC<sb::TanhGaussianPolicy<sb::MLP>, sb::TwinCritic<sb::MLP>>;
    Agent agent({.obs = learner.agent_input_dim(), .act = 2},
                {.policy = {.net = {.hidden = {8}}}, .critic = {.net = {.hidden = {8}}}}, rng);
    const sb::Batch<float> rows = random_rows<float>(learner.layout(), 2, 8, rng);
    sb::Batch<float> agent_batch;
    learner.build_agent_inputs(rows, agent_batch.obs, agent_batch.next_obs);
    agent_batch.action = rows.action;
    agent_batch.reward = rows.reward;
    agent_batch.terminal = rows.terminal;
    const sb::Vector<float> before = learner.belief().parameters(0);
    sb::SACStats stats;
    agent.update_critic(agent_batch, rng, stats, mode != sb::OffsetMode::none);
    learner.offset_critic_step(agent.critic_obs_gradient());
    if (mode == sb::OffsetMode::none) CHECK(learner.belief().parameters(0) == before);
    else CHECK((learner.belief().parameters(0) - before).norm() > 0);
  }
}

TEST_CASE("offset network with offset none: L_off is skipped unless train_unused_offset, and nothing else changes") {
  // Spec §3.5: with offset none the offset net reaches nothing; the reference still trains it by L_off.
  auto run = [](bool train_unused) {
    sb::Rng rng(21);
    auto config = small_config<float>();
    config.belief.offset = sb::OffsetMode::none;
    config.train_unused_offset = train_unused;
    LearnerT<float> learner({.obs = 3, .act = 2}, config, rng);
    const sb::Batch<float> rows = random_rows<float>(learner.layout(), 2, 8, rng);
    sb::Matrix<float> x, x_next;
    learner.build_agent_inputs(rows, x, x_next);
    const sb::Vector<float> offset_before = learner.belief().parameters(0);
    const sb::LatentStats stats = learner.latent_update(rows, 2, 4, rng);
    const bool offset_moved = (learner.belief().parameters(0) - offset_before).norm() > 0;
    return std::tuple{stats, offset_moved, sb::Vector<float>(learner.latent_network().parameters()),
                      sb::Vector<float>(learner.dynamics().parameters(0))};
  };
  const auto [skipped, skipped_moved, skipped_psi, skipped_g] = run(false);
  const auto [trained, trained_moved, trained_psi, trained_g] = run(true);
  CHECK_FALSE(skipped_moved);
  CHECK(skipped.offset == 0);
  CHECK(trained_moved);
  CHECK(trained.offset > 0);
  // psi_l and g (and the losses) are bit-identical either way: the offset net feeds nothing.
  CHECK(skipped_psi == trained_psi);
  CHECK(skipped_g == trained_g);
  CHECK(skipped.dynamics == trained.dynamics);
  CHECK(skipped.bisim == trained.bisim);
  CHECK(skipped.kl == trained.kl);
}

TEST_CASE("latent learner: a side job beside L_dyn on a second lane changes no bit and runs once") {
  // Two identical learners; one runs latent_update with a Compute that has a lane (the side job and
  // the bisimulation targets may run on the second core), the other with none (side job first).
  auto run = [](bool with_lane, bool latent_belief, int& side_runs) {
    sb::Rng rng(11);
    auto config = small_config<float>();
    config.latent_belief = latent_belief;
    LearnerT<float> learner({.obs = 3, .act = 2}, config, rng);
    const sb::Batch<float> batch = random_rows<float>(learner.layout(), 2, 4096, rng);  // large enough to cut products
    sb::Matrix<float> x, x_next;
    sb::Vector<float> side_out;
    sb::ExecutionContext context({.threads = with_lane ? 2 : 1});
    const sb::Compute compute = context.compute();
    bool side_had_lane = false;
    for (int update = 0; update < 2; ++update) {
      learner.build_agent_inputs(batch, x, x_next, compute);
      sb::Rng latent_rng(rng());
      sb::test::AllocationScope allocations;
      const sb::LatentStats s = learner.latent_update(
          batch, 2, 2048, latent_rng,
          [&](const sb::Compute& side_compute) {
            side_had_lane = side_had_lane || side_compute.has_lane();  // it may run on the lane: nothing nests
            ++side_runs;
            side_out.noalias() = x.rowwise().sum();  // reads the shared inputs, writes its own state
          },
          compute);
      if (update == 1) CHECK(allocations.count() == 0);  // this thread's share allocates nothing after warm-up
      CHECK(s.finite);
    }
    // Beside L_dyn the side job is given the Compute without the lane (it may be on the lane); with
    // the latent belief off there is nothing to run beside, and it gets the caller's own.
    if (latent_belief) CHECK_FALSE(side_had_lane);
    else CHECK(side_had_lane == with_lane);
    std::vector<sb::Vector<float>> state{learner.latent_network().parameters(), side_out};
    for (std::size_t i = 0; i < learner.dynamics().num_parameter_blocks(); ++i)
      state.push_back(learner.dynamics().parameters(i));
    return state;
  };
  for (const bool latent_belief : {true, false}) {
    CAPTURE(latent_belief);
    int runs_lane = 0, runs_plain = 0;
    const auto with_lane = run(true, latent_belief, runs_lane);
    const auto plain = run(false, latent_belief, runs_plain);
    CHECK(runs_lane == 2);
    CHECK(runs_plain == 2);
    REQUIRE(with_lane.size() == plain.size());
    for (std::size_t i = 0; i < plain.size(); ++i) CHECK(with_lane[i] == plain[i]);
  }
}
