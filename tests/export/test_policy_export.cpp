// SPDX-License-Identifier: MIT
// The exported policies (generated at build time by generate_policies from the same seeded
// trainers) against the library: closed-loop meta-episodes on eval tasks, every action bitwise equal.
#include "policy_fixture.hpp"

#include <simbelief/export/policy_export.hpp>

#include "policy_offset_inside.hpp"
#include "policy_offset_outside_latent_off.hpp"
#include "policy_reference_encoder.hpp"

#include <doctest/doctest.h>

#include <cstring>
#include <set>
#include <sstream>

namespace {
namespace sb = simbelief;
using export_fixture::Trainer;

bool same_bits(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(double) * std::size_t(a.size())) == 0;
}

// Runs trainer.evaluate (the library's deterministic actions) and the exported policy `P` in closed
// loop on the same tasks and start states; returns the number of steps compared.
template <class P>
sb::Index check_variant(const std::string& variant) {
  Trainer trainer = export_fixture::trained(variant);
  const auto& tasks = trainer.tasks();
  const auto eval = trainer.task_list(tasks, tasks.eval_tasks());
  REQUIRE(eval.size() >= 2);
  export_fixture::ActionLog& log = tasks.log();
  log.actions.clear();
  sb::Rng library_rng{77};
  trainer.evaluate(eval, library_rng);

  sb::Rng export_rng{77};
  typename P::State state;
  const sb::Index T = P::meta_episode_steps;
  REQUIRE(sb::Index(log.actions.size()) == T * sb::Index(eval.size()));
  sb::Index compared = 0;
  std::set<double> distinct;
  for (std::size_t k = 0; k < eval.size(); ++k) {
    sb::BamdpWrapper<sb::PointRobot> env(tasks.inner().make_environment(), trainer.config().wrapper);
    env.set_task(eval[k]);
    Eigen::VectorXd obs = env.reset(export_rng);
    P::reset(state);  // the same State object serves every meta-episode
    float o[P::obs_dim], a[P::action_dim], next[P::obs_dim];
    for (sb::Index t = 0; t < T; ++t) {
      for (int i = 0; i < P::obs_dim; ++i) o[i] = float(obs[i]);
      P::act(state, o, a);
      Eigen::VectorXd action(P::action_dim);
      for (int i = 0; i < P::action_dim; ++i) action[i] = double(a[i]);
      const Eigen::VectorXd& library_action = log.actions[std::size_t(sb::Index(k) * T + t)];
      const bool equal = same_bits(env.map_action(action), library_action);
      if (!equal) {
        INFO(variant << ": task " << k << " step " << t << " exported " << env.map_action(action).transpose()
                     << " library " << library_action.transpose());
        REQUIRE(equal);
      }
      distinct.insert(library_action[0]);
      const sb::StepResult r = env.step(action);
      for (int i = 0; i < P::obs_dim; ++i) next[i] = float(env.observation()[i]);
      P::step(state, a, next, float(r.reward));
      obs = env.acting_observation();
      ++compared;
    }
  }
  CHECK(distinct.size() > 10);  // the policy does adapt (not a constant action)
  return compared;
}
// The generated namespaces behind one interface for check_variant.
#define EXPORTED_POLICY(Alias, ns)                                                               \
  struct Alias {                                                                                 \
    using State = ns::State;                                                                     \
    static constexpr int obs_dim = ns::obs_dim, action_dim = ns::action_dim;                     \
    static constexpr long long meta_episode_steps = ns::meta_episode_steps;                      \
    static void reset(State& s) { ns::reset(s); }                                                \
    static void act(const State& s, const float* o, float* a) { ns::act(s, o, a); }              \
    static void step(State& s, const float* a, const float* o, float r) { ns::step(s, a, o, r); } \
  };
EXPORTED_POLICY(Ref, policy_reference_encoder)
EXPORTED_POLICY(Inside, policy_offset_inside)
EXPORTED_POLICY(Outside, policy_offset_outside_latent_off)
#undef EXPORTED_POLICY
}  // namespace

TEST_CASE("exported policy reproduces the library's deterministic actions bitwise") {
  SUBCASE("reference-sized encoder, no offset, reference quirks") { CHECK(check_variant<Ref>("policy_reference_encoder") > 0); }
  SUBCASE("offset inside, B4 and B8 fixes, unequal weights") { CHECK(check_variant<Inside>("policy_offset_inside") > 0); }
  SUBCASE("offset outside, latent belief off, N = 3") {
    CHECK(check_variant<Outside>("policy_offset_outside_latent_off") > 0);
  }
  static_assert(policy_offset_inside::offset_mode == 2 && policy_offset_inside::eval_prior_from_latent);
  static_assert(!policy_offset_outside_latent_off::has_latent_belief && policy_offset_outside_latent_off::offset_mode == 1);
}

TEST_CASE("write_policy_header: errors and literals") {
  Trainer trainer = export_fixture::trained("policy_offset_inside");
  std::ostringstream out;
  CHECK_THROWS_WITH_AS(sb::write_policy_header(out, trainer, "not a name"),
                       "write_policy_header: name 'not a name' is not a C++ identifier", sb::ConfigError);
  sb::write_policy_header(out, trainer, "p");
  const std::string text = out.str();
  CHECK(text.find("namespace p {") != std::string::npos);
  CHECK(text.find("#include <Eigen") == std::string::npos);  // standard library only
  CHECK(text.find("#include <simbelief") == std::string::npos);
  // Every weight round-trips: the first literal of the GRU block is the first GRU parameter.
  const std::size_t at = text.find("gru_p[");
  REQUIRE(at != std::string::npos);
  const std::size_t lit = text.find("\n    ", at) + 5;
  const float parsed = std::strtof(text.c_str() + lit, nullptr);
  CHECK(parsed == trainer.learner().encoder().net().parameters()[0]);
  CHECK(sb::detail::exact_literal(0.1f) == "0x1.99999ap-4f");
}
