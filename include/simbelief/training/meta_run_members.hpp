// SPDX-License-Identifier: MIT
/// @file
/// @brief MetaRun's longer members: the training loop, evaluations, progress lines, checkpoints
/// and summary.json (included by training/meta_run.hpp).
#pragma once
#include <simbelief/training/meta_run.hpp>

namespace simbelief {

template <class Trainer>
void MetaRun<Trainer>::write_summary(double seconds) {
  JsonValue ood = JsonValue::object();
  for (const auto& [name, r] : last_ood_) {
    JsonValue& entry = ood[name];
    entry["success"] = r.success;
    entry["return"] = r.return_mean;
  }
  JsonValue s = JsonValue::object();
  s["algorithm"] = config_.algorithm;
  s["variant"] = config_.variant;
  s["preset"] = config_.preset;
  s["seed"] = config_.seed;
  s["iterations"] = trainer_.iteration();
  s["env_steps"] = trainer_.env_steps();
  s["wall_seconds"] = seconds;
  s["eval_success"] = last_eval_.success;
  s["eval_return"] = last_eval_.return_mean;
  s["train_success"] = last_train_.success;
  s["train_return"] = last_train_.return_mean;
  s["ood"] = ood;
  s["seconds_collection"] = collect_;
  s["seconds_rl_updates"] = rl_;
  s["seconds_vae_updates"] = vae_;
  s["ablation"] = config_.ablation;
  write_file_atomically(config_.out / "summary.json", s.dump(2) + "\n");
}

template <class Trainer>
void MetaRun<Trainer>::checkpoint() {
  std::stringstream log;
  OutputArchive log_ar(log);
  const double before = elapsed_before_;
  elapsed_before_ = elapsed();  // stored as the elapsed time at this checkpoint
  ResultsArchive<OutputArchive> results{log_ar};
  archive_results(results);
  elapsed_before_ = before;
  std::filesystem::create_directories(config_.out / "checkpoints");
  const std::string results_text = std::move(log).str();
  write_file_atomically(checkpoint_path(config_.out), [&](std::ostream& os) {
    CheckpointStreamWriter writer(os, 3);
    writer.section("config", document_);
    writer.section("trainer", [&](std::ostream& state) {
      OutputArchive ar(state);
      ar("trainer", trainer_);
    });
    writer.section("results", results_text);
    writer.finish();
  });
}

template <class Trainer>
void MetaRun<Trainer>::print_progress_line(bool terminal, double seconds) {
  const long it = long(trainer_.iteration()), total = long(trainer_.config().iterations);
  const long steps = long(trainer_.env_steps());
  const double per = seconds / double(std::max<long>(1, it));
  // Before the first evaluation there is no success to show: "-", not a misleading 0.00. The
  // eval rows of eval.csv (restored on resume) say whether one has happened.
  char last[16] = "-";
  if (csv_.find(",eval,") != std::string::npos) std::snprintf(last, sizeof last, "%.2f", last_eval_.success);
  // steps/s is the rate since the previous line, not the mean since the start, which the
  // initial pool (collected in seconds, no updates) inflates for hours.
  std::printf("%s  iter %ld/%ld | %ld steps | %.0f steps/s | ETA %.0f s | last eval %s%s", terminal ? "\r" : "", it,
              total, steps, double(steps - last_line_steps_) / std::max(seconds - last_line_at_, 1e-9),
              per * double(total - it), last, terminal ? "   " : "\n");
  std::fflush(stdout);
  last_line_at_ = seconds;
  last_line_steps_ = steps;
}

template <class Trainer>
void MetaRun<Trainer>::evaluate_now(bool terminal) {
  if (terminal) std::printf("\r");
  const double secs = elapsed();
  const long it = long(trainer_.iteration()), steps = long(trainer_.env_steps());
  const Index n_episodes = trainer_.config().wrapper.episodes_per_task;
  BeliefDump dump;
  BeliefDump* d = config_.dump_beliefs ? &dump : nullptr;
  const Tasks& tasks = trainer_.tasks();
  last_train_ = trainer_.evaluate(train_list_);
  last_eval_ = evaluate_split(tasks, trainer_.evaluation_rng(), n_episodes, d, it, "eval");
  csv_ += eval_csv_row(it, steps, secs, "train", last_train_);
  csv_ += eval_csv_row(it, steps, secs, "eval", last_eval_);
  std::string ood_text;
  for (const auto& [name, set] : ood_) {
    const auto r = evaluate_split(set, trainer_.evaluation_rng(), n_episodes, d, it, "ood-" + name);
    last_ood_[name] = r;
    csv_ += eval_csv_row(it, steps, secs, "ood_" + name, r);
    char buf[96];
    std::snprintf(buf, sizeof buf, " | ood %s %.2f", name.c_str(), r.success);
    ood_text += buf;
  }
  if (d) {
    char name[48];
    std::snprintf(name, sizeof name, "beliefs_iter%06ld.csv", it);
    std::filesystem::create_directories(config_.out / "dumps");
    write_file_atomically(config_.out / "dumps" / name, dump.text());
  }
  write_file_atomically(config_.out / "eval.csv", csv_);
  std::printf("iter %5ld | steps %9ld | %7.1f s | success train %.2f eval %.2f | return/ep eval", it, steps, secs,
              last_train_.success, last_eval_.success);
  for (double v : last_eval_.episode_returns) std::printf(" %.2f", v);
  print_losses(trainer_.last_stats());
  std::printf("%s\n", ood_text.c_str());
  std::fflush(stdout);
  last_line_at_ = elapsed();
  last_line_steps_ = steps;
  write_summary(secs);
}

template <class Trainer>
void MetaRun<Trainer>::run_loop() {
  const Tasks& tasks = trainer_.tasks();
  // The train split is evaluated on as many of its tasks as the eval split has.
  const auto& train_ids = tasks.train_tasks();
  const std::size_t n = std::min(tasks.eval_tasks().size(), train_ids.size());
  train_list_ = trainer_.task_list(tasks, std::vector<Index>(train_ids.begin(), train_ids.begin() + long(n)));
  start_ = std::chrono::steady_clock::now();
  const bool terminal = is_terminal(stdout);
  bool done = trainer_.iteration() >= trainer_.config().iterations;
  // Redirected output (a log file, a pipe) gets no live line but a plain one at most every
  // progress_every seconds, so that a long stretch between evaluations still shows progress.
  last_line_at_ = elapsed();
  last_line_steps_ = long(trainer_.env_steps());
  while (!done) {
    done = trainer_.step();
    const auto& st = trainer_.last_stats();
    collect_ += st.collection_seconds;
    rl_ += st.rl_seconds;
    vae_ += st.vae_seconds;
    metrics_ += metrics_line(st);
    write_file_atomically(config_.out / "metrics.jsonl", metrics_);  // a killed run keeps every finished iteration
    if (!st.finite) std::printf("warning: non-finite values in iteration %ld\n", long(st.iteration));
    const bool evaluating = trainer_.iteration() % config_.eval_every == 0 || done;
    if (const double secs = elapsed();
        terminal || (!evaluating && secs - last_line_at_ >= config_.progress_every))
      print_progress_line(terminal, secs);
    if (evaluating) evaluate_now(terminal);
    if (config_.checkpoint_every > 0 && (trainer_.iteration() % config_.checkpoint_every == 0 || done)) checkpoint();
  }
  const double secs = elapsed();
  write_file_atomically(config_.out / "eval.csv", csv_);
  write_file_atomically(config_.out / "metrics.jsonl", metrics_);
  write_summary(secs);
  if (!config_.export_policy.empty()) export_trained_policy(trainer_, config_.export_policy);
  const double iters = std::max(1.0, double(trainer_.iteration()));
  std::printf("done: %ld iterations in %.1f s (per iteration: collection %.2f s, RL updates %.2f s, VAE updates %.2f s); "
              "results in %s\n", long(trainer_.iteration()), secs, collect_ / iters, rl_ / iters, vae_ / iters,
              config_.out.c_str());
}

}  // namespace simbelief
