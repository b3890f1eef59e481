// SPDX-License-Identifier: MIT
// core/describe.hpp and the describe() next to every Config: each description names every field of
// its aggregate once (a field left out of a description fails here), enum names are complete and
// unique, and io/config_json_writer.hpp + io/json_config.hpp round-trip non-default configs of the
// default composition, of a double one and of a Panda task set, with the text nlohmann writes.
#include <simbelief/env/panda/kinematic_reach.hpp>
#include <simbelief/io/config_error_path.hpp>
#include <simbelief/io/config_json_writer.hpp>
#include <simbelief/io/json_config.hpp>
#include <simbelief/presets/point_robot.hpp>
#include <simbelief/simbelief.hpp>

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include "support/config_description_check.hpp"

#include <cmath>
#include <cstddef>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace sb = simbelief;

namespace describe_test {
using sb::test::check_description;
using sb::test::field_count;

template <sb::NamedEnum E>
void check_enum_names(const char* type, std::size_t enumerators) {
  INFO(std::string(type));
  const auto names = enum_names(E{});
  CHECK(names.size() == enumerators);
  std::set<std::string> unique;
  std::set<int> values;
  for (const auto& n : names) {
    unique.emplace(n.name);
    values.insert(int(n.value));
    CHECK(sb::enum_name(n.value) == n.name);
  }
  CHECK(unique.size() == names.size());
  CHECK(values.size() == names.size());
}

// ---- compositions ---------------------------------------------------------------------------------
using Trainer = sb::MetaTrainer<sb::PointRobotTasks>;
using DoubleLearner =
    sb::BisimBeliefLearner<sb::GRUd, sb::LatentDynamics<sb::MLPd, sb::MLPd, sb::MLPd>, sb::GaussianMixtureBeliefd>;
using DoubleAgent = sb::SAC<sb::TanhGaussianPolicy<sb::MLPd>, sb::TwinCritic<sb::MLPd>>;
using DoubleTrainer = sb::MetaTrainer<sb::PointRobotTasks, DoubleLearner, DoubleAgent>;

/// The writer of the examples before io/config_json_writer.hpp: nlohmann, the same mapping.
struct NlohmannWriter {
  nlohmann::ordered_json& out;
  template <class T>
  void operator()(const char* key, const T& value) {
    out[key] = json(value);
  }
  template <class T>
  static nlohmann::ordered_json json(const T& value) {
    if constexpr (std::same_as<T, bool> || std::same_as<T, std::string> || std::integral<T>) {
      return value;
    } else if constexpr (std::floating_point<T>) {
      return std::isfinite(value) ? nlohmann::ordered_json(double(value)) : nlohmann::ordered_json(nullptr);
    } else if constexpr (sb::NamedEnum<T>) {
      return std::string(sb::enum_name(value));
    } else if constexpr (sb::io::ConfigVector<T>) {
      nlohmann::ordered_json a = nlohmann::ordered_json::array();
      for (const auto& x : value) a.push_back(json(x));
      return a;
    } else {
      nlohmann::ordered_json o = nlohmann::ordered_json::object();
      NlohmannWriter w{o};
      describe(w, value);
      return o;
    }
  }
};

/// Writes `written` as text, reads it over a default Config and expects the same text back.
template <class Config>
void check_round_trip(const Config& written) {
  const std::string text = sb::io::config_json_text(written);
  CHECK(text == NlohmannWriter::json(written).dump(2));
  Config read{};
  CHECK(sb::io::config_json_text(read) != text);  // so reading it has something to change
  sb::io::read_config_json(nlohmann::ordered_json::parse(text), read, "trainer");
  CHECK(sb::io::config_json_text(read) == text);
}

}  // namespace describe_test

using namespace describe_test;

TEST_CASE("every Config's describe() names each of its fields once") {
  check_description<sb::AdamConfig>("AdamConfig");
  check_description<sb::MLP::Config>("MLP::Config");
  check_description<sb::MLPd::Config>("MLPd::Config");
  check_description<sb::BatchNormMLP::Config>("BatchNormMLP::Config");
  check_description<sb::GRU::Config>("GRU::Config");
  check_description<sb::ContextEncoder<sb::GRU>::Config>("ContextEncoder<GRU>::Config");
  check_description<sb::RewardDecoder::Config>("RewardDecoder::Config");
  check_description<sb::VAE<sb::GRU>::Config>("VAE<GRU>::Config");
  check_description<sb::VAE<sb::GRUd>::Config>("VAE<GRUd>::Config");
  check_description<sb::LatentDynamics<sb::MLP, sb::MLP, sb::BatchNormMLP>::Config>("LatentDynamics::Config");
  check_description<sb::GaussianMixtureBelief::Config>("GaussianMixtureBelief::Config");
  check_description<sb::BisimBeliefLearner<>::Config>("BisimBeliefLearner<>::Config");
  check_description<DoubleLearner::Config>("BisimBeliefLearner<double>::Config");
  check_description<sb::TanhGaussianPolicy<sb::MLP>::Config>("TanhGaussianPolicy<MLP>::Config");
  check_description<sb::TwinCritic<sb::MLP>::Config>("TwinCritic<MLP>::Config");
  check_description<sb::SAC<sb::TanhGaussianPolicy<sb::MLP>, sb::TwinCritic<sb::MLP>>::Config>("SAC<...>::Config");
  check_description<sb::BamdpWrapperConfig>("BamdpWrapperConfig");
  check_description<Trainer::Config>("MetaTrainer<PointRobotTasks>::Config");
  check_description<DoubleTrainer::Config>("MetaTrainer<double>::Config");
  check_description<sb::PointRobotConfig>("PointRobotConfig");
  check_description<sb::PointRobotTasksConfig>("PointRobotTasksConfig");
  check_description<sb::panda::IkConfig>("panda::IkConfig");
  check_description<sb::panda::ActionLawConfig>("panda::ActionLawConfig");
  check_description<sb::panda::KinematicBackendConfig>("panda::KinematicBackendConfig");
  check_description<sb::panda::ReachConfig>("panda::ReachConfig");
  check_description<sb::panda::PushConfig>("panda::PushConfig");
  check_description<sb::panda::PickAndPlaceConfig>("panda::PickAndPlaceConfig");
  check_description<sb::KinematicPandaReachTasks::Config>("KinematicPandaReachTasks::Config");
  check_description<sb::RandomNetworkDistillation::Config>("RandomNetworkDistillation::Config");
  check_description<sb::HyperXBonusConfig>("HyperXBonusConfig");
  check_description<sb::PermutationInvariantEncoder<>::Config>("PermutationInvariantEncoder<>::Config");
  check_description<sb::PearlTrainer<sb::PointRobotTasks>::Config>("PearlTrainer<PointRobotTasks>::Config");
  check_description<sb::RecurrentTrunkConfig>("RecurrentTrunkConfig");
  check_description<sb::RecurrentActor<sb::MLP, sb::GRU>::Config>("RecurrentActor<MLP, GRU>::Config");
  check_description<sb::RecurrentCritic<sb::MLP, sb::GRU>::Config>("RecurrentCritic<MLP, GRU>::Config");
  check_description<sb::RecurrentSAC<sb::MLP, sb::GRU>::Config>("RecurrentSAC<MLP, GRU>::Config");
  check_description<sb::Rl2Trainer<sb::PointRobotTasks>::Config>("Rl2Trainer<PointRobotTasks>::Config");
  check_description<sb::RecurrentBeliefEncoder<>::Config>("RecurrentBeliefEncoder<>::Config");
  check_description<sb::TaskAwarePredictor::Config>("TaskAwarePredictor::Config");
  check_description<sb::MetacureTrainer<sb::PointRobotTasks>::Config>("MetacureTrainer<PointRobotTasks>::Config");
}

TEST_CASE("the field counter counts vectors, strings, enums and nested aggregates as one field each") {
  struct Inner {
    double a = 0;
    std::vector<long> b;
  };
  struct Outer {
    Inner inner;
    std::string name;
    sb::Activation activation = sb::Activation::relu;
    std::vector<double> values{1, 2};
    bool flag = false;
  };
  static_assert(field_count<Inner>() == 2);
  static_assert(field_count<Outer>() == 5);
  static_assert(field_count<sb::AdamConfig>() == 5);
}

TEST_CASE("every config enum names each value once") {
  check_enum_names<sb::Activation>("Activation", 5);
  check_enum_names<sb::InitScheme>("InitScheme", 2);
  check_enum_names<sb::GRUInit>("GRUInit", 2);
  check_enum_names<sb::ProductPrecision>("ProductPrecision", 2);
  check_enum_names<sb::OffsetMode>("OffsetMode", 3);
  check_enum_names<sb::RewardDecoding>("RewardDecoding", 2);
  check_enum_names<sb::BisimLossForm>("BisimLossForm", 2);
  check_enum_names<sb::BisimW2>("BisimW2", 2);
  check_enum_names<sb::BisimPairing>("BisimPairing", 2);
  CHECK(sb::enum_name(sb::OffsetMode(7)) == "?");
}

TEST_CASE("the point-robot presets and a double composition round-trip through JSON text") {
  Trainer::Config fast = sb::presets::point_robot::fast();
  fast.learner.belief.offset = sb::OffsetMode::inside;
  fast.learner.bisim_w2 = sb::BisimW2::diagonal;
  fast.learner.vae.encoder.net.init = sb::GRUInit::torch_default;
  fast.learner.dynamics.inverse.hidden = {7, 5, 3};
  fast.agent.target_entropy = -1.25;
  fast.products = sb::ProductPrecision::bfloat16;
  fast.threads = 2;
  check_round_trip(fast);
  check_round_trip(sb::presets::point_robot::reference());

  DoubleTrainer::Config d;
  d.learner.dynamics.inverse = {.hidden = {9}, .hidden_activation = sb::Activation::tanh, .init = sb::InitScheme::rlkit,
                                .last_layer_init = 3e-3};
  d.learner.vae.decoding = sb::RewardDecoding::past_only;
  d.learner.vae_optimizer.lr = 1.0 / 3.0;
  d.agent.policy.net.hidden = {};
  d.agent.auto_entropy = true;
  d.wrapper.episodes_per_task = 3;
  d.iterations = 12;
  check_round_trip(d);

  sb::KinematicPandaReachTasks::Config reach;
  reach.num_tasks = 30;
  reach.env.goal_in_obs = false;
  reach.env.action.ik.max_iterations = 7;
  reach.backend.position_gain = 0.25;
  check_round_trip(reach);
}

TEST_CASE("the JSON reader rejects what the description does not name, with the key's path") {
  Trainer::Config c = sb::presets::point_robot::fast();
  auto rejects = [&](const char* text, const std::string& message) {
    Trainer::Config copy = c;
    try {
      sb::io::read_config_json(nlohmann::ordered_json::parse(text), copy, "trainer");
      FAIL("accepted " << text);
    } catch (const sb::io::ConfigFileError& e) {
      CHECK(std::string(e.what()) == message);
    }
  };
  rejects(R"({"agent": {"critic_optimizer": {"lrx": 1}}})",
          "trainer.agent.critic_optimizer.lrx: unknown key (valid keys here: beta1, beta2, eps, lr, weight_decay)");
  rejects(R"({"agent": {"critic_optimizer": {"lr": "a"}}})",
          "trainer.agent.critic_optimizer.lr: expected a number (or null for NaN), got \"a\"");
  rejects(R"({"learner": {"belief": {"offset": "middle"}}})",
          "trainer.learner.belief.offset: expected one of none, outside, inside, got \"middle\"");
  rejects(R"({"learner": {"vae": {"decoder": {"hidden": [1, -0.5]}}}})",
          "trainer.learner.vae.decoder.hidden[1]: expected an integer, got -0.5");

  Trainer::Config nan;
  sb::io::read_config_json(nlohmann::ordered_json::parse(R"({"agent": {"target_entropy": null}})"), nan);
  CHECK(std::isnan(nan.agent.target_entropy));
}

TEST_CASE("config_error_path finds the key a ConfigError is about") {
  Trainer::Config c = sb::presets::point_robot::fast();
  c.agent.critic_optimizer.lr = -1;
  CHECK(sb::io::config_error_path("Adam::Config: lr must be finite and > 0, got -1", c, "trainer") ==
        "trainer.agent.critic_optimizer.lr");
  CHECK(sb::io::config_error_path("no colon here", c, "trainer").empty());
}
