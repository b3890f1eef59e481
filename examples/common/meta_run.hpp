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

#include <simbelief/export/policy_export.hpp>
#include <simbelief/simbelief.hpp>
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

#include <sys/resource.h>
#include <unistd.h>

namespace example {
namespace sb = simbelief;
namespace fs = std::filesystem;

/// The run-level part of a config ("run" in config.json).
struct RunConfig {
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
  v("preset", c.preset);
  v("seed", c.seed);
  v("eval_every", c.eval_every);
  v("ablation", c.ablation);
  v("checkpoint_every", c.checkpoint_every);
  v("dump_beliefs", c.dump_beliefs);
}

inline const std::vector<std::string>& ablations() {
  static const std::vector<std::string> known{"none", "latent-off", "inverse-off", "no-offset", "offset-outside",
                                              "offset-inside"};
  return known;
}

/// Applies an --ablation to a learner config (idempotent: it sets fields to fixed values).
template <class LearnerConfig>
void apply_ablation(const std::string& ablation, LearnerConfig& c) {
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
  using Trainer = sb::MetaTrainer<Tasks>;
  using TrainerConfig = typename Trainer::Config;
  using OodSets = std::vector<std::pair<std::string, Tasks>>;

  std::string program;      ///< e.g. "point_robot_sparse" (messages, usage)
  std::string environment;  ///< e.g. "PointRobotSparse" (config.json's "environment", checked on load)
  std::string default_out;  ///< --out when not given
  std::vector<std::pair<std::string, std::function<TrainerConfig()>>> presets;  ///< the first is the default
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

inline fs::path checkpoint_path(const std::string& out) { return fs::path(out) / "checkpoints" / "latest.ckpt"; }

/// A checkpoint file, or a run folder holding checkpoints/latest.ckpt.
inline fs::path resolve_checkpoint(const std::string& path) {
  return fs::is_directory(path) ? checkpoint_path(path) : fs::path(path);
}

/// An error that is not about the flags' syntax: the message only, exit status 2.
[[noreturn]] inline void die(const std::string& program, const std::string& message) {
  std::cerr << program << ": " << message << "\n";
  std::exit(2);
}

/// The effective configuration of a run: what config.json holds.
template <class Ex>
struct Effective {
  RunConfig run;
  typename Ex::Env env;
  typename Ex::TrainerConfig trainer;
};

template <class Ex>
Json config_document(const Ex& ex, const Effective<Ex>& e) {
  Json j = Json::object();
  j["format"] = "simbelief-config/1";
  j["environment"] = ex.environment;
  j["run"] = to_json(e.run);
  j["tasks"] = to_json(e.env);
  j["trainer"] = to_json(e.trainer);
  return j;
}

template <class Ex>
typename Ex::TrainerConfig preset_config(const Ex& ex, const std::string& name) {
  for (const auto& [n, make] : ex.presets)
    if (n == name) return make();
  throw ConfigFileError("run.preset: unknown preset \"" + name + "\"");
}

/// Preset (flag, else the document's, else the example's first), then the document's values, then
/// the flags. `what` names the document in messages.
template <class Ex>
Effective<Ex> effective_config(const Ex& ex, const Cli& cli, const Json* doc, const std::string& what) {
  Effective<Ex> e;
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
      e.trainer = preset_config(ex, e.run.preset);
      top("tasks", e.env);
      top("trainer", e.trainer);
      top.finish();
    } else {
      if (cli.preset) e.run.preset = *cli.preset;
      e.trainer = preset_config(ex, e.run.preset);
    }
    bool ok = false;
    for (const auto& k : ablations()) ok = ok || e.run.ablation == k;
    if (!ok) throw ConfigFileError("run.ablation: unknown ablation \"" + e.run.ablation + "\"");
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
  if (cli.vae_updates) e.trainer.vae_updates_per_iteration = *cli.vae_updates;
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
  apply_ablation(e.run.ablation, e.trainer.learner);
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

/// Lets the run bookkeeping (std::string, double) go through the library's archives.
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

/// Per-step trajectories and beliefs of evaluations, as CSV (docs/workflow.md lists the columns).
class BeliefDump {
 public:
  template <class Task>
  static std::vector<double> default_parameters(const Task& task) {
    if constexpr (requires { task.size(); task[0]; }) {
      std::vector<double> p;
      for (Eigen::Index i = 0; i < Eigen::Index(task.size()); ++i) p.push_back(double(task[i]));
      return p;
    } else {
      return {};
    }
  }

  template <class Step>
  void add(long iteration, const std::string& split, sb::Index task_id, const std::vector<double>& params,
           const Step& s) {
    const auto& obs = *s.observation;
    const auto& act = *s.action;
    const auto& b = *s.belief;
    const sb::Index k = b.mu_r.rows();
    // x = [o; mixture mean; mixture log-variance]: the mixture is the agent input's last 2K rows.
    const auto mu_mix = s.agent_input->middleRows(s.agent_input->rows() - 2 * k, k);
    const auto logvar_mix = s.agent_input->bottomRows(k);
    if (header_.empty()) {
      std::string h = "iteration,split,task_id";
      for (std::size_t i = 0; i < params.size(); ++i) h += ",task_" + std::to_string(i);
      h += ",episode,step";
      for (sb::Index i = 0; i < obs.size(); ++i) h += ",state_" + std::to_string(i);
      for (sb::Index i = 0; i < obs.size(); ++i) h += ",next_state_" + std::to_string(i);
      for (sb::Index i = 0; i < act.size(); ++i) h += ",action_" + std::to_string(i);
      h += ",reward,success";
      for (const char* name : {"mu_r", "logvar_r", "mu_l", "logvar_l", "mu_mix", "logvar_mix"})
        for (sb::Index i = 0; i < k; ++i) h += std::string(",") + name + "_" + std::to_string(i);
      header_ = h + "\n";
      params_ = params.size();
    }
    if (params.size() != params_) throw std::logic_error("BeliefDump: tasks with different parameter counts");
    char buf[64];
    std::string row = std::to_string(iteration) + "," + split + "," + std::to_string(task_id);
    auto num = [&](double x) {
      std::snprintf(buf, sizeof buf, ",%.7g", x);
      row += buf;
    };
    for (double p : params) num(p);
    row += "," + std::to_string(s.episode) + "," + std::to_string(s.step);
    for (sb::Index i = 0; i < obs.size(); ++i) num(obs[i]);
    for (sb::Index i = 0; i < obs.size(); ++i) num((*s.next_observation)[i]);
    for (sb::Index i = 0; i < act.size(); ++i) num(act[i]);
    num(s.result->reward);
    row += s.result->success ? ",1" : ",0";
    for (const auto* m : {&b.mu_r, &b.logvar_r, &b.mu_l, &b.logvar_l})
      for (sb::Index i = 0; i < k; ++i) num(double((*m)(i, 0)));
    for (sb::Index i = 0; i < k; ++i) num(double(mu_mix(i, 0)));
    for (sb::Index i = 0; i < k; ++i) num(double(logvar_mix(i, 0)));
    rows_ += row + "\n";
  }
  bool empty() const { return rows_.empty(); }
  std::string text() const { return header_ + rows_; }
  void clear() { rows_.clear(); }

 private:
  std::string header_, rows_;
  std::size_t params_ = 0;
};

/// Evaluates `ids` of `set` (one meta-episode each, `episodes` episodes), recording every step
/// into `dump` when it is given.
template <class Ex>
sb::EvaluationResult evaluate_split(const Ex& ex, typename Ex::Trainer& trainer, const typename Ex::Tasks& set,
                                    const std::vector<sb::Index>& ids, sb::Rng& rng, sb::Index episodes,
                                    BeliefDump* dump, long iteration, const std::string& split) {
  const auto list = trainer.task_list(set, ids);
  if (!dump) return trainer.evaluate(list, rng, episodes, [](const auto&) {});
  std::vector<std::vector<double>> params;
  for (const auto& t : list) params.push_back(ex.task_parameters ? ex.task_parameters(t) : BeliefDump::default_parameters(t));
  return trainer.evaluate(list, rng, episodes, [&](const auto& s) {
    dump->add(iteration, split, ids[std::size_t(s.task)], params[std::size_t(s.task)], s);
  });
}

inline Json result_json(const sb::EvaluationResult& r) {
  Json j = Json::object();
  j["success"] = r.success;
  j["return"] = r.return_mean;
  j["episode_returns"] = r.episode_returns;
  j["tasks"] = r.tasks;
  return j;
}

inline std::string csv_header(sb::Index episodes) {
  std::string csv = "iteration,env_steps,wall_seconds,split,success,return_mean";
  for (sb::Index k = 0; k < episodes; ++k) csv += ",return_ep" + std::to_string(k + 1);
  return csv + "\n";
}

inline std::string csv_row(long iteration, long env_steps, double secs, const std::string& split,
                           const sb::EvaluationResult& r) {
  std::ostringstream row;
  row << iteration << ',' << env_steps << ',' << secs << ',' << split << ',' << r.success << ',' << r.return_mean;
  for (double v : r.episode_returns) row << ',' << v;
  return row.str() + "\n";
}

/// --export-policy FILE: the trainer's adaptive policy as a dependency-free C++ header
/// (simbelief::write_policy_header, docs/export.md), namespace = the file's stem as an identifier.
template <class Trainer>
void export_policy(const Trainer& trainer, const std::string& file) {
  std::string name = fs::path(file).stem().string();
  for (char& ch : name)
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  if (name.empty() || std::isdigit(static_cast<unsigned char>(name[0]))) name = "policy_" + name;
  std::ostringstream header;
  sb::write_policy_header(header, trainer, name);
  if (fs::path(file).has_parent_path()) fs::create_directories(fs::path(file).parent_path());
  sb::write_file_atomically(file, header.str());
  std::printf("policy of iteration %ld exported to %s (namespace %s)\n", long(trainer.iteration()), file.c_str(),
              name.c_str());
}

/// The process's peak resident set size so far (getrusage: kilobytes on Linux, bytes on macOS).
inline long long peak_rss_bytes() {
  rusage usage{};
  if (::getrusage(RUSAGE_SELF, &usage) != 0) return -1;
#if defined(__APPLE__)
  return static_cast<long long>(usage.ru_maxrss);
#else
  return static_cast<long long>(usage.ru_maxrss) * 1024;
#endif
}

/// Trains, evaluates every `eval_every` iterations (and at the end), prints one progress line per
/// evaluation and writes eval.csv, metrics.jsonl, summary.json (and dumps/) as it goes, so a
/// killed run keeps its results; checkpoints every `checkpoint_every` iterations.
template <class Ex>
int train(const Ex& ex, typename Ex::Trainer& trainer, const Effective<Ex>& e, const typename Ex::OodSets& ood,
          const std::string& out, bool resume, const std::string& config_text, const std::string& export_file = "",
          long progress_every = 60) {
  const RunConfig& o = e.run;
  fs::create_directories(out);
  const sb::Index n_episodes = trainer.config().wrapper.episodes_per_task;
  sb::Rng rng(o.seed);
  sb::Rng eval_rng(o.seed ^ 0x9e3779b97f4a7c15ULL);  // evaluation has its own stream
  // Everything below is part of a checkpoint, so a resumed run writes the same files.
  std::string csv, metrics;
  double collect = 0, rl = 0, vae = 0, elapsed_before = 0;
  sb::EvaluationResult last_train, last_eval;
  std::map<std::string, sb::EvaluationResult> last_ood;
  auto archive_results = [&](auto& ar) {
    ar("csv", csv);
    ar("metrics", metrics);
    ar("collect", collect);
    ar("rl", rl);
    ar("vae", vae);
    ar("elapsed", elapsed_before);
    for (auto* r : {&last_train, &last_eval}) {
      ar("success", r->success);
      ar("return", r->return_mean);
    }
    for (const auto& [name, set] : ood) {
      ar(("ood_success_" + name).c_str(), last_ood[name].success);
      ar(("ood_return_" + name).c_str(), last_ood[name].return_mean);
    }
  };
  if (resume) {
    // Section by section from the file: the state is read once, into the trainer (no copy of the file).
    sb::CheckpointReader reader(checkpoint_path(out));
    reader.read("trainer", [&](std::istream& state) {
      sb::InputArchive ar(state);
      ar("trainer", trainer);
      ar("rng", rng);
      ar("eval_rng", eval_rng);
    });
    std::stringstream log(reader.text("results"));
    sb::InputArchive log_ar(log);
    ResultsArchive<sb::InputArchive> results{log_ar};
    archive_results(results);
    std::printf("resumed from %s at iteration %ld\n", checkpoint_path(out).c_str(), long(trainer.iteration()));
    std::fflush(stdout);
  } else {
    sb::write_file_atomically(fs::path(out) / "config.json", config_text);
    csv = csv_header(n_episodes);
  }
  const auto& tasks = trainer.tasks();
  const auto train_eval_ids = std::vector<sb::Index>(
      tasks.train_tasks().begin(),
      tasks.train_tasks().begin() + std::min<std::size_t>(tasks.eval_tasks().size(), tasks.train_tasks().size()));
  const auto train_list = trainer.task_list(tasks, train_eval_ids);
  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&] { return elapsed_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  auto write_summary = [&](double secs) {
    Json ood_json = Json::object();
    for (const auto& [name, r] : last_ood) ood_json[name] = Json{{"success", r.success}, {"return", r.return_mean}};
    Json s = Json::object();
    s["preset"] = o.preset;
    s["seed"] = o.seed;
    s["iterations"] = trainer.iteration();
    s["env_steps"] = trainer.env_steps();
    s["wall_seconds"] = secs;
    s["eval_success"] = last_eval.success;
    s["eval_return"] = last_eval.return_mean;
    s["train_success"] = last_train.success;
    s["train_return"] = last_train.return_mean;
    s["ood"] = ood_json;
    s["seconds_collection"] = collect;
    s["seconds_rl_updates"] = rl;
    s["seconds_vae_updates"] = vae;
    s["ablation"] = o.ablation;
    sb::write_file_atomically(fs::path(out) / "summary.json", s.dump(2) + "\n");
  };
  auto checkpoint = [&] {
    std::stringstream log;
    sb::OutputArchive log_ar(log);
    const double before = elapsed_before;
    elapsed_before = elapsed();  // stored as the elapsed time at this checkpoint
    ResultsArchive<sb::OutputArchive> results{log_ar};
    archive_results(results);
    elapsed_before = before;
    fs::create_directories(fs::path(out) / "checkpoints");
    // "config": the run's config.json (a resume rebuilds the trainer from it); "trainer": the
    // complete training state (identical for equal runs); "results": the log and timings, which
    // differ in their wall-clock fields.
    // The state, which holds every replay buffer, is serialised straight into the file: a
    // checkpoint costs a 64 KB buffer on top of the run's memory, not a copy of the state.
    const std::string results_text = std::move(log).str();
    sb::write_file_atomically(checkpoint_path(out), [&](std::ostream& os) {
      sb::CheckpointStreamWriter writer(os, 3);
      writer.section("config", config_text);
      writer.section("trainer", [&](std::ostream& state) {
        sb::OutputArchive ar(state);
        ar("trainer", trainer);
        ar("rng", rng);
        ar("eval_rng", eval_rng);
      });
      writer.section("results", results_text);
      writer.finish();
    });
  };
  // One JSON line of training statistics per iteration, i.e. per block of updates: each loss and
  // gradient norm is the mean over the block's updates, *_max the largest gradient norm in it.
  auto append_metrics = [&](const sb::IterationStats& st) {
    Json m = Json::object();
    auto num = [&](const char* key, double v) { m[key] = std::isfinite(v) ? Json(v) : Json(nullptr); };
    m["iteration"] = st.iteration;
    m["env_steps"] = st.env_steps;
    m["rl_updates"] = st.rl_updates;
    m["vae_updates"] = st.vae_updates;
    num("seconds_collection", st.collection_seconds);
    num("seconds_rl_updates", st.rl_seconds);
    num("seconds_vae_updates", st.vae_seconds);
    const auto& sac = st.sac_mean;
    const auto& lat = st.latent_mean;
    num("q_loss", sac.q_loss);
    num("policy_loss", sac.policy_loss);
    num("alpha", sac.alpha);
    num("alpha_loss", sac.alpha_loss);
    num("q_mean", sac.q_mean);
    num("log_prob_mean", sac.log_prob_mean);
    num("critic_grad_norm", sac.critic_grad_norm);
    num("critic_grad_norm_max", st.sac_max.critic_grad_norm);
    num("policy_grad_norm", sac.policy_grad_norm);
    num("policy_grad_norm_max", st.sac_max.policy_grad_norm);
    num("transition_loss", lat.transition);
    num("reward_loss", lat.reward);
    num("inverse_loss", lat.inverse);
    num("dynamics_loss", lat.dynamics);
    num("bisim_loss", lat.bisim);
    num("latent_kl", lat.kl);
    num("offset_loss", lat.offset);
    num("latent_grad_norm", lat.latent_grad_norm);
    num("latent_grad_norm_max", st.latent_max.latent_grad_norm);
    num("state_encoder_grad_norm", lat.state_encoder_grad_norm);
    num("state_encoder_grad_norm_max", st.latent_max.state_encoder_grad_norm);
    num("elbo_reconstruction", st.elbo_mean.reconstruction);
    num("elbo_kl", st.elbo_mean.kl);
    num("elbo", st.elbo_mean.total);
    m["finite"] = st.finite;
    m["peak_rss_bytes"] = peak_rss_bytes();
    metrics += m.dump() + "\n";
  };
  const bool terminal = ::isatty(::fileno(stdout)) != 0;
  const long total_iterations = long(trainer.config().iterations);
  bool done = trainer.iteration() >= trainer.config().iterations;
  BeliefDump dump;
  // Redirected output (a log file, a pipe) gets no live line but a plain one at most every
  // `progress_every` seconds, so that a long stretch between evaluations (a reference run: 50
  // iterations, about 25 min) still shows that the run is alive and how far it is.
  double last_line_at = elapsed();
  // steps/s on the progress line is the rate since the previous line (or evaluation), not the mean
  // since the start, which the initial pool (collected in seconds, no updates) inflates for hours.
  long last_line_steps = long(trainer.env_steps());
  while (!done) {
    done = trainer.step(rng);
    const auto& st = trainer.last_stats();
    collect += st.collection_seconds;
    rl += st.rl_seconds;
    vae += st.vae_seconds;
    append_metrics(st);
    sb::write_file_atomically(fs::path(out) / "metrics.jsonl", metrics);  // a killed run keeps every finished iteration
    if (!st.finite) std::printf("warning: non-finite values in iteration %ld\n", long(st.iteration));
    const bool evaluating = trainer.iteration() % o.eval_every == 0 || done;
    if (const double secs = elapsed(); terminal || (!evaluating && secs - last_line_at >= double(progress_every))) {
      // Terminal: a live line, overwritten in place; evaluations print their own lines.
      const double per = secs / double(std::max<long>(1, long(trainer.iteration())));
      // Before the first evaluation there is no success to show: "-", not a misleading 0.00. The
      // eval rows of eval.csv (restored on resume) say whether one has happened.
      char last[16] = "-";
      if (csv.find(",eval,") != std::string::npos) std::snprintf(last, sizeof last, "%.2f", last_eval.success);
      std::printf("%s  iter %ld/%ld | %ld steps | %.0f steps/s | ETA %.0f s | last eval %s%s", terminal ? "\r" : "",
                  long(trainer.iteration()), total_iterations, long(trainer.env_steps()),
                  double(long(trainer.env_steps()) - last_line_steps) / std::max(secs - last_line_at, 1e-9),
                  per * double(total_iterations - long(trainer.iteration())), last, terminal ? "   " : "\n");
      std::fflush(stdout);
      last_line_at = secs;
      last_line_steps = long(trainer.env_steps());
    }
    if (evaluating) {
      if (terminal) std::printf("\r");
      const double secs = elapsed();
      const long it = long(trainer.iteration()), steps = long(trainer.env_steps());
      BeliefDump* d = o.dump_beliefs ? &dump : nullptr;
      dump.clear();
      last_train = trainer.evaluate(train_list, eval_rng);
      last_eval = evaluate_split(ex, trainer, tasks, tasks.eval_tasks(), eval_rng, n_episodes, d, it, "eval");
      csv += csv_row(it, steps, secs, "train", last_train);
      csv += csv_row(it, steps, secs, "eval", last_eval);
      std::string ood_text;
      for (const auto& [name, set] : ood) {
        const auto r = evaluate_split(ex, trainer, set, set.eval_tasks(), eval_rng, n_episodes, d, it, "ood-" + name);
        last_ood[name] = r;
        csv += csv_row(it, steps, secs, "ood_" + name, r);
        char buf[96];
        std::snprintf(buf, sizeof buf, " | ood %s %.2f", name.c_str(), r.success);
        ood_text += buf;
      }
      if (d) {
        char name[48];
        std::snprintf(name, sizeof name, "beliefs_iter%06ld.csv", it);
        fs::create_directories(fs::path(out) / "dumps");
        sb::write_file_atomically(fs::path(out) / "dumps" / name, dump.text());
      }
      sb::write_file_atomically(fs::path(out) / "eval.csv", csv);
      std::printf("iter %5ld | steps %9ld | %7.1f s | success train %.2f eval %.2f | return/ep eval", it, steps, secs,
                  last_train.success, last_eval.success);
      for (double v : last_eval.episode_returns) std::printf(" %.2f", v);
      std::printf(" | Q %.3f L_dyn %.3f L_bisim %.3f ELBO %.2f%s\n", st.sac.q_loss, st.latent.dynamics, st.latent.bisim,
                  st.elbo.total, ood_text.c_str());
      std::fflush(stdout);
      last_line_at = elapsed();
      last_line_steps = steps;
      write_summary(secs);
    }
    if (o.checkpoint_every > 0 && (trainer.iteration() % o.checkpoint_every == 0 || done)) checkpoint();
  }
  const double secs = elapsed();
  sb::write_file_atomically(fs::path(out) / "eval.csv", csv);
  sb::write_file_atomically(fs::path(out) / "metrics.jsonl", metrics);
  write_summary(secs);
  if (!export_file.empty()) export_policy(trainer, export_file);
  const double iters = std::max(1.0, double(trainer.iteration()));
  std::printf("done: %ld iterations in %.1f s (per iteration: collection %.2f s, RL updates %.2f s, VAE updates %.2f s); "
              "results in %s\n", long(trainer.iteration()), secs, collect / iters, rl / iters, vae / iters, out.c_str());
  return 0;
}

/// Evaluation only: the checkpoint's networks on the eval and OOD tasks with `episodes` episodes
/// per meta-episode; writes eval.csv, beliefs.csv, summary.json and config.json to `out`. Reads the
/// checkpoint and nothing else of the run.
template <class Ex>
int evaluate_only(const Ex& ex, typename Ex::Trainer& trainer, const Effective<Ex>& e, const typename Ex::OodSets& ood,
                  const fs::path& ckpt, const std::string& out, sb::Index episodes, const std::string& config_text,
                  const std::string& export_file = "") {
  sb::CheckpointReader reader(ckpt);
  reader.read("trainer", [&](std::istream& state) {
    sb::InputArchive ar(state);
    ar("trainer", trainer);
  });
  if (!export_file.empty()) export_policy(trainer, export_file);
  fs::create_directories(out);
  sb::Rng eval_rng(e.run.seed ^ 0x9e3779b97f4a7c15ULL);
  const long it = long(trainer.iteration()), steps = long(trainer.env_steps());
  BeliefDump dump;
  std::string csv = csv_header(episodes);
  Json summary = Json::object();
  summary["checkpoint"] = ckpt.string();
  summary["iteration"] = it;
  summary["env_steps"] = steps;
  summary["episodes"] = episodes;
  const auto& tasks = trainer.tasks();
  const auto r = evaluate_split(ex, trainer, tasks, tasks.eval_tasks(), eval_rng, episodes, &dump, it, "eval");
  csv += csv_row(it, steps, 0, "eval", r);
  summary["eval"] = result_json(r);
  std::printf("eval-only: %s at iteration %ld, %ld episodes per meta-episode | eval success %.2f return/ep", ckpt.c_str(), it,
              long(episodes), r.success);
  for (double v : r.episode_returns) std::printf(" %.2f", v);
  Json ood_json = Json::object();
  for (const auto& [name, set] : ood) {
    const auto ro = evaluate_split(ex, trainer, set, set.eval_tasks(), eval_rng, episodes, &dump, it, "ood-" + name);
    csv += csv_row(it, steps, 0, "ood_" + name, ro);
    ood_json[name] = result_json(ro);
    std::printf(" | ood %s %.2f", name.c_str(), ro.success);
  }
  std::printf("\nresults in %s\n", out.c_str());
  summary["ood"] = ood_json;
  sb::write_file_atomically(fs::path(out) / "config.json", config_text);
  sb::write_file_atomically(fs::path(out) / "eval.csv", csv);
  sb::write_file_atomically(fs::path(out) / "beliefs.csv", dump.text());
  sb::write_file_atomically(fs::path(out) / "summary.json", summary.dump(2) + "\n");
  return 0;
}

/// The whole program of an example.
template <class Ex>
int main(int argc, char** argv, const Ex& ex) {
  const std::string& program = ex.program;
  const Cli cli = parse_cli(argc, argv, ex);
  // Where the config comes from: a checkpoint (resume, eval-only), a file, or the preset alone.
  std::optional<Json> doc;
  std::string what = "(preset)";
  fs::path ckpt;
  const bool resume = !cli.resume.empty(), eval_only = !cli.eval_only.empty();
  if (resume || eval_only) {
    ckpt = resume ? checkpoint_path(cli.resume) : resolve_checkpoint(cli.eval_only);
    try {
      sb::CheckpointReader reader(ckpt);
      if (!reader.contains("config")) throw std::runtime_error("it has no config section (written by an older version)");
      doc = Json::parse(reader.text("config"));
    } catch (const std::exception& e) {
      die(program, std::string("cannot ") + (resume ? "resume" : "evaluate") + " from '" + ckpt.string() + "': " + e.what());
    }
    what = "in checkpoint " + ckpt.string();
    if (resume && (cli.preset || cli.seed || cli.iterations || cli.eval_every || cli.ablation || cli.rl_updates || cli.products ||
                   cli.vae_updates || cli.dump_beliefs || !cli.env_values.empty() || !cli.out.empty()))
      die(program, "--resume takes the run's configuration from its checkpoint; only --threads, --checkpoint-every and --progress-every may be given");
    if (eval_only && (cli.preset || cli.seed || cli.iterations || cli.eval_every || cli.ablation || cli.rl_updates || cli.products ||
                      cli.vae_updates || cli.checkpoint_every))
      die(program, "--eval-only takes the run's configuration from its checkpoint; only --episodes, --threads, --out, "
                    "--overwrite, --dump-beliefs, --export-policy and the environment's OOD flags may be given");
  } else if (!cli.config_file.empty()) {
    doc = read_json_file(program, cli.config_file);
    what = "file " + cli.config_file;
  }
  Effective<Ex> e = effective_config(ex, cli, doc ? &*doc : nullptr, what);
  const std::string config_text = config_document(ex, e).dump(2) + "\n";
  // Build (and so validate) everything before writing anything.
  sb::Rng task_rng(e.run.seed);  // the task set and its split are a function of the seed
  std::optional<typename Ex::Tasks> tasks;
  typename Ex::OodSets ood;
  try {
    tasks.emplace(ex.make_tasks(e.env, task_rng));
    ood = ex.make_ood(e.env, *tasks);
  } catch (const sb::ConfigError& err) {
    const std::string path = config_error_path(err.what(), e.env, "tasks");
    die(program, "invalid config " + what + ": " + err.what() + (path.empty() ? "" : " (key " + path + ")"));
  }
  sb::Rng init_rng(e.run.seed + 1);
  std::optional<typename Ex::Trainer> trainer;
  try {
    trainer.emplace(*tasks, e.trainer, init_rng);
  } catch (const sb::ConfigError& err) {
    const std::string path = config_error_path(err.what(), e.trainer, "trainer");
    die(program, "invalid config " + what + ": " + err.what() + (path.empty() ? "" : " (key " + path + ")"));
  }
  if (cli.dump_config) {
    std::fwrite(config_text.data(), 1, config_text.size(), stdout);
    return 0;
  }
  std::string out = resume ? cli.resume : cli.out;
  if (eval_only && out.empty()) {
    const fs::path run = fs::is_directory(cli.eval_only) ? fs::path(cli.eval_only) : ckpt.parent_path().parent_path();
    out = (run / ("eval_only_" + std::to_string(cli.episodes > 0 ? cli.episodes : e.trainer.wrapper.episodes_per_task) + "ep")).string();
  }
  if (out.empty()) out = ex.default_out;
  if (!cli.export_policy.empty() && fs::exists(cli.export_policy) && !cli.overwrite)
    die(program, "--export-policy file '" + cli.export_policy + "' exists; choose another or pass --overwrite");
  if (!resume && fs::exists(out) && !fs::is_empty(out) && !cli.overwrite)
    die(program, "output folder '" + out + "' exists and is not empty; choose another --out or pass --overwrite");
  try {
    if (eval_only) {
      const sb::Index episodes = cli.episodes > 0 ? cli.episodes : e.trainer.wrapper.episodes_per_task;
      return evaluate_only(ex, *trainer, e, ood, ckpt, out, episodes, config_text, cli.export_policy);
    }
    std::printf("SimBelief, %s, preset %s, seed %llu, %ld iterations, %ld threads, ablation %s\n", ex.environment.c_str(),
                e.run.preset.c_str(), static_cast<unsigned long long>(e.run.seed), long(e.trainer.iterations),
                long(e.trainer.threads), e.run.ablation.c_str());
    std::fflush(stdout);  // before the first progress line, also when redirected
    return train(ex, *trainer, e, ood, out, resume, config_text, cli.export_policy, cli.progress_every);
  } catch (const std::exception& err) {
    std::fprintf(stderr, "%s: %s\n", program.c_str(), err.what());
    return 1;
  }
}

}  // namespace example
