// SPDX-License-Identifier: MIT
// Shared driver of the per-environment SimBelief examples: flags, JSON configs (--config,
// --dump-config), training with progress lines, checkpoints and exact resume, belief/trajectory
// dumps, evaluation-only runs, and the output files (config.json, eval.csv, metrics.jsonl,
// summary.json, dumps/). An example supplies only an Example<Tasks, Env>: its presets, its task
// family, its OOD task sets and the environment-specific part of the config (a struct with a
// describe() overload, see config_json.hpp). See docs/workflow.md.
#pragma once
#include "cli.hpp"
#include "config_json.hpp"

#include <simbelief/presets/hyperx.hpp>
#include <simbelief/presets/metacure.hpp>
#include <simbelief/presets/pearl.hpp>
#include <simbelief/presets/rl2.hpp>
#include <simbelief/simbelief.hpp>
#include <simbelief/training/meta_run.hpp>
#include <simbelief/training/meta_trainer.hpp>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>


namespace example {
namespace sb = simbelief;
namespace fs = std::filesystem;

/// The run-level part of a config ("run" in config.json).
struct RunConfig {
  std::string algorithm = "simbelief";  ///< simbelief, or a baseline (algorithms())
  std::string preset = "fast";
  std::uint64_t seed = 1;
  long eval_every = -1;          ///< -1: the preset's
  std::string ablation = "none";
  long checkpoint_every = 0;     ///< 0: no checkpoints
  bool dump_beliefs = false;     ///< per-step trajectories and beliefs at every evaluation (dumps/)
};
template <class V, class C>
  requires std::same_as<std::remove_const_t<C>, RunConfig>
void describe(V& v, C& c) {
  v("algorithm", c.algorithm);
  v("preset", c.preset);
  v("seed", c.seed);
  v("eval_every", c.eval_every);
  v("ablation", c.ablation);
  v("checkpoint_every", c.checkpoint_every);
  v("dump_beliefs", c.dump_beliefs);
}

/// The methods an example trains (docs/baselines.md): SimBelief and the baselines built so far.
inline const std::vector<std::string>& algorithms() {
  static const std::vector<std::string> known{"simbelief", "varibad", "hyperx", "pearl", "rl2", "metacure"};
  return known;
}

/// summary.json's "variant" of an algorithm under a preset: the off-policy (SAC) form, for a
/// baseline also whether its preset is SimBelief's with the baseline's learner (matched) or the
/// baseline's own values (native).
inline std::string algorithm_variant(const std::string& algorithm, const std::string& preset) {
  if (algorithm == "simbelief") return "sac";
  // PEARL runs on the library's SAC (twin target critics), not its own SAC-v1 with a V network.
  // RL² runs recurrent SAC (its own actor and critic RNNs over whole meta-episodes).
  // MetaCURE runs two of the library's SACs (exploration and exploitation) with a recurrent encoder.
  const std::string form = algorithm == "pearl" ? "shared-sac"
                           : algorithm == "rl2" ? "recurrent-sac"
                           : algorithm == "metacure" ? "shared-sac-gru"
                                                     : "sac";
  return form + (preset == "native" ? "-native" : "-matched");
}

/// The name printed at the start of a run.
inline std::string algorithm_title(const std::string& algorithm) {
  if (algorithm == "varibad") return "VariBAD (off-policy)";
  if (algorithm == "hyperx") return "HyperX (off-policy)";
  if (algorithm == "pearl") return "PEARL";
  if (algorithm == "rl2") return "RL2 (recurrent SAC)";
  if (algorithm == "metacure") return "MetaCURE";
  return "SimBelief";
}

inline const std::vector<std::string>& ablations() {
  static const std::vector<std::string> known{"none", "latent-off", "inverse-off", "no-offset", "offset-outside",
                                              "offset-inside"};
  return known;
}

/// Applies an --ablation to a learner config (idempotent: it sets fields to fixed values); a
/// HyperX learner's ablations apply to its belief learner.
template <class LearnerConfig>
void apply_ablation(const std::string& ablation, LearnerConfig& learner) {
  auto& c = [&learner]() -> auto& {
    if constexpr (requires { learner.base.latent_belief; }) return learner.base;
    else return learner;
  }();
  if (ablation == "latent-off") c.latent_belief = false;
  else if (ablation == "inverse-off") c.inverse_dynamics = false;
  else if (ablation == "no-offset") c.belief.offset = sb::OffsetMode::none;
  else if (ablation == "offset-outside") c.belief.offset = sb::OffsetMode::outside;
  else if (ablation == "offset-inside") c.belief.offset = sb::OffsetMode::inside;
}

/// What an example supplies. Env is the environment-specific part of the config ("tasks" in
/// config.json); it needs a describe() overload (found by argument-dependent lookup).
template <class TasksT, class EnvT>
struct Example {
  using Tasks = TasksT;
  using Env = EnvT;
  using Trainer = sb::MetaTrainer<Tasks>;  ///< SimBelief's and VariBAD's (the default composition)
  using TrainerConfig = typename Trainer::Config;
  using HyperXTrainer = sb::HyperXTrainer<Tasks>;
  using PearlTrainer = sb::PearlTrainer<Tasks>;
  using Rl2Trainer = sb::Rl2Trainer<Tasks>;
  using MetacureTrainer = sb::MetacureTrainer<Tasks>;
  using OodSets = std::vector<std::pair<std::string, Tasks>>;

  std::string program;      ///< e.g. "point_robot_sparse" (messages, usage)
  std::string environment;  ///< e.g. "PointRobotSparse" (config.json's "environment", checked on load)
  std::string default_out;  ///< --out when not given
  std::vector<std::pair<std::string, std::function<TrainerConfig()>>> presets;  ///< the first is the default
  /// A baseline's own values for this suite ("--preset native"), by algorithm (e.g. "varibad");
  /// the other presets give a baseline SimBelief's values with the baseline's learner (matched).
  std::vector<std::pair<std::string, std::function<TrainerConfig()>>> native_presets;
  /// HyperX's bonus settings on this suite; empty: HyperXBonusConfig's defaults (its point-robot values).
  std::function<sb::HyperXBonusConfig()> hyperx_bonus;
  /// PEARL's own values for this suite ("--algorithm pearl --preset native"); empty: none yet.
  std::function<typename PearlTrainer::Config()> pearl_native;
  /// What PEARL's configs set for this suite on top of the matched conversion (e.g. the walker's o' in
  /// the context); empty: nothing.
  std::function<void(typename PearlTrainer::Config&)> pearl_suite;
  /// RL²'s own values for this suite ("--algorithm rl2 --preset native"); empty: none yet.
  std::function<typename Rl2Trainer::Config()> rl2_native;
  /// MetaCURE's own values for this suite ("--algorithm metacure --preset native"); empty: none yet.
  std::function<typename MetacureTrainer::Config()> metacure_native;
  /// Suite settings applied to MetaCURE's matched presets (e.g. the walker's transition predictors).
  std::function<void(typename MetacureTrainer::Config&)> metacure_suite;
  std::function<long(const std::string& preset)> default_eval_every;
  Env env{};                ///< the default environment part
  /// Environment flags (e.g. "--ood-radius"), each repeatable; apply(flag, all values, env) sets
  /// them (they replace the file's values) and throws std::invalid_argument for a bad value.
  std::vector<std::string> env_flags;
  std::string env_usage;
  std::function<void(const std::string&, const std::vector<std::string>&, Env&)> apply_env_flag;
  std::function<Tasks(const Env&, sb::Rng&)> make_tasks;   ///< the task set and split from the seed's stream
  std::function<OodSets(const Env&, const Tasks&)> make_ood;
  /// The task's parameters for the dumps (default: the entries of an Eigen vector task).
  std::function<std::vector<double>(const typename Tasks::Task&)> task_parameters;
};

using sb::run_checkpoint_path;

/// A checkpoint file, or a run folder holding checkpoints/latest.ckpt.
inline fs::path resolve_checkpoint(const std::string& path) {
  return fs::is_directory(path) ? run_checkpoint_path(path) : fs::path(path);
}

/// An error that is not about the flags' syntax: the message only, exit status 2.
[[noreturn]] inline void die(const std::string& program, const std::string& message) {
  std::cerr << program << ": " << message << "\n";
  std::exit(2);
}

/// The effective configuration of a run: what config.json holds.
template <class Ex, class TrainerT>
struct Effective {
  RunConfig run;
  typename Ex::Env env;
  typename TrainerT::Config trainer;
};

template <class Ex, class TrainerT>
Json config_document(const Ex& ex, const Effective<Ex, TrainerT>& e) {
  Json j = Json::object();
  j["format"] = "simbelief-config/1";
  j["environment"] = ex.environment;
  j["run"] = to_json(e.run);
  j["tasks"] = to_json(e.env);
  j["trainer"] = to_json(e.trainer);
  return j;
}

/// The default composition's config of `algorithm` under preset `name`: SimBelief's preset, turned
/// into VariBAD's learner for VariBAD and HyperX (matched), or VariBAD's own values for "native".
template <class Ex>
typename Ex::TrainerConfig default_composition_config(const Ex& ex, const std::string& name,
                                                      const std::string& algorithm) {
  if (!listed(algorithm, algorithms()))
    throw ConfigFileError("run.algorithm: unknown algorithm \"" + algorithm + "\" (" + joined(algorithms(), "|") + ")");
  if (name == "native") {
    if (algorithm == "simbelief")
      throw ConfigFileError("run.preset: \"native\" is a baseline's own values (with a baseline's run.algorithm); "
                            "SimBelief's presets are its own");
    const std::string base = algorithm == "hyperx" ? "varibad" : algorithm;  // HyperX: VariBAD's values + bonuses
    for (const auto& [a, make] : ex.native_presets)
      if (a == base) return make();
    throw ConfigFileError("run.preset: " + ex.environment + " has no native preset for " + algorithm + " yet");
  }
  for (const auto& [n, make] : ex.presets)
    if (n == name) return algorithm == "varibad" || algorithm == "hyperx" ? sb::presets::varibad(make()) : make();
  throw ConfigFileError("run.preset: unknown preset \"" + name + "\"");
}

/// The trainer config of `algorithm` under preset `name` for the trainer type that runs it.
template <class TrainerT, class Ex>
typename TrainerT::Config preset_config(const Ex& ex, const std::string& name, const std::string& algorithm) {
  if constexpr (std::same_as<TrainerT, typename Ex::PearlTrainer>) {
    if (name == "native") {
      if (!ex.pearl_native)
        throw ConfigFileError("run.preset: " + ex.environment + " has no native preset for pearl yet");
      return ex.pearl_native();
    }
    typename Ex::PearlTrainer::Config c =
        sb::presets::pearl<typename Ex::Tasks>(default_composition_config(ex, name, algorithm));
    if (ex.pearl_suite) ex.pearl_suite(c);
    return c;
  } else if constexpr (std::same_as<TrainerT, typename Ex::Rl2Trainer>) {
    if (name == "native") {
      if (!ex.rl2_native) throw ConfigFileError("run.preset: " + ex.environment + " has no native preset for rl2 yet");
      return ex.rl2_native();
    }
    return sb::presets::rl2<typename Ex::Tasks>(default_composition_config(ex, name, algorithm));
  } else if constexpr (std::same_as<TrainerT, typename Ex::MetacureTrainer>) {
    if (name == "native") {
      if (!ex.metacure_native)
        throw ConfigFileError("run.preset: " + ex.environment + " has no native preset for metacure yet");
      return ex.metacure_native();
    }
    typename Ex::MetacureTrainer::Config c =
        sb::presets::metacure<typename Ex::Tasks>(default_composition_config(ex, name, algorithm));
    if (ex.metacure_suite) ex.metacure_suite(c);
    return c;
  } else if constexpr (std::same_as<TrainerT, typename Ex::HyperXTrainer>) {
    return sb::presets::hyperx<typename Ex::Tasks>(default_composition_config(ex, name, algorithm),
                                                  ex.hyperx_bonus ? ex.hyperx_bonus() : sb::HyperXBonusConfig{});
  } else {
    return default_composition_config(ex, name, algorithm);
  }
}

/// Preset (flag, else the document's, else the example's first), then the document's values, then
/// the flags. `what` names the document in messages.
template <class TrainerT, class Ex>
Effective<Ex, TrainerT> effective_config(const Ex& ex, const Cli& cli, const Json* doc, const std::string& what) {
  Effective<Ex, TrainerT> e;
  e.env = ex.env;
  e.run.preset = ex.presets.front().first;
  try {
    if (doc) {
      if (!doc->is_object()) throw ConfigFileError("expected a JSON object at the top level");
      JsonReader top(*doc, "");
      std::string format = "simbelief-config/1", environment = ex.environment;
      top("format", format);
      if (format != "simbelief-config/1") throw ConfigFileError("format: unsupported \"" + format + "\" (simbelief-config/1)");
      top("environment", environment);
      if (environment != ex.environment)
        throw ConfigFileError("environment: \"" + environment + "\" is not this program's (\"" + ex.environment + "\")");
      top("run", e.run);
      if (cli.preset) e.run.preset = *cli.preset;
      if (cli.algorithm) e.run.algorithm = *cli.algorithm;
      e.trainer = preset_config<TrainerT>(ex, e.run.preset, e.run.algorithm);
      top("tasks", e.env);
      top("trainer", e.trainer);
      top.finish();
    } else {
      if (cli.preset) e.run.preset = *cli.preset;
      if (cli.algorithm) e.run.algorithm = *cli.algorithm;
      e.trainer = preset_config<TrainerT>(ex, e.run.preset, e.run.algorithm);
    }
    if (!listed(e.run.ablation, ablations())) throw ConfigFileError("run.ablation: unknown ablation \"" + e.run.ablation + "\"");
  } catch (const ConfigFileError& err) {
    die(ex.program, "invalid config " + what + ": " + err.what());
  } catch (const Json::exception& err) {
    die(ex.program, "invalid config " + what + ": " + err.what());
  }
  if (cli.seed) e.run.seed = *cli.seed;
  if (cli.eval_every) e.run.eval_every = *cli.eval_every;
  if (cli.ablation) e.run.ablation = *cli.ablation;
  if (cli.checkpoint_every) e.run.checkpoint_every = *cli.checkpoint_every;
  if (cli.dump_beliefs) e.run.dump_beliefs = true;
  if (cli.iterations) e.trainer.iterations = *cli.iterations;
  if (cli.rl_updates) e.trainer.rl_updates_per_iteration = *cli.rl_updates;
  if (cli.vae_updates) {
    if constexpr (requires { e.trainer.vae_updates_per_iteration; })
      e.trainer.vae_updates_per_iteration = *cli.vae_updates;
    else
      die(ex.program, "--vae-updates: " + algorithm_title(e.run.algorithm) + " has no VAE");
  }
  if (cli.threads) e.trainer.threads = *cli.threads;
  else if (!doc) e.trainer.threads = 2;
  if (cli.products)
    e.trainer.products = *cli.products == "bfloat16" ? sb::ProductPrecision::bfloat16 : sb::ProductPrecision::float32;
  for (const auto& [flag, values] : cli.env_values) {
    try {
      ex.apply_env_flag(flag, values, e.env);
    } catch (const std::exception& err) {
      fail(ex.program, err.what(), ex.env_usage);
    }
  }
  if (e.run.eval_every < 0) e.run.eval_every = ex.default_eval_every(e.run.preset);
  if (e.run.eval_every < 1) die(ex.program, "invalid config " + what + ": run.eval_every must be >= 1, got " + std::to_string(e.run.eval_every));
  if (e.run.checkpoint_every < 0)
    die(ex.program, "invalid config " + what + ": run.checkpoint_every must be >= 0, got " + std::to_string(e.run.checkpoint_every));
  if constexpr (requires { e.trainer.learner; }) {
    apply_ablation(e.run.ablation, e.trainer.learner);
  } else {
    if (e.run.ablation != "none")
      die(ex.program, "invalid config " + what + ": run.ablation: \"" + e.run.ablation +
                          "\" is an ablation of SimBelief's belief learner; " + algorithm_title(e.run.algorithm) +
                          " has none");
  }
  return e;
}

inline Json read_json_file(const std::string& program, const std::string& path) {
  std::ifstream in(path);
  if (!in) die(program, "cannot read config file '" + path + "'");
  try {
    return Json::parse(in);
  } catch (const Json::exception& e) {
    die(program, "config file '" + path + "' is not valid JSON: " + e.what());
  }
}

/// A checkpoint copied from another run is not resumed: its config must be the folder's config.json,
/// apart from what a resume may change (trainer.threads, run.checkpoint_every).
inline void require_same_run(const std::string& program, const fs::path& ckpt, Json stored, const fs::path& config_json) {
  if (!fs::exists(config_json)) return;
  Json folder;
  try {
    folder = Json::parse(sb::read_file(config_json));
  } catch (const std::exception& e) {
    die(program, "cannot resume: " + config_json.string() + " is not valid JSON: " + e.what());
  }
  for (Json* j : {&stored, &folder}) {
    if (j->contains("trainer") && (*j)["trainer"].is_object()) (*j)["trainer"].erase("threads");
    if (j->contains("run") && (*j)["run"].is_object()) (*j)["run"].erase("checkpoint_every");
  }
  if (stored != folder)
    die(program, "cannot resume: " + ckpt.string() + " was not written by the run whose config.json is " +
                     config_json.string() + " (a checkpoint copied from another run?)");
}

template <class TrainerT, class Ex>
int run_program(const Ex& ex, const Cli& cli);

/// The whole program of an example: the flags, then the run with the trainer of the algorithm
/// (--algorithm, else the document's run.algorithm, else SimBelief).
template <class Ex>
int main(int argc, char** argv, const Ex& ex) {
  const Cli cli = parse_cli(argc, argv, ex);
  std::string algorithm = "simbelief";
  if (cli.algorithm) {
    algorithm = *cli.algorithm;
  } else if (!cli.resume.empty() || !cli.eval_only.empty() || !cli.config_file.empty()) {
    // The document decides; run_program reads and checks it again.
    try {
      Json doc;
      if (!cli.config_file.empty() && cli.resume.empty() && cli.eval_only.empty()) {
        doc = read_json_file(ex.program, cli.config_file);
      } else {
        const fs::path ckpt = !cli.resume.empty() ? run_checkpoint_path(cli.resume) : resolve_checkpoint(cli.eval_only);
        sb::CheckpointReader reader(ckpt);
        if (reader.contains("config")) doc = Json::parse(reader.text("config"));
      }
      if (doc.is_object() && doc.contains("run") && doc["run"].is_object() && doc["run"].contains("algorithm") &&
          doc["run"]["algorithm"].is_string())
        algorithm = doc["run"]["algorithm"].template get<std::string>();
    } catch (const std::exception&) {
      // run_program reports an unreadable document with its own message.
    }
  }
  if (algorithm == "hyperx") return run_program<typename Ex::HyperXTrainer>(ex, cli);
  if (algorithm == "pearl") return run_program<typename Ex::PearlTrainer>(ex, cli);
  if (algorithm == "rl2") return run_program<typename Ex::Rl2Trainer>(ex, cli);
  if (algorithm == "metacure") return run_program<typename Ex::MetacureTrainer>(ex, cli);
  return run_program<typename Ex::Trainer>(ex, cli);
}

/// The program for one trainer type.
template <class TrainerT, class Ex>
int run_program(const Ex& ex, const Cli& cli) {
  const std::string& program = ex.program;
  // Where the config comes from: a checkpoint (resume, eval-only), a file, or the preset alone.
  std::optional<Json> doc;
  std::string what = "(preset)";
  fs::path ckpt;
  const bool resume = !cli.resume.empty(), eval_only = !cli.eval_only.empty();
  if (resume || eval_only) {
    ckpt = resume ? run_checkpoint_path(cli.resume) : resolve_checkpoint(cli.eval_only);
    try {
      sb::CheckpointReader reader(ckpt);
      if (!reader.contains("config")) throw std::runtime_error("it has no config section (written by an older version)");
      doc = Json::parse(reader.text("config"));
    } catch (const std::exception& e) {
      die(program, std::string("cannot ") + (resume ? "resume" : "evaluate") + " from '" + ckpt.string() + "': " + e.what());
    }
    what = "in checkpoint " + ckpt.string();
    if (resume) require_same_run(program, ckpt, *doc, fs::path(cli.resume) / "config.json");
    if (resume && (cli.preset || cli.algorithm || cli.seed || cli.iterations || cli.eval_every || cli.ablation || cli.rl_updates || cli.products ||
                   cli.vae_updates || cli.dump_beliefs || !cli.env_values.empty() || !cli.out.empty()))
      die(program, "--resume takes the run's configuration from its checkpoint; only --threads, --checkpoint-every and --progress-every may be given");
    if (eval_only && (cli.preset || cli.algorithm || cli.seed || cli.iterations || cli.eval_every || cli.ablation || cli.rl_updates || cli.products ||
                      cli.vae_updates || cli.checkpoint_every))
      die(program, "--eval-only takes the run's configuration from its checkpoint; only --episodes, --threads, --out, "
                    "--overwrite, --dump-beliefs, --export-policy and the environment's OOD flags may be given");
  } else if (!cli.config_file.empty()) {
    doc = read_json_file(program, cli.config_file);
    what = "file " + cli.config_file;
  }
  Effective<Ex, TrainerT> e = effective_config<TrainerT>(ex, cli, doc ? &*doc : nullptr, what);
  const std::string config_text = config_document(ex, e).dump(2) + "\n";
  std::string out = resume ? cli.resume : cli.out;
  if (eval_only && out.empty()) {
    const fs::path run = fs::is_directory(cli.eval_only) ? fs::path(cli.eval_only) : ckpt.parent_path().parent_path();
    out = (run / ("eval_only_" + std::to_string(cli.episodes > 0 ? cli.episodes : e.trainer.wrapper.episodes_per_task) + "ep")).string();
  }
  if (out.empty()) out = ex.default_out;
  // Build (and so validate) everything before writing anything: the task set and its split are a
  // function of the seed; the run builds the trainer from the seed (simbelief::MetaRun).
  sb::Rng task_rng(e.run.seed);
  std::optional<typename Ex::Tasks> tasks;
  typename Ex::OodSets ood;
  try {
    tasks.emplace(ex.make_tasks(e.env, task_rng));
    ood = ex.make_ood(e.env, *tasks);
  } catch (const sb::ConfigError& err) {
    const std::string path = config_error_path(err.what(), e.env, "tasks");
    die(program, "invalid config " + what + ": " + err.what() + (path.empty() ? "" : " (key " + path + ")"));
  }
  const sb::MetaRunConfig run_config{.out = out,
                                     .seed = e.run.seed,
                                     .eval_every = e.run.eval_every,
                                     .checkpoint_every = e.run.checkpoint_every,
                                     .dump_beliefs = e.run.dump_beliefs,
                                     .progress_every = double(cli.progress_every),
                                     .overwrite = cli.overwrite,
                                     .export_policy = cli.export_policy,
                                     .algorithm = e.run.algorithm,
                                     .variant = algorithm_variant(e.run.algorithm, e.run.preset),
                                     .preset = e.run.preset,
                                     .ablation = e.run.ablation};
  std::optional<sb::MetaRun<TrainerT>> run;
  try {
    run.emplace(std::move(*tasks), e.trainer, run_config, config_text);
    for (auto& [name, set] : ood) run->add_ood_tasks(name, std::move(set));
  } catch (const sb::ConfigError& err) {
    const std::string path = config_error_path(err.what(), e.trainer, "trainer");
    die(program, "invalid config " + what + ": " + err.what() + (path.empty() ? "" : " (key " + path + ")"));
  }
  if (ex.task_parameters) run->set_task_parameters(ex.task_parameters);
  if (cli.dump_config) {
    std::fwrite(config_text.data(), 1, config_text.size(), stdout);
    return 0;
  }
  try {
    if (eval_only) {
      run->evaluate_only(ckpt, out, cli.episodes > 0 ? cli.episodes : e.trainer.wrapper.episodes_per_task);
      return 0;
    }
    std::printf("%s, %s, preset %s, seed %llu, %ld iterations, %ld threads, ablation %s\n",
                algorithm_title(e.run.algorithm).c_str(), ex.environment.c_str(), e.run.preset.c_str(),
                static_cast<unsigned long long>(e.run.seed), long(e.trainer.iterations),
                long(e.trainer.threads), e.run.ablation.c_str());
    std::fflush(stdout);  // before the first progress line, also when redirected
    if (resume) run->resume(false);  // checked above, allowing the flags a resume may change
    else run->train();
    return 0;
  } catch (const sb::ConfigError& err) {  // a folder or file the run may not use: bad input
    die(program, err.what());
  } catch (const std::exception& err) {
    std::fprintf(stderr, "%s: %s\n", program.c_str(), err.what());
    return 1;
  }
}

}  // namespace example
