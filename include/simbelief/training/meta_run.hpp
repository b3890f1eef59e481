// SPDX-License-Identifier: MIT
/// @file
/// @brief MetaRun: a whole training run in a folder: the trainer, the evaluation schedule (train,
/// eval and out-of-distribution splits), the output files, periodic checkpoints, exact resume and
/// evaluation-only runs (docs/workflow.md).
#pragma once
#include <simbelief/core/checkpoint.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/serialization.hpp>
#include <simbelief/io/config_json_writer.hpp>
#include <simbelief/io/file.hpp>
#include <simbelief/io/json_value.hpp>
#include <simbelief/io/process.hpp>
#include <simbelief/training/meta_run_export.hpp>
#include <simbelief/training/run_outputs.hpp>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace simbelief {

/// Where a run folder keeps its checkpoint.
inline std::filesystem::path run_checkpoint_path(const std::filesystem::path& out) {
  return out / "checkpoints" / "latest.ckpt";
}

/// What a run does around its trainer. Invalid values throw ConfigError naming the field.
struct MetaRunConfig {
  std::filesystem::path out = "results/run";  ///< the run folder (created)
  std::uint64_t seed = 1;         ///< the trainer's streams (MetaTrainer's seeded constructor)
  Index eval_every = 10;          ///< evaluate every this many iterations and after the last one (>= 1)
  Index checkpoint_every = 0;     ///< write checkpoints/latest.ckpt every this many iterations (0: never)
  bool dump_beliefs = false;      ///< per-step trajectories and beliefs of every evaluation (dumps/)
  double progress_every = 60;     ///< output not a terminal: a plain progress line at most this often (seconds; 0: every iteration)
  bool overwrite = false;         ///< a fresh run may replace the outputs of an earlier run in `out`
  std::filesystem::path export_policy{};  ///< after training, the policy as a C++ header (docs/export.md); empty: none
  std::string algorithm = "simbelief";  ///< a label for summary.json: the method the config trains (e.g. "varibad")
  std::string variant = "sac";          ///< a label for summary.json: its form (e.g. "sac-matched", "sac-native")
  std::string preset{};           ///< a label for summary.json (the preset the config came from)
  std::string ablation = "none";  ///< a label for summary.json
};

/// A training run in a folder, writing as it goes, so that a killed run keeps every finished
/// iteration's statistics and every evaluation:
///   config.json    the config document given to the constructor
///   eval.csv       one row per evaluation and split (train, eval, ood_<name>)
///   metrics.jsonl  one line of training statistics per iteration
///   summary.json   the last evaluation, the step count and the time spent
///   checkpoints/latest.ckpt  the whole training state (with checkpoint_every), resumable exactly
///   dumps/beliefs_iterNNNNNN.csv  per-step beliefs of every evaluation (with dump_beliefs)
/// The trainer owns every random stream it uses (MetaTrainer's seeded constructor) and its
/// checkpoint holds them, so resume() after any interruption, kill -9 included, writes the same
/// files, bit for bit apart from wall-clock fields, as a run that was never interrupted.
/// @tparam Trainer a MetaTrainer (any composition)
template <class Trainer>
class MetaRun {
 public:
  using Tasks = std::remove_cvref_t<decltype(std::declval<const Trainer&>().tasks())>;
  using Task = typename Tasks::Task;
  using TaskParameters = std::function<std::vector<double>(const Task&)>;

  /// Builds (and so validates) the trainer. `config_document` is written to config.json and into
  /// every checkpoint; resume() refuses a checkpoint whose document differs. Empty: a document with
  /// the run's settings only.
  MetaRun(Tasks tasks, typename Trainer::Config trainer_config, MetaRunConfig config, std::string config_document)
      : config_(validated(std::move(config))),
        trainer_(std::move(tasks), std::move(trainer_config), config_.seed),
        document_(config_document.empty() ? run_document().dump(2) + "\n" : std::move(config_document)) {}

  /// As above with the examples' config.json layout: the run's settings, the task set's config and
  /// the trainer's, through their descriptions (core/describe.hpp). Every config in the
  /// composition needs a describe(); pass a document of your own otherwise.
  MetaRun(Tasks tasks, typename Trainer::Config trainer_config, MetaRunConfig config)
      : MetaRun(std::move(tasks), std::move(trainer_config), std::move(config), std::string()) {
    document_ = described_document();
  }

  /// An out-of-distribution task set, evaluated beside the eval split (eval.csv split ood_<name>).
  void add_ood_tasks(std::string name, Tasks set) {
    if (name.empty()) throw ConfigError("MetaRun::add_ood_tasks: the name is empty");
    for (const auto& [known, s] : ood_)
      if (known == name) throw ConfigError("MetaRun::add_ood_tasks: two OOD task sets are named '" + name + "'");
    ood_.emplace_back(std::move(name), std::move(set));
  }
  /// What the belief dumps record of a task (default: the entries of an Eigen vector task).
  void set_task_parameters(TaskParameters f) { task_parameters_ = std::move(f); }

  Trainer& trainer() noexcept { return trainer_; }
  const MetaRunConfig& config() const noexcept { return config_; }
  const std::string& config_document() const noexcept { return document_; }
  static std::filesystem::path checkpoint_path(const std::filesystem::path& out) { return run_checkpoint_path(out); }

  /// A fresh run: refuses a non-empty folder unless `overwrite` (which then removes the earlier
  /// run's outputs, checkpoints and dumps), then trains to the end.
  void train() {
    namespace fs = std::filesystem;
    const fs::path& out = config_.out;
    if (fs::exists(out) && !fs::is_empty(out)) {
      if (!config_.overwrite)
        throw ConfigError("MetaRun: output folder '" + out.string() +
                          "' exists and is not empty; choose another or pass --overwrite (MetaRunConfig::overwrite)");
      for (const char* name : {"checkpoints", "dumps", "eval.csv", "metrics.jsonl", "summary.json", "config.json"})
        fs::remove_all(out / name);
    }
    check_export_path();
    fs::create_directories(out);
    write_file_atomically(out / "config.json", document_);
    csv_ = eval_csv_header(trainer_.config().wrapper.episodes_per_task);
    run_loop();
  }

  /// Continues the run in `out` from checkpoints/latest.ckpt to the end. With
  /// `require_same_document`, the checkpoint must hold this run's config document and the folder's
  /// config.json must be that document too (a caller that allows changes on resume, e.g. the thread
  /// count, compares the documents itself and passes false).
  void resume(bool require_same_document = true) {
    namespace fs = std::filesystem;
    const fs::path ckpt = checkpoint_path(config_.out);
    CheckpointReader reader(ckpt);
    if (require_same_document) {
      const std::string stored = reader.contains("config") ? reader.text("config") : std::string();
      if (stored != document_)
        throw SerializationError("MetaRun: " + ckpt.string() + " was written by a run with another configuration");
      if (fs::exists(config_.out / "config.json") && read_file(config_.out / "config.json") != stored)
        throw SerializationError("MetaRun: " + ckpt.string() + " does not belong to the run whose config.json is in " +
                                 config_.out.string());
    }
    check_export_path();
    // Section by section from the file: the state is read once, into the trainer (no copy of the file).
    reader.read("trainer", [&](std::istream& state) {
      InputArchive ar(state);
      ar("trainer", trainer_);
    });
    std::stringstream log(reader.text("results"));
    InputArchive log_ar(log);
    ResultsArchive<InputArchive> results{log_ar};
    archive_results(results);
    std::printf("resumed from %s at iteration %ld\n", ckpt.c_str(), long(trainer_.iteration()));
    std::fflush(stdout);
    run_loop();
  }

  /// Evaluation only: the checkpoint's networks on the eval and OOD tasks with `episodes` episodes
  /// per meta-episode; writes eval.csv, beliefs.csv, summary.json and config.json to `out`. Reads
  /// the checkpoint's training state and nothing else of the run.
  void evaluate_only(const std::filesystem::path& checkpoint, const std::filesystem::path& out, Index episodes) {
    detail::require(episodes >= 1, "MetaRun::evaluate_only", "episodes", "must be >= 1", episodes);
    if (std::filesystem::exists(out) && !std::filesystem::is_empty(out) && !config_.overwrite)
      throw ConfigError("MetaRun: output folder '" + out.string() +
                        "' exists and is not empty; choose another or pass --overwrite (MetaRunConfig::overwrite)");
    check_export_path();
    CheckpointReader reader(checkpoint);
    reader.read("trainer", [&](std::istream& state) {
      InputArchive ar(state);
      ar("trainer", trainer_);
    });
    if (!config_.export_policy.empty()) export_trained_policy(trainer_, config_.export_policy);
    std::filesystem::create_directories(out);
    Rng rng(config_.seed ^ 0x9e3779b97f4a7c15ULL);  // the evaluation stream as it was at the start
    const long it = long(trainer_.iteration()), steps = long(trainer_.env_steps());
    BeliefDump dump;
    std::string csv = eval_csv_header(episodes);
    JsonValue summary = JsonValue::object();
    summary["checkpoint"] = checkpoint.string();
    summary["iteration"] = it;
    summary["env_steps"] = steps;
    summary["episodes"] = episodes;
    const Tasks& tasks = trainer_.tasks();
    const auto r = evaluate_split(tasks, rng, episodes, &dump, it, "eval");
    csv += eval_csv_row(it, steps, 0, "eval", r);
    summary["eval"] = evaluation_json(r);
    std::printf("eval-only: %s at iteration %ld, %ld episodes per meta-episode | eval success %.2f return/ep",
                checkpoint.c_str(), it, long(episodes), r.success);
    for (double v : r.episode_returns) std::printf(" %.2f", v);
    JsonValue ood_json = JsonValue::object();
    for (const auto& [name, set] : ood_) {
      const auto ro = evaluate_split(set, rng, episodes, &dump, it, "ood-" + name);
      csv += eval_csv_row(it, steps, 0, "ood_" + name, ro);
      ood_json[name] = evaluation_json(ro);
      std::printf(" | ood %s %.2f", name.c_str(), ro.success);
    }
    std::printf("\nresults in %s\n", out.c_str());
    summary["ood"] = ood_json;
    write_file_atomically(out / "config.json", document_);
    write_file_atomically(out / "eval.csv", csv);
    write_file_atomically(out / "beliefs.csv", dump.text());
    write_file_atomically(out / "summary.json", summary.dump(2) + "\n");
  }

 private:
  /// Lets the run's bookkeeping (std::string, double) go through the library's archives.
  template <class Archive>
  struct ResultsArchive {
    Archive& ar;
    void operator()(const char* name, std::string& s) {
      std::vector<std::uint8_t> bytes(s.begin(), s.end());
      ar(name, bytes);
      s.assign(bytes.begin(), bytes.end());
    }
    void operator()(const char* name, double& v) { ar(name, v); }
  };

  static MetaRunConfig validated(MetaRunConfig c) {
    detail::require(c.eval_every >= 1, "MetaRun", "eval_every", "must be >= 1", c.eval_every);
    detail::require(c.checkpoint_every >= 0, "MetaRun", "checkpoint_every", "must be >= 0", c.checkpoint_every);
    detail::require(c.progress_every >= 0, "MetaRun", "progress_every", "must be >= 0", c.progress_every);
    if (c.out.empty()) throw ConfigError("MetaRun: out is empty (a run folder is needed)");
    return c;
  }

  JsonValue run_document() const {
    const MetaRunConfig& c = config_;
    JsonValue j = JsonValue::object();
    j["format"] = "simbelief-config/1";
    JsonValue& run = j["run"];
    run["algorithm"] = c.algorithm;
    run["preset"] = c.preset;
    run["seed"] = c.seed;
    run["eval_every"] = c.eval_every;
    run["ablation"] = c.ablation;
    run["checkpoint_every"] = c.checkpoint_every;
    run["dump_beliefs"] = c.dump_beliefs;
    return j;
  }

  std::string described_document() const {
    JsonValue j = run_document();
    const Tasks& tasks = trainer_.tasks();
    if constexpr (requires { tasks.config(); }) j["tasks"]["task_set"] = io::config_json_value(tasks.config());
    j["trainer"] = io::config_json_value(trainer_.config());
    return j.dump(2) + "\n";
  }

  /// Before the first iteration: an export target that exists (without overwrite) or cannot be
  /// written would otherwise be found only after training.
  void check_export_path() const {
    const std::filesystem::path& file = config_.export_policy;
    if (file.empty()) return;
    if constexpr (!PolicyExportableTrainer<Trainer>)  // refused before training, not after it
      throw ConfigError("MetaRun: export_policy: this trainer's policy cannot be exported (write_policy_header "
                        "needs a float BasicGRU encoder and BasicMLP psi_l and policy networks; docs/export.md)");
    if (std::filesystem::exists(file) && !config_.overwrite)
      throw ConfigError("MetaRun: export_policy file '" + file.string() +
                        "' exists; choose another or pass --overwrite (MetaRunConfig::overwrite)");
    check_writable(file);
  }

  template <class Archive>
  void archive_results(Archive& ar) {
    ar("csv", csv_);
    ar("metrics", metrics_);
    ar("collect", collect_);
    ar("rl", rl_);
    ar("vae", vae_);
    ar("elapsed", elapsed_before_);
    for (auto* r : {&last_train_, &last_eval_}) {
      ar("success", r->success);
      ar("return", r->return_mean);
    }
    for (const auto& [name, set] : ood_) {
      ar(("ood_success_" + name).c_str(), last_ood_[name].success);
      ar(("ood_return_" + name).c_str(), last_ood_[name].return_mean);
    }
  }

  EvaluationResult evaluate_split(const Tasks& set, Rng& rng, Index episodes, BeliefDump* dump, long iteration,
                                  const std::string& split) {
    const auto list = trainer_.task_list(set, set.eval_tasks());
    if (!dump) return trainer_.evaluate(list, rng, episodes, [](const auto&) {});
    std::vector<std::vector<double>> params;
    for (const auto& t : list) params.push_back(task_parameters_ ? task_parameters_(t) : BeliefDump::default_parameters(t));
    const auto& ids = set.eval_tasks();
    return trainer_.evaluate(list, rng, episodes, [&](const auto& s) {
      dump->add(iteration, split, ids[std::size_t(s.task)], params[std::size_t(s.task)], s);
    });
  }

  double elapsed() const {
    return elapsed_before_ + std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

  void write_summary(double seconds);

  /// Sections: "config" (the config document), "trainer" (the complete training state, its
  /// streams included: identical for equal runs), "results" (the files' text and the timings,
  /// which differ in their wall-clock fields). The state, which holds every replay buffer, is
  /// serialised straight into the file: a checkpoint costs a 64 KB buffer, not a copy of the state.
  void checkpoint();

  void print_progress_line(bool terminal, double seconds);

  template <class Stats>
  static void print_losses(const Stats& st) {
    if constexpr (requires { st.sac.q_loss; }) std::printf(" | Q %.3f", st.sac.q_loss);
    if constexpr (requires { st.latent.dynamics; st.latent.bisim; })
      std::printf(" L_dyn %.3f L_bisim %.3f", st.latent.dynamics, st.latent.bisim);
    if constexpr (requires { st.elbo.total; }) std::printf(" ELBO %.2f", st.elbo.total);
  }

  void evaluate_now(bool terminal);

  /// Trains to the end, evaluating every eval_every iterations and after the last one, with one
  /// progress line per evaluation; writes the files as it goes.
  void run_loop();

  MetaRunConfig config_;
  Trainer trainer_;
  std::string document_;
  std::vector<std::pair<std::string, Tasks>> ood_;
  TaskParameters task_parameters_;
  std::vector<Task> train_list_;
  // Part of every checkpoint ("results"), so a resumed run writes the same files.
  std::string csv_, metrics_;
  double collect_ = 0, rl_ = 0, vae_ = 0, elapsed_before_ = 0;
  EvaluationResult last_train_, last_eval_;
  std::map<std::string, EvaluationResult> last_ood_;
  // Progress lines.
  std::chrono::steady_clock::time_point start_{};
  double last_line_at_ = 0;
  long last_line_steps_ = 0;
};

}  // namespace simbelief

#include <simbelief/training/meta_run_members.hpp>
