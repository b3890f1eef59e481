// SPDX-License-Identifier: MIT
// Shared driver of the per-environment SimBelief examples: flag parsing, presets hook, progress
// lines, and the output files (config.json, eval.csv, summary.json). Examples only supply the task
// family and the presets.
#pragma once
#include <simbelief/simbelief.hpp>
#include <simbelief/training/meta_trainer.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

namespace example {
namespace sb = simbelief;

struct Options {
  std::string preset = "fast";
  std::uint64_t seed = 1;
  long iterations = -1;  // -1: the preset's
  long eval_every = -1;
  long threads = 2;
  std::string out;
  std::string ablation = "none";
  std::vector<double> ood_radii;
  bool overwrite = false;
  long checkpoint_every = 0;  // 0: no checkpoints
  long rl_updates = -1;       // -1: the preset's
  long vae_updates = -1;      // -1: the preset's
  std::string resume;         // a run folder to continue
};

/// The options that define a run, as stored in its checkpoints (key=value lines).
inline std::string options_text(const Options& o) {
  std::ostringstream os;
  os.precision(17);
  os << "preset=" << o.preset << "\nseed=" << o.seed << "\niterations=" << o.iterations << "\neval_every=" << o.eval_every
     << "\nablation=" << o.ablation << "\ncheckpoint_every=" << o.checkpoint_every << "\nrl_updates=" << o.rl_updates
     << "\nvae_updates=" << o.vae_updates << "\nood=";
  for (std::size_t i = 0; i < o.ood_radii.size(); ++i) os << (i ? "," : "") << o.ood_radii[i];
  os << "\n";
  return os.str();
}

inline Options options_from_text(const std::string& text, Options base) {
  std::istringstream is(text);
  std::string line;
  while (std::getline(is, line)) {
    const auto eq = line.find('=');
    if (eq == std::string::npos) continue;
    const std::string key = line.substr(0, eq), value = line.substr(eq + 1);
    if (key == "preset") base.preset = value;
    else if (key == "seed") base.seed = std::stoull(value);
    else if (key == "iterations") base.iterations = std::stol(value);
    else if (key == "eval_every") base.eval_every = std::stol(value);
    else if (key == "ablation") base.ablation = value;
    else if (key == "rl_updates") base.rl_updates = std::stol(value);
    else if (key == "vae_updates") base.vae_updates = std::stol(value);
    else if (key == "checkpoint_every" && base.checkpoint_every == 0) base.checkpoint_every = std::stol(value);
    else if (key == "ood") {
      base.ood_radii.clear();
      std::istringstream list(value);
      std::string item;
      while (std::getline(list, item, ',')) base.ood_radii.push_back(std::stod(item));
    }
  }
  return base;
}

inline std::filesystem::path checkpoint_path(const std::string& out) {
  return std::filesystem::path(out) / "checkpoints" / "latest.ckpt";
}

[[noreturn]] inline void fail(const std::string& program, const std::string& message) {
  std::cerr << program << ": " << message << "\n"
            << "usage: " << program
            << " [--preset reference|fast] [--seed S] [--iterations N] [--eval-every K] [--threads 1|2]\n"
               "       [--out DIR] [--ablation none|latent-off|inverse-off|no-offset|offset-outside|offset-inside]\n"
               "       [--ood-radius R]... [--overwrite] [--checkpoint-every K] [--resume DIR] [--checkpoint-digest DIR]\n"
               "       [--rl-updates N] [--vae-updates N]   (override the preset's updates per iteration)\n";
  std::exit(2);
}

inline long parse_long(const std::string& program, const std::string& flag, const std::string& v, long lo) {
  try {
    std::size_t used = 0;
    const long x = std::stol(v, &used);
    if (used != v.size() || x < lo) throw std::invalid_argument("range");
    return x;
  } catch (const std::exception&) {
    fail(program, "invalid value '" + v + "' for " + flag + " (an integer >= " + std::to_string(lo) + ")");
  }
}

using fs_path = std::filesystem::path;

inline Options parse(int argc, char** argv, const std::string& default_out) {
  const std::string program = std::filesystem::path(argv[0]).filename().string();
  Options o;
  o.out = default_out;
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--overwrite") {
      o.overwrite = true;
      continue;
    }
    if (flag == "--help" || flag == "-h") fail(program, "help");
    if (i + 1 >= argc) fail(program, "missing value after " + flag);
    const std::string v = argv[++i];
    if (flag == "--preset") {
      if (v != "reference" && v != "fast") fail(program, "invalid --preset '" + v + "' (reference or fast)");
      o.preset = v;
    } else if (flag == "--seed") {
      o.seed = std::uint64_t(parse_long(program, flag, v, 0));
    } else if (flag == "--iterations") {
      o.iterations = parse_long(program, flag, v, 1);
    } else if (flag == "--eval-every") {
      o.eval_every = parse_long(program, flag, v, 1);
    } else if (flag == "--threads") {
      o.threads = parse_long(program, flag, v, 1);
      if (o.threads > 2) fail(program, "invalid --threads " + v + " (1 or 2)");
    } else if (flag == "--out") {
      o.out = v;
    } else if (flag == "--ablation") {
      static const char* known[] = {"none", "latent-off", "inverse-off", "no-offset", "offset-outside", "offset-inside"};
      bool ok = false;
      for (const char* k : known) ok = ok || v == k;
      if (!ok) fail(program, "invalid --ablation '" + v + "'");
      o.ablation = v;
    } else if (flag == "--rl-updates") {
      o.rl_updates = parse_long(program, flag, v, 0);
    } else if (flag == "--vae-updates") {
      o.vae_updates = parse_long(program, flag, v, 0);
    } else if (flag == "--checkpoint-every") {
      o.checkpoint_every = parse_long(program, flag, v, 1);
    } else if (flag == "--resume") {
      o.resume = v;
    } else if (flag == "--checkpoint-digest") {
      // Prints a checksum of the training state in DIR's checkpoint (tests compare runs with it).
      const fs_path ckpt = checkpoint_path(v);
      try {
        const auto sections = simbelief::decode_checkpoint(simbelief::read_file(ckpt), ckpt.string());
        std::printf("trainer %016llx\n", static_cast<unsigned long long>(simbelief::fnv1a64(sections.at("trainer"))));
        std::exit(0);
      } catch (const std::exception& e) {
        fail(program, e.what());
      }
    } else if (flag == "--ood-radius") {
      try {
        std::size_t used = 0;
        const double r = std::stod(v, &used);
        if (used != v.size() || !(r > 0) || !std::isfinite(r)) throw std::invalid_argument("r");
        o.ood_radii.push_back(r);
      } catch (const std::exception&) {
        fail(program, "invalid value '" + v + "' for --ood-radius (a positive number)");
      }
    } else {
      fail(program, "unknown flag " + flag);
    }
  }
  namespace fs = std::filesystem;
  if (!o.resume.empty()) {
    // The run's own options come from its checkpoint; only --threads and --checkpoint-every may change.
    const fs::path ckpt = checkpoint_path(o.resume);
    try {
      const auto sections = simbelief::decode_checkpoint(simbelief::read_file(ckpt), ckpt.string());
      Options resumed = options_from_text(sections.at("options"), o);
      resumed.out = o.resume;
      return resumed;
    } catch (const std::exception& e) {
      fail(program, std::string("cannot resume from '") + o.resume + "': " + e.what());
    }
  }
  if (fs::exists(o.out) && !fs::is_empty(o.out) && !o.overwrite)
    fail(program, "output folder '" + o.out + "' exists and is not empty; choose another --out or pass --overwrite");
  return o;
}

/// Minimal JSON object writer for flat key/value dumps.
class Json {
 public:
  Json& add(const std::string& key, const std::string& raw) {
    items_.emplace_back(key, raw);
    return *this;
  }
  Json& num(const std::string& key, double v) {
    std::ostringstream os;
    os.precision(10);
    if (std::isfinite(v)) os << v;
    else os << "null";
    return add(key, os.str());
  }
  Json& str(const std::string& key, const std::string& v) { return add(key, "\"" + v + "\""); }
  Json& boolean(const std::string& key, bool v) { return add(key, v ? "true" : "false"); }
  std::string text(int indent = 2) const {
    std::string pad(std::size_t(indent), ' ');
    std::string s = "{\n";
    for (std::size_t i = 0; i < items_.size(); ++i)
      s += pad + "\"" + items_[i].first + "\": " + items_[i].second + (i + 1 < items_.size() ? ",\n" : "\n");
    return s + std::string(std::size_t(indent > 2 ? indent - 2 : 0), ' ') + "}";
  }

 private:
  std::vector<std::pair<std::string, std::string>> items_;
};

inline std::string vec_json(const std::vector<sb::Index>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(v[i]);
  return s + "]";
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

/// Applies an --ablation to a learner config.
template <class LearnerConfig>
void apply_ablation(const std::string& ablation, LearnerConfig& c) {
  if (ablation == "latent-off") c.latent_belief = false;
  else if (ablation == "inverse-off") c.inverse_dynamics = false;
  else if (ablation == "no-offset") c.belief.offset = sb::OffsetMode::none;
  else if (ablation == "offset-outside") c.belief.offset = sb::OffsetMode::outside;
  else if (ablation == "offset-inside") c.belief.offset = sb::OffsetMode::inside;
}

/// Trains, evaluates every `eval_every` iterations (and at the end), prints one progress line per
/// evaluation and writes eval.csv and summary.json as it goes (so a killed run keeps its results).
template <class Trainer, class TaskSet>
int run(Trainer& trainer, const Options& o, long eval_every, const std::vector<std::pair<std::string, TaskSet>>& ood,
        const std::string& config_json) {
  namespace fs = std::filesystem;
  fs::create_directories(o.out);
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
  if (!o.resume.empty()) {
    const auto sections = sb::decode_checkpoint(sb::read_file(checkpoint_path(o.out)), checkpoint_path(o.out).string());
    std::stringstream state(sections.at("trainer")), log(sections.at("results"));
    sb::InputArchive ar(state), log_ar(log);
    ar("trainer", trainer);
    ar("rng", rng);
    ar("eval_rng", eval_rng);
    ResultsArchive<sb::InputArchive> results{log_ar};
    archive_results(results);
    std::printf("resumed from %s at iteration %ld\n", checkpoint_path(o.out).c_str(), long(trainer.iteration()));
  } else {
    sb::write_file_atomically(fs::path(o.out) / "config.json", config_json + "\n");
    csv = "iteration,env_steps,wall_seconds,split,success,return_mean";
    for (sb::Index k = 0; k < n_episodes; ++k) csv += ",return_ep" + std::to_string(k + 1);
    csv += "\n";
  }
  const auto& tasks = trainer.tasks();
  const auto train_eval_ids = std::vector<sb::Index>(
      tasks.train_tasks().begin(),
      tasks.train_tasks().begin() + std::min<std::size_t>(tasks.eval_tasks().size(), tasks.train_tasks().size()));
  const auto train_list = trainer.task_list(tasks, train_eval_ids);
  const auto eval_list = trainer.task_list(tasks, tasks.eval_tasks());
  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&] { return elapsed_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  auto write_row = [&](const std::string& split, const sb::EvaluationResult& r, double secs) {
    std::ostringstream row;
    row << trainer.iteration() << ',' << trainer.env_steps() << ',' << secs << ',' << split << ',' << r.success << ','
        << r.return_mean;
    for (double v : r.episode_returns) row << ',' << v;
    csv += row.str() + "\n";
  };
  auto write_summary = [&](double secs) {
    Json ood_json;
    for (const auto& [name, r] : last_ood)
      ood_json.add(name, Json().num("success", r.success).num("return", r.return_mean).text(6));
    Json s;
    s.str("preset", o.preset).num("seed", double(o.seed)).num("iterations", double(trainer.iteration()))
        .num("env_steps", double(trainer.env_steps())).num("wall_seconds", secs)
        .num("eval_success", last_eval.success).num("eval_return", last_eval.return_mean)
        .num("train_success", last_train.success).num("train_return", last_train.return_mean)
        .add("ood", ood_json.text(4))
        .num("seconds_collection", collect).num("seconds_rl_updates", rl).num("seconds_vae_updates", vae)
        .str("ablation", o.ablation);
    sb::write_file_atomically(fs::path(o.out) / "summary.json", s.text() + "\n");
  };
  auto checkpoint = [&] {
    std::stringstream state, log;
    sb::OutputArchive ar(state), log_ar(log);
    ar("trainer", trainer);
    ar("rng", rng);
    ar("eval_rng", eval_rng);
    const double before = elapsed_before;
    elapsed_before = elapsed();  // stored as the elapsed time at this checkpoint
    ResultsArchive<sb::OutputArchive> results{log_ar};
    archive_results(results);
    elapsed_before = before;
    fs::create_directories(fs::path(o.out) / "checkpoints");
    // "trainer" holds the complete training state (identical for equal runs); "results" the log
    // and timings, which differ in their wall-clock fields.
    sb::write_file_atomically(checkpoint_path(o.out),
                              sb::encode_checkpoint({{"options", options_text(o)}, {"trainer", state.str()},
                                                     {"results", log.str()}}));
  };
  // One JSON line of training statistics per iteration (the last update of each kind).
  auto append_metrics = [&](const sb::IterationStats& st) {
    Json m;
    m.num("iteration", double(st.iteration)).num("env_steps", double(st.env_steps))
        .num("q_loss", st.sac.q_loss).num("policy_loss", st.sac.policy_loss).num("alpha", st.sac.alpha)
        .num("q_mean", st.sac.q_mean).num("log_prob_mean", st.sac.log_prob_mean)
        .num("critic_grad_norm", st.sac.critic_grad_norm).num("policy_grad_norm", st.sac.policy_grad_norm)
        .num("transition_loss", st.latent.transition).num("reward_loss", st.latent.reward)
        .num("inverse_loss", st.latent.inverse).num("dynamics_loss", st.latent.dynamics)
        .num("bisim_loss", st.latent.bisim).num("latent_kl", st.latent.kl).num("offset_loss", st.latent.offset)
        .num("latent_grad_norm", st.latent.latent_grad_norm).num("state_encoder_grad_norm", st.latent.state_encoder_grad_norm)
        .num("elbo_reconstruction", st.elbo.reconstruction).num("elbo_kl", st.elbo.kl).num("elbo", st.elbo.total)
        .boolean("finite", st.finite);
    std::string line = m.text(0);
    for (char& c : line)
      if (c == '\n') c = ' ';
    metrics += line + "\n";
  };
  const bool terminal = ::isatty(::fileno(stdout)) != 0;
  const long total_iterations = long(trainer.config().iterations);
  bool done = trainer.iteration() >= trainer.config().iterations;
  while (!done) {
    done = trainer.step(rng);
    const auto& st = trainer.last_stats();
    collect += st.collection_seconds;
    rl += st.rl_seconds;
    vae += st.vae_seconds;
    append_metrics(st);
    if (!st.finite) std::printf("warning: non-finite values in iteration %ld\n", long(st.iteration));
    if (terminal) {  // a live line, overwritten in place; evaluations print their own lines
      const double secs = elapsed(), per = secs / double(std::max<long>(1, long(trainer.iteration())));
      std::printf("\r  iter %ld/%ld | %ld steps | %.0f steps/s | ETA %.0f s | last eval %.2f   ",
                  long(trainer.iteration()), total_iterations, long(trainer.env_steps()),
                  double(trainer.env_steps()) / std::max(secs, 1e-9), per * double(total_iterations - long(trainer.iteration())),
                  last_eval.success);
      std::fflush(stdout);
    }
    if (trainer.iteration() % eval_every == 0 || done) {
      if (terminal) std::printf("\r");
      const double secs = elapsed();
      last_train = trainer.evaluate(train_list, eval_rng);
      last_eval = trainer.evaluate(eval_list, eval_rng);
      write_row("train", last_train, secs);
      write_row("eval", last_eval, secs);
      std::string ood_text;
      for (const auto& [name, set] : ood) {
        const auto r = trainer.evaluate(trainer.task_list(set, set.eval_tasks()), eval_rng);
        last_ood[name] = r;
        write_row("ood_" + name, r, secs);
        char buf[96];
        std::snprintf(buf, sizeof buf, " | ood %s %.2f", name.c_str(), r.success);
        ood_text += buf;
      }
      sb::write_file_atomically(fs::path(o.out) / "eval.csv", csv);
      sb::write_file_atomically(fs::path(o.out) / "metrics.jsonl", metrics);
      std::printf("iter %5ld | steps %9ld | %7.1f s | success train %.2f eval %.2f | return/ep eval", long(trainer.iteration()),
                  long(trainer.env_steps()), secs, last_train.success, last_eval.success);
      for (double v : last_eval.episode_returns) std::printf(" %.2f", v);
      std::printf(" | Q %.3f L_dyn %.3f L_bisim %.3f ELBO %.2f%s\n", st.sac.q_loss, st.latent.dynamics, st.latent.bisim,
                  st.elbo.total, ood_text.c_str());
      std::fflush(stdout);
      write_summary(secs);
    }
    if (o.checkpoint_every > 0 && (trainer.iteration() % o.checkpoint_every == 0 || done)) checkpoint();
  }
  const double secs = elapsed();
  sb::write_file_atomically(fs::path(o.out) / "eval.csv", csv);
  sb::write_file_atomically(fs::path(o.out) / "metrics.jsonl", metrics);
  write_summary(secs);
  const double iters = std::max(1.0, double(trainer.iteration()));
  std::printf("done: %ld iterations in %.1f s (per iteration: collection %.2f s, RL updates %.2f s, VAE updates %.2f s); "
              "results in %s\n", long(trainer.iteration()), secs, collect / iters, rl / iters, vae / iters, o.out.c_str());
  return 0;
}

}  // namespace example
