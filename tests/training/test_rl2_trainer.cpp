// SPDX-License-Identifier: MIT
// training/rl2_trainer.hpp and presets/rl2.hpp: RL²'s collection into the sequence buffer, the
// recurrent state carried across inner episodes and reset only between meta-episodes, bit-identical
// reruns and resume, invalid settings, the presets, and the seeded learning smoke test.
#include <doctest/doctest.h>
#include <simbelief/core/serialization.hpp>
#include <simbelief/presets/rl2.hpp>

#include "env/config_error_check.hpp"
#include "support/point_robot_learning.hpp"

#include <cstdio>
#include <sstream>
#include <vector>

namespace sb = simbelief;
using Rl2 = sb::Rl2Trainer<sb::PointRobotTasks>;

namespace rl2_trainer_test {
Rl2::Config tiny() {
  Rl2::Config c;
  const sb::RecurrentTrunkConfig trunk{.action_embedding = 0, .reward_embedding = 4, .observation_embedding = 8,
                                       .hidden_dim = 16};
  c.agent.actor.trunk = trunk;
  c.agent.actor.shortcut_embedding = 8;
  c.agent.actor.policy.net = {.hidden = {16}};
  c.agent.critic.trunk = trunk;
  c.agent.critic.shortcut_embedding = 12;
  c.agent.critic.head = {.hidden = {16}};
  c.iterations = 3;
  c.initial_rollouts_per_task = 1;
  c.rollouts_per_iteration = 2;
  c.rl_updates_per_iteration = 2;
  c.batch_sequences = 4;
  return c;
}
sb::PointRobotTasks small_tasks() {
  sb::Rng rng(1);
  return sb::PointRobotTasks({.num_tasks = 10, .num_train = 8, .num_eval = 2}, rng);
}
std::vector<float> flat(Rl2& t) {
  std::vector<float> p;
  auto& actor = t.agent().actor();
  auto& target = t.agent().target_critic();
  for (std::size_t i = 0; i < actor.num_parameter_blocks(); ++i)
    p.insert(p.end(), actor.parameters(i).data(), actor.parameters(i).data() + actor.parameters(i).size());
  for (std::size_t i = 0; i < target.num_parameter_blocks(); ++i)
    p.insert(p.end(), target.parameters(i).data(), target.parameters(i).data() + target.parameters(i).size());
  return p;
}
}  // namespace rl2_trainer_test
using namespace rl2_trainer_test;

TEST_CASE("RL²: collection stores whole meta-episodes of N H steps; the counters add up") {
  Rl2 trainer(small_tasks(), tiny(), 3);
  trainer.step();
  const sb::Index T = 2 * 60;
  CHECK(trainer.buffer().size() == 8 + 2);  // one random meta-episode per train task, then 2
  CHECK(trainer.buffer().max_length() == T);
  CHECK(trainer.buffer().steps() == 10 * T);
  CHECK(trainer.env_steps() == 10 * T);
  CHECK(trainer.buffer().observation_dim() == 3);  // the BAMDP observation: (x, y, done flag)
  CHECK(trainer.progress().total_env_steps == T * (8 + 3 * 2));
  CHECK(trainer.last_stats().rl_updates == 2);
  CHECK(trainer.last_stats().finite);
  CHECK(trainer.last_stats().sac.q_loss > 0);
}

TEST_CASE("RL²: the meta-test carries the recurrent state across inner episodes and resets it between meta-episodes") {
  auto c = tiny();
  Rl2 trainer(small_tasks(), c, 4);
  while (!trainer.step()) {
  }
  struct Seen {
    Eigen::VectorXf obs, hidden;
    float action0, action1, reward;
  };
  std::vector<Seen> steps;
  const auto tasks = trainer.task_list(trainer.tasks(), trainer.tasks().eval_tasks());
  sb::Rng rng(5);
  trainer.evaluate(tasks, rng, 2, [&](const Rl2::Step& s) {
    steps.push_back({s.observation->cast<float>(), s.belief->hidden.col(0), float((*s.action)[0]),
                     float((*s.action)[1]), float(s.result->reward)});
  });
  REQUIRE(steps.size() == 2 * 120);
  // Replay the inputs step by step: from h = 0 at each meta-episode's first step only.
  auto& actor = trainer.agent().actor();
  Eigen::MatrixXf reset_at_boundary_hidden;
  for (std::size_t task = 0; task < 2; ++task) {
    auto state = actor.initial_state(1);
    auto reset_state = actor.initial_state(1);
    Eigen::MatrixXf prev_a = Eigen::MatrixXf::Zero(2, 1), prev_r = Eigen::MatrixXf::Zero(1, 1);
    Eigen::MatrixXf reset_prev_a = prev_a, reset_prev_r = prev_r;
    for (std::size_t t = 0; t < 120; ++t) {
      const Seen& s = steps[task * 120 + t];
      const Eigen::MatrixXf o = s.obs;
      actor.act_mean(prev_a, prev_r, o, state);
      CHECK(state.col(0) == s.hidden);
      if (t == 60) {  // a run that (wrongly) resets at the inner boundary
        reset_state.setZero();
        reset_prev_a.setZero();
        reset_prev_r.setZero();
      }
      actor.act_mean(reset_prev_a, reset_prev_r, o, reset_state);
      if (t == 59) CHECK(reset_state.col(0) == s.hidden);
      if (t == 60) CHECK(reset_state.col(0) != s.hidden);
      prev_a << s.action0, s.action1;
      prev_r(0, 0) = s.reward;
      reset_prev_a = prev_a;
      reset_prev_r = prev_r;
    }
  }
  // The second meta-episode's first state is the zero state's step, not the first's last.
  auto fresh = actor.initial_state(1);
  const Eigen::MatrixXf o0 = steps[120].obs;
  actor.act_mean(Eigen::MatrixXf::Zero(2, 1), Eigen::MatrixXf::Zero(1, 1), o0, fresh);
  CHECK(fresh.col(0) == steps[120].hidden);
}

TEST_CASE("RL²: same seed, same bits on 1 or 2 threads; a checkpoint resumes bit-identically; bad settings") {
  const auto tasks = small_tasks();
  const auto c = tiny();
  Rl2 a(tasks, c, 7);
  while (!a.step()) {
  }
  Rl2 b(tasks, c, 7);
  while (!b.step()) {
  }
  CHECK(flat(a) == flat(b));
  auto two = c;
  two.threads = 2;
  Rl2 threaded(tasks, two, 7);
  while (!threaded.step()) {
  }
  CHECK(flat(threaded) == flat(a));
  Rl2 first(tasks, c, 7);
  first.step();
  std::stringstream state;
  {
    sb::OutputArchive out(state);
    out("trainer", first);
  }
  Rl2 resumed(tasks, c, 99);
  {
    sb::InputArchive in(state);
    in("trainer", resumed);
  }
  CHECK(resumed.iteration() == 1);
  CHECK(resumed.buffer().size() == first.buffer().size());
  while (!resumed.step()) {
  }
  CHECK(flat(resumed) == flat(a));
  CHECK(resumed.env_steps() == a.env_steps());
  sb::Rng e1(3), e2(3);
  const auto eval_tasks = a.task_list(tasks, tasks.eval_tasks());
  CHECK(resumed.evaluate(eval_tasks, e1).return_mean == a.evaluate(eval_tasks, e2).return_mean);

  using sb::test::config_error_message;
  using sb::test::contains;
  auto bad = [&](auto edit) {
    return config_error_message([&] {
      auto x = c;
      edit(x);
      Rl2 t(tasks, x, 1);
    });
  };
  CHECK(contains(bad([](Rl2::Config& x) { x.batch_sequences = 0; }), "batch_sequences"));
  CHECK(contains(bad([](Rl2::Config& x) { x.batch_transitions = -1; }), "batch_transitions"));
  CHECK(contains(bad([](Rl2::Config& x) { x.initial_rollouts_per_task = 0; }), "initial_rollouts_per_task"));
  CHECK(contains(bad([](Rl2::Config& x) { x.buffer_capacity = 0; }), "buffer_capacity"));
  CHECK(contains(bad([](Rl2::Config& x) { x.agent.gamma = 2; }), "gamma"));
  CHECK(contains(bad([](Rl2::Config& x) { x.threads = 0; }), "threads"));
}

TEST_CASE("RL² presets: matched takes SimBelief's budget, heads and encoder widths; native is pomdp-baselines'") {
  const auto fast = sb::presets::point_robot::fast();
  const Rl2::Config m = sb::presets::rl2<sb::PointRobotTasks>(fast);
  CHECK(m.agent.actor_optimizer.lr == fast.agent.policy_optimizer.lr);
  CHECK(m.agent.alpha == fast.agent.alpha);
  CHECK(!m.agent.auto_entropy);
  CHECK(m.agent.gamma == fast.agent.gamma);
  CHECK(m.agent.grad_clip_value == fast.agent.grad_clip_value);
  CHECK(m.agent.actor.policy.net.hidden == fast.agent.policy.net.hidden);
  CHECK(m.agent.critic.head.hidden == fast.agent.critic.net.hidden);
  CHECK(m.agent.actor.trunk.hidden_dim == fast.learner.vae.encoder.hidden_dim);
  CHECK(m.agent.actor.trunk.reward_embedding == fast.learner.vae.encoder.reward_embedding);
  CHECK(m.agent.critic.shortcut_embedding == 0 + 8 + 32);
  CHECK(m.iterations == fast.iterations);
  CHECK(m.rl_updates_per_iteration == fast.rl_updates_per_iteration);
  // Equal env steps: the same meta-episodes per train task first and per iteration.
  CHECK(m.initial_rollouts_per_task == fast.initial_rollouts);
  CHECK(m.rollouts_per_iteration == fast.tasks_per_iteration * fast.rollouts_per_task);
  // SimBelief's rows per update (16 x 64 = 1024) as whole meta-episodes of 120 steps: 9.
  CHECK(m.batch_transitions == fast.meta_batch * fast.batch_per_task);
  CHECK(Rl2(small_tasks(), m, 1).batch_sequences() == 9);
  CHECK(Rl2(small_tasks(), tiny(), 1).batch_sequences() == 4);
  const Rl2::Config n = sb::presets::point_robot::rl2_native();
  CHECK(n.agent.auto_entropy);
  CHECK(n.agent.actor_optimizer.lr == doctest::Approx(3e-4));
  CHECK(n.rl_updates_per_iteration == 1000);
  CHECK(n.rollouts_per_iteration == 25);
  CHECK(n.batch_sequences == 32);
  CHECK(n.agent.actor.trunk.action_embedding == 0);
  CHECK(n.wrapper.episodes_per_task == 2);
  // pomdp-baselines' cheetah values (also the walker's), as a template on the Config type.
  const Rl2::Config ch = sb::presets::cheetah_vel_sparse::rl2_native<Rl2::Config>();
  CHECK(ch.agent.actor.trunk.action_embedding == 16);
  CHECK(ch.agent.critic.trunk.reward_embedding == 16);
  CHECK(ch.agent.critic.shortcut_embedding == 16 + 16 + 32);
  CHECK(ch.agent.actor.policy.net.hidden == std::vector<sb::Index>{128, 128, 128});
  CHECK(ch.agent.gamma == 0.99);
  CHECK(ch.rl_updates_per_iteration == 200);
  CHECK(sb::presets::walker_rand_params::rl2_native<Rl2::Config>().agent.gamma == 0.99);
}

// RL²'s belief is only what its recurrent critic and actor learn from the RL loss, so it starts
// slower than the methods with a VAE; 60 iterations of the small setting lift its meta-episode
// return clearly above the random policy's (docs/baselines.md, "RL²").
TEST_CASE("RL² learns Point-Robot-Sparse above a random policy" * doctest::test_suite("learning")) {
  const learning_test::LearningResult r = learning_test::point_robot_learning<Rl2>(
      [](const sb::MetaTrainer<sb::PointRobotTasks>::Config& c) {
        Rl2::Config p = sb::presets::rl2<sb::PointRobotTasks>(c);
        p.iterations = 60;
        p.rl_updates_per_iteration = 50;
        p.batch_transitions = 0;  // 16 whole meta-episodes per update, not the matched 512 rows' 4
        p.batch_sequences = 16;
        return p;
      });
  std::printf("RL2 point robot: eval success %.2f (random policy %.2f), return %.1f (random policy %.1f), %.0f s\n",
              r.trained_success, r.random_success, r.trained_return, r.random_return, r.seconds);
  CHECK(r.trained_return >= r.random_return + 10);
}
