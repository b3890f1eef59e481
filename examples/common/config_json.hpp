// SPDX-License-Identifier: MIT
// JSON mapping of the whole MetaTrainer::Config tree (nlohmann-json), shared by the examples.
//
// Every config struct is described once by a describe(visitor, config) overload listing its fields;
// the same description writes JSON (JsonWriter) and reads it strictly (JsonReader): unknown keys,
// wrong types and unknown enum names are rejected with the key's path (e.g.
// "trainer.agent.critic_optimizer.lr"); omitted keys keep the value they had (the preset's). Value
// ranges are the library's own ConfigError checks, run when the trainer is built;
// config_error_path() finds the key such an error is about.
// An environment adds its own part by a describe() overload found by argument-dependent lookup.
#pragma once
#include <simbelief/simbelief.hpp>
#include <simbelief/training/meta_trainer.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <concepts>
#include <cstdint>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace example {
namespace sb = simbelief;
using Json = nlohmann::ordered_json;

/// A config document that does not match the description (unknown key, wrong type, bad name).
class ConfigFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// ---- enum names -----------------------------------------------------------------------------
template <class E>
struct EnumNames;
#define EXAMPLE_ENUM_NAMES(E, ...)                                          \
  template <>                                                               \
  struct EnumNames<E> {                                                     \
    static constexpr std::pair<E, const char*> values[] = {__VA_ARGS__}; \
  };
EXAMPLE_ENUM_NAMES(sb::Activation, {sb::Activation::identity, "identity"}, {sb::Activation::relu, "relu"},
                   {sb::Activation::elu, "elu"}, {sb::Activation::tanh, "tanh"}, {sb::Activation::sigmoid, "sigmoid"})
EXAMPLE_ENUM_NAMES(sb::InitScheme, {sb::InitScheme::torch_default, "torch_default"}, {sb::InitScheme::rlkit, "rlkit"})
EXAMPLE_ENUM_NAMES(sb::GRUInit, {sb::GRUInit::orthogonal, "orthogonal"}, {sb::GRUInit::torch_default, "torch_default"})
EXAMPLE_ENUM_NAMES(sb::ProductPrecision, {sb::ProductPrecision::float32, "float32"},
                   {sb::ProductPrecision::bfloat16, "bfloat16"})
EXAMPLE_ENUM_NAMES(sb::OffsetMode, {sb::OffsetMode::none, "none"}, {sb::OffsetMode::outside, "outside"},
                   {sb::OffsetMode::inside, "inside"})
EXAMPLE_ENUM_NAMES(sb::RewardDecoding, {sb::RewardDecoding::all_positions, "all_positions"},
                   {sb::RewardDecoding::past_only, "past_only"})
EXAMPLE_ENUM_NAMES(sb::BisimLossForm, {sb::BisimLossForm::global_norm, "global_norm"},
                   {sb::BisimLossForm::per_pair, "per_pair"})
EXAMPLE_ENUM_NAMES(sb::BisimW2, {sb::BisimW2::per_dimension, "per_dimension"}, {sb::BisimW2::diagonal, "diagonal"})
EXAMPLE_ENUM_NAMES(sb::BisimPairing, {sb::BisimPairing::task_reversal, "task_reversal"},
                   {sb::BisimPairing::random_derangement, "random_derangement"})
#undef EXAMPLE_ENUM_NAMES

template <class E>
concept NamedEnum = std::is_enum_v<E> && requires { EnumNames<E>::values; };

template <NamedEnum E>
std::string enum_name(E e) {
  for (const auto& [value, name] : EnumNames<E>::values)
    if (value == e) return name;
  return "?";
}

// ---- descriptions: one per config struct ----------------------------------------------------
#define EXAMPLE_DESCRIBE(...) \
  template <class V, class C>  \
    requires std::same_as<std::remove_const_t<C>, __VA_ARGS__>
// clang-format off
EXAMPLE_DESCRIBE(sb::AdamConfig) void describe(V& v, C& c) {
  v("lr", c.lr); v("beta1", c.beta1); v("beta2", c.beta2); v("eps", c.eps); v("weight_decay", c.weight_decay);
}
EXAMPLE_DESCRIBE(sb::MLP::Config) void describe(V& v, C& c) {
  v("hidden", c.hidden); v("hidden_activation", c.hidden_activation); v("output_activation", c.output_activation);
  v("init", c.init); v("last_layer_init", c.last_layer_init);
}
EXAMPLE_DESCRIBE(sb::BatchNormMLP::Config) void describe(V& v, C& c) {
  v("hidden", c.hidden); v("hidden_activation", c.hidden_activation); v("output_activation", c.output_activation);
  v("eps", c.eps);
}
EXAMPLE_DESCRIBE(sb::GRU::Config) void describe(V& v, C& c) { v("init", c.init); }
EXAMPLE_DESCRIBE(sb::ContextEncoder<sb::GRU>::Config) void describe(V& v, C& c) {
  v("net", c.net); v("hidden_dim", c.hidden_dim); v("latent_dim", c.latent_dim);
  v("action_embedding", c.action_embedding); v("state_embedding", c.state_embedding);
  v("reward_embedding", c.reward_embedding);
}
EXAMPLE_DESCRIBE(sb::VAE<sb::GRU>::Decoder::Config) void describe(V& v, C& c) {
  v("state_embedding", c.state_embedding); v("hidden", c.hidden); v("pair_chunk", c.pair_chunk);
}
EXAMPLE_DESCRIBE(sb::VAE<sb::GRU>::Config) void describe(V& v, C& c) {
  v("encoder", c.encoder); v("decoder", c.decoder); v("kl_weight", c.kl_weight); v("decoding", c.decoding);
}
EXAMPLE_DESCRIBE(sb::LatentDynamics<sb::MLP, sb::MLP, sb::BatchNormMLP>::Config) void describe(V& v, C& c) {
  v("reward", c.reward); v("transition", c.transition); v("inverse", c.inverse);
  v("state_encoder_hidden", c.state_encoder_hidden); v("latent_state_dim", c.latent_state_dim);
  v("augmented_embedding", c.augmented_embedding); v("action_embedding", c.action_embedding);
  v("transition_width", c.transition_width); v("layer_norm", c.layer_norm); v("min_std", c.min_std);
  v("max_std", c.max_std); v("inverse_weight", c.inverse_weight);
}
EXAMPLE_DESCRIBE(sb::GaussianMixtureBelief::Config) void describe(V& v, C& c) {
  v("weight_specific", c.weight_specific); v("weight_latent", c.weight_latent); v("offset", c.offset);
  v("offset_hidden", c.offset_hidden); v("min_variance", c.min_variance); v("min_log_variance", c.min_log_variance);
  v("max_log_variance", c.max_log_variance);
}
EXAMPLE_DESCRIBE(sb::BisimBeliefLearner<>::Config) void describe(V& v, C& c) {
  v("vae", c.vae); v("dynamics", c.dynamics); v("belief", c.belief); v("latent_belief_hidden", c.latent_belief_hidden);
  v("latent_logvar_min", c.latent_logvar_min); v("latent_logvar_max", c.latent_logvar_max);
  v("vae_optimizer", c.vae_optimizer); v("latent_belief_optimizer", c.latent_belief_optimizer);
  v("state_encoder_optimizer", c.state_encoder_optimizer); v("decoder_optimizer", c.decoder_optimizer);
  v("inverse_optimizer", c.inverse_optimizer); v("offset_optimizer", c.offset_optimizer);
  v("latent_belief_clip_norm", c.latent_belief_clip_norm); v("state_encoder_clip_norm", c.state_encoder_clip_norm);
  v("bisim_form", c.bisim_form); v("bisim_w2", c.bisim_w2); v("bisim_pairing", c.bisim_pairing);
  v("dynamics_weight", c.dynamics_weight); v("bisim_weight", c.bisim_weight); v("kl_weight", c.kl_weight);
  v("latent_belief", c.latent_belief); v("inverse_dynamics", c.inverse_dynamics); v("offset_kl_loss", c.offset_kl_loss);
  v("train_unused_offset", c.train_unused_offset);
}
EXAMPLE_DESCRIBE(sb::TanhGaussianPolicy<sb::MLP>::Config) void describe(V& v, C& c) { v("net", c.net); }
EXAMPLE_DESCRIBE(sb::TwinCritic<sb::MLP>::Config) void describe(V& v, C& c) { v("net", c.net); }
EXAMPLE_DESCRIBE(sb::SAC<sb::TanhGaussianPolicy<sb::MLP>, sb::TwinCritic<sb::MLP>>::Config) void describe(V& v, C& c) {
  v("policy", c.policy); v("critic", c.critic); v("policy_optimizer", c.policy_optimizer);
  v("critic_optimizer", c.critic_optimizer); v("alpha_optimizer", c.alpha_optimizer); v("gamma", c.gamma);
  v("tau", c.tau); v("alpha", c.alpha); v("auto_entropy", c.auto_entropy);
  v("target_entropy", c.target_entropy);  // null = NaN = -|A|
  v("grad_clip_value", c.grad_clip_value);
}
EXAMPLE_DESCRIBE(sb::BamdpWrapperConfig) void describe(V& v, C& c) {
  v("episodes_per_task", c.episodes_per_task); v("fix_inner_boundary", c.fix_inner_boundary);
}
EXAMPLE_DESCRIBE(sb::PointRobotConfig) void describe(V& v, C& c) {
  v("sparse", c.sparse); v("goal_radius", c.goal_radius); v("episode_length", c.episode_length);
  v("action_bound", c.action_bound); v("start_x_low", c.start_x_low); v("start_x_high", c.start_x_high);
  v("start_y_low", c.start_y_low); v("start_y_high", c.start_y_high);
}
EXAMPLE_DESCRIBE(sb::PointRobotTasksConfig) void describe(V& v, C& c) {
  v("num_tasks", c.num_tasks); v("num_train", c.num_train); v("num_eval", c.num_eval);
  v("goal_semicircle_radius", c.goal_semicircle_radius); v("env", c.env);
}
#undef EXAMPLE_DESCRIBE

/// MetaTrainer<Tasks>::Config for any task family (the same fields for every environment).
template <class V, class C>
  requires requires(C& c) { c.learner; c.agent; c.wrapper; c.rl_updates_per_iteration; }
void describe(V& v, C& c) {
  v("learner", c.learner); v("agent", c.agent); v("wrapper", c.wrapper); v("iterations", c.iterations);
  v("initial_rollouts", c.initial_rollouts); v("tasks_per_iteration", c.tasks_per_iteration);
  v("rollouts_per_task", c.rollouts_per_task); v("rl_updates_per_iteration", c.rl_updates_per_iteration);
  v("vae_updates_per_iteration", c.vae_updates_per_iteration); v("meta_batch", c.meta_batch);
  v("batch_per_task", c.batch_per_task); v("vae_sequences_per_task", c.vae_sequences_per_task);
  v("policy_buffer_capacity", c.policy_buffer_capacity); v("vae_buffer_capacity", c.vae_buffer_capacity);
  v("threads", c.threads); v("parallel_latent_min_rows", c.parallel_latent_min_rows);
  v("fix_reset_after_encode", c.fix_reset_after_encode); v("fix_warmup_actions", c.fix_warmup_actions);
  v("fix_eval_prior", c.fix_eval_prior); v("sac_lr_decay_start", c.sac_lr_decay_start);
  v("sac_lr_final_scale", c.sac_lr_final_scale); v("products", c.products);
}
// clang-format on

template <class V, class T>
concept Described = requires(V& v, T& t) { describe(v, t); };

// ---- writing ----------------------------------------------------------------------------------
/// Writes a described value to JSON (doubles round-trip exactly; NaN is written as null).
class JsonWriter {
 public:
  explicit JsonWriter(Json& out) : out_(out) {
    if (!out_.is_object()) out_ = Json::object();
  }
  template <class T>
  void operator()(const char* key, const T& value) {
    out_[key] = to_json_value(value);
  }
  template <class T>
  static Json to_json_value(const T& value) {
    if constexpr (std::same_as<T, bool> || std::same_as<T, std::string> || std::integral<T>) {
      return Json(value);
    } else if constexpr (std::floating_point<T>) {
      return std::isfinite(value) ? Json(double(value)) : Json(nullptr);
    } else if constexpr (NamedEnum<T>) {
      return Json(enum_name(value));
    } else if constexpr (std::same_as<T, std::vector<sb::Index>> || std::same_as<T, std::vector<double>>) {
      Json a = Json::array();
      for (const auto& x : value) a.push_back(to_json_value(x));
      return a;
    } else {
      static_assert(Described<JsonWriter, const T>, "no describe() for this config type");
      Json child = Json::object();
      JsonWriter w(child);
      describe(w, value);
      return child;
    }
  }

 private:
  Json& out_;
};

template <class T>
Json to_json(const T& value) {
  return JsonWriter::to_json_value(value);
}

// ---- reading ----------------------------------------------------------------------------------
/// Reads a described value from a JSON object strictly; omitted keys keep their current value.
class JsonReader {
 public:
  JsonReader(const Json& in, std::string path) : in_(in), path_(std::move(path)) {
    if (!in_.is_object()) fail(path_, "expected an object", in_);
  }
  template <class T>
  void operator()(const char* key, T& value) {
    seen_.insert(key);
    if (in_.contains(key)) read(in_.at(key), join(path_, key), value);
  }
  /// Rejects the keys no description asked for.
  void finish() const {
    for (auto it = in_.begin(); it != in_.end(); ++it)
      if (!seen_.count(it.key()))
        throw ConfigFileError(join(path_, it.key()) + ": unknown key (valid keys here: " + known() + ")");
  }
  /// Marks a key as handled elsewhere (so finish() accepts it).
  void accept(const std::string& key) { seen_.insert(key); }
  const Json& json() const { return in_; }
  const std::string& path() const { return path_; }

  template <class T>
  static void read(const Json& j, const std::string& path, T& value) {
    if constexpr (std::same_as<T, bool>) {
      if (!j.is_boolean()) fail(path, "expected true or false", j);
      value = j.get<bool>();
    } else if constexpr (std::same_as<T, std::string>) {
      if (!j.is_string()) fail(path, "expected a string", j);
      value = j.get<std::string>();
    } else if constexpr (std::integral<T>) {
      if (!j.is_number_integer()) fail(path, "expected an integer", j);
      if constexpr (std::is_unsigned_v<T>) {
        if (j.is_number_unsigned()) value = j.get<T>();
        else if (j.get<std::int64_t>() < 0) fail(path, "expected a non-negative integer", j);
        else value = T(j.get<std::int64_t>());
      } else {
        if (j.is_number_unsigned() && j.get<std::uint64_t>() > std::uint64_t(std::numeric_limits<T>::max()))
          fail(path, "integer out of range", j);
        value = T(j.get<std::int64_t>());
      }
    } else if constexpr (std::floating_point<T>) {
      if (j.is_null()) {
        value = std::numeric_limits<T>::quiet_NaN();
      } else {
        if (!j.is_number()) fail(path, "expected a number (or null for NaN)", j);
        value = T(j.get<double>());
      }
    } else if constexpr (NamedEnum<T>) {
      if (j.is_string())
        for (const auto& [e, name] : EnumNames<T>::values)
          if (j.get<std::string>() == name) {
            value = e;
            return;
          }
      std::string names;
      for (const auto& [e, name] : EnumNames<T>::values) names += (names.empty() ? "" : ", ") + std::string(name);
      fail(path, "expected one of " + names, j);
    } else if constexpr (std::same_as<T, std::vector<sb::Index>> || std::same_as<T, std::vector<double>>) {
      if (!j.is_array()) fail(path, "expected an array", j);
      T out;
      for (std::size_t i = 0; i < j.size(); ++i) {
        typename T::value_type x{};
        read(j[i], path + "[" + std::to_string(i) + "]", x);
        out.push_back(x);
      }
      value = std::move(out);
    } else {
      static_assert(Described<JsonReader, T>, "no describe() for this config type");
      JsonReader r(j, path);
      describe(r, value);
      r.finish();
    }
  }

  [[noreturn]] static void fail(const std::string& path, const std::string& what, const Json& got) {
    throw ConfigFileError(path + ": " + what + ", got " + got.dump());
  }

 private:
  static std::string join(const std::string& path, const std::string& key) { return path.empty() ? key : path + "." + key; }
  std::string known() const {
    std::string s;
    for (const auto& k : seen_) s += (s.empty() ? "" : ", ") + k;
    return s;
  }
  const Json& in_;
  std::string path_;
  std::set<std::string> seen_;
};

/// Reads `j` over `value` (strict; omitted keys keep value's fields). `path` prefixes messages.
template <class T>
void from_json(const Json& j, T& value, const std::string& path = "") {
  JsonReader::read(j, path, value);
}

// ---- locating a ConfigError -------------------------------------------------------------------
/// Every leaf of a described value as (path, value printed as the library's ConfigError does).
class LeafLister {
 public:
  explicit LeafLister(std::string path) : path_(std::move(path)) {}
  template <class T>
  void operator()(const char* key, const T& value) {
    const std::string p = path_.empty() ? key : path_ + "." + key;
    if constexpr (Described<LeafLister, const T>) {
      LeafLister child(p);
      describe(child, value);
      leaves.insert(leaves.end(), child.leaves.begin(), child.leaves.end());
    } else if constexpr (std::same_as<T, bool> || std::integral<T> || std::floating_point<T>) {
      std::ostringstream os;
      os << value;
      leaves.emplace_back(p, os.str());
    } else {
      leaves.emplace_back(p, "");
    }
  }
  std::vector<std::pair<std::string, std::string>> leaves;

 private:
  std::string path_;
};

/// For a ConfigError message "<Class>: <field> <requirement>, got <value>", the config keys under
/// `root` named <field> whose value prints as <value> (usually exactly one), comma-separated.
template <class T>
std::string config_error_path(const std::string& message, const T& config, const std::string& root) {
  const auto colon = message.find(": ");
  if (colon == std::string::npos) return "";
  const auto field_end = message.find(' ', colon + 2);
  const std::string field = message.substr(colon + 2, field_end - colon - 2);
  const auto got = message.rfind(", got ");
  const std::string value = got == std::string::npos ? "" : message.substr(got + 6);
  LeafLister lister(root);
  describe(lister, config);
  std::string paths, by_name;
  for (const auto& [path, text] : lister.leaves) {
    const auto dot = path.rfind('.');
    if (path.substr(dot == std::string::npos ? 0 : dot + 1) != field) continue;
    by_name += (by_name.empty() ? "" : ", ") + path;
    if (text == value) paths += (paths.empty() ? "" : ", ") + path;
  }
  return paths.empty() ? by_name : paths;
}

}  // namespace example
