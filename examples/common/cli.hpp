// SPDX-License-Identifier: MIT
// The examples' flags on CLI11: the driver's flags (struct Cli, parse_cli, used by meta_run.hpp) and
// the helpers the smaller examples share. Every error names the flag and the value and exits with
// status 2; --help prints CLI11's help and exits 0. See docs/workflow.md.
#pragma once
#include <simbelief/core/checkpoint.hpp>

#include <CLI/CLI.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace example {
namespace sb = simbelief;
namespace fs = std::filesystem;

// Defined in meta_run.hpp (parse_cli, a template, uses them; the smaller examples do not).
inline const std::vector<std::string>& ablations();
inline const std::vector<std::string>& algorithms();
inline fs::path resolve_checkpoint(const std::string& path);

/// The flags that are not part of the config.
struct Cli {
  std::string out;
  bool overwrite = false;
  std::string config_file;
  bool dump_config = false;
  std::string resume;
  std::string eval_only;
  long episodes = -1;  ///< eval-only: episodes per meta-episode (-1: the trained N)
  std::string export_policy;
  long progress_every = 60;  ///< seconds between plain progress lines when stdout is not a terminal (0: every iteration)
  // Config overrides given as flags (they replace the file's values).
  std::optional<std::string> preset, algorithm, ablation, products;
  std::optional<std::uint64_t> seed;
  std::optional<long> iterations, eval_every, threads, rl_updates, vae_updates, checkpoint_every;
  bool dump_beliefs = false;
  std::map<std::string, std::vector<std::string>> env_values;
};

/// A usage error: the message and a pointer to --help (and the environment flags' usage, when
/// given), exit status 2.
[[noreturn]] inline void fail(const std::string& program, const std::string& message, const std::string& env_usage = "") {
  std::cerr << program << ": " << message << "\n";
  if (!env_usage.empty()) std::cerr << "environment flags: " << env_usage << "\n";
  std::cerr << "(" << program << " --help lists the flags)\n";
  std::exit(2);
}

/// A bad flag value, thrown from an option's callback; the message names the flag and the value.
struct FlagError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

inline std::string invalid_value(const std::string& flag, const std::string& v, const std::string& expected) {
  return "invalid value '" + v + "' for " + flag + " (" + expected + ")";
}

/// Decimal digits with an optional '-' (std::from_chars: no '+', no spaces), in [lo, hi].
inline long parse_integer(const std::string& flag, const std::string& v, long lo,
                          long hi = std::numeric_limits<long>::max(), const std::string& note = "") {
  long x = 0;
  const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), x);
  if (ec != std::errc() || end != v.data() + v.size() || x < lo || x > hi) {
    const std::string range = hi == std::numeric_limits<long>::max()
                                  ? "an integer >= " + std::to_string(lo)
                                  : "an integer from " + std::to_string(lo) + " to " + std::to_string(hi);
    throw FlagError(invalid_value(flag, v, range + note));
  }
  return x;
}

/// A positive finite number (for environment flags; std::from_chars: no sign, no spaces).
inline double parse_positive(const std::string& flag, const std::string& v) {
  double r = 0;
  const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), r);
  if (ec == std::errc() && end == v.data() + v.size() && r > 0 && std::isfinite(r)) return r;
  throw std::invalid_argument(invalid_value(flag, v, "a positive number"));
}

/// A finite number (std::from_chars: '-' but no '+', no spaces).
inline double parse_finite(const std::string& flag, const std::string& v) {
  double r = 0;
  const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), r);
  if (ec == std::errc() && end == v.data() + v.size() && std::isfinite(r)) return r;
  throw FlagError(invalid_value(flag, v, "a finite number"));
}

/// A path flag's value: an empty one would silently mean "the default" or the current folder.
inline std::string non_empty(const std::string& flag, const std::string& v) {
  if (v.empty()) throw FlagError(invalid_value(flag, v, "a non-empty path"));
  return v;
}

/// Whether `v` is one of `names`.
inline bool listed(const std::string& v, const std::vector<std::string>& names) {
  return std::find(names.begin(), names.end(), v) != names.end();
}

inline std::string one_of(const std::string& flag, const std::string& v, const std::vector<std::string>& names) {
  std::string list;
  for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
  if (!listed(v, names)) throw FlagError(invalid_value(flag, v, "one of " + list));
  return v;
}

inline std::string joined(const std::vector<std::string>& names, const char* separator) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : separator) + n;
  return s;
}

/// A flag that takes one value, checked and stored by `set` (which throws FlagError).
inline CLI::Option* value_flag(CLI::App& app, const std::string& flag, const std::string& type, const std::string& help,
                               std::function<void(const std::string&)> set) {
  return app.add_option_function<std::string>(flag, std::move(set), help)->type_name(type);
}
inline CLI::Option* integer_flag(CLI::App& app, const std::string& flag, const std::string& type, const std::string& help,
                                 std::function<void(long)> set, long lo, long hi = std::numeric_limits<long>::max(),
                                 const std::string& note = "") {
  return value_flag(app, flag, type, help,
                    [flag, lo, hi, note, set](const std::string& v) { set(parse_integer(flag, v, lo, hi, note)); });
}
inline CLI::Option* path_flag(CLI::App& app, const std::string& flag, const std::string& type, const std::string& help,
                              std::string& target) {
  return value_flag(app, flag, type, help, [flag, &target](const std::string& v) { target = non_empty(flag, v); });
}
/// A switch; given twice it is an error, like every flag that is not repeatable.
inline CLI::Option* switch_flag(CLI::App& app, const std::string& flag, const std::string& help, bool& target) {
  return app.add_flag(flag, target, help)->multi_option_policy(CLI::MultiOptionPolicy::Throw);
}

/// An App with -h/--help that leaves unknown flags and stray values to parse_flags (so that its
/// message names them).
inline void prepare_app(CLI::App& app) {
  app.set_help_flag("-h,--help", "print this help and exit");
  app.allow_extras();
}

/// Parses the flags: --help prints the help and exits 0; an error prints a message that names the
/// flag (and the value) and exits 2. `reword`, when given, may word a CLI11 error for the program
/// (empty: the default message).
inline void parse_flags(CLI::App& app, int argc, char** argv, const std::string& program,
                        const std::function<std::string(const CLI::ParseError&)>& reword = {}) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    std::exit(app.exit(e));
  } catch (const FlagError& e) {
    fail(program, e.what());
  } catch (const CLI::ParseError& e) {
    std::string message = reword ? reword(e) : "";
    if (message.empty()) {
      message = e.what();
      // CLI11's count errors start with the option's name: say which of the two it is.
      if (dynamic_cast<const CLI::ArgumentMismatch*>(&e)) {
        const CLI::Option* opt = app.get_option_no_throw(message.substr(0, message.find(':')));
        if (opt && opt->count() > 1 && opt->get_items_expected_max() <= 1)  // a switch or a one-value flag
          message = opt->get_name() + " given " + std::to_string(opt->count()) + " times (it is not repeatable)";
        else if (opt) message = "missing value after " + opt->get_name();
      }
    }
    fail(program, message);
  }
  const std::vector<std::string> rest = app.remaining();
  if (!rest.empty()) {
    const std::string& a = rest.front();
    if (a.size() > 1 && a[0] == '-') fail(program, "unknown flag " + a.substr(0, a.find('=')));
    fail(program, "unexpected argument '" + a + "' (every value follows its flag)");
  }
}

/// --checkpoint-digest: a checksum of the training state in a checkpoint (tests compare runs with it).
[[noreturn]] inline void print_checkpoint_digest(const std::string& program, const fs::path& checkpoint) {
  try {
    sb::CheckpointReader reader(checkpoint);
    std::uint64_t digest = sb::fnv1a64(std::string());
    reader.read("trainer", [&](std::istream& is) {
      std::vector<char> chunk(std::size_t(1) << 16);
      while (is.read(chunk.data(), std::streamsize(chunk.size())) || is.gcount() > 0)
        digest = sb::fnv1a64(chunk.data(), std::size_t(is.gcount()), digest);
    });
    std::printf("trainer %016llx\n", static_cast<unsigned long long>(digest));
    std::exit(0);
  } catch (const std::exception& e) {
    fail(program, e.what());
  }
}

/// The driver's flags. Ex is an Example (meta_run.hpp): its program, presets and environment flags.
template <class Ex>
Cli parse_cli(int argc, char** argv, const Ex& ex) {
  const std::string& program = ex.program;
  Cli c;
  std::vector<std::string> presets;
  for (const auto& p : ex.presets) presets.push_back(p.first);
  std::string native_for;  // the baselines with a native preset here
  auto add_native = [&native_for](const std::string& name) { native_for += (native_for.empty() ? "" : ", ") + name; };
  for (const auto& p : ex.native_presets) add_native(p.first);
  if (ex.pearl_native) add_native("pearl");
  if (ex.rl2_native) add_native("rl2");
  if (ex.metacure_native) add_native("metacure");
  if (!native_for.empty()) presets.push_back("native");
  CLI::App app("Trains and evaluates SimBelief, or a baseline, on " + ex.environment + " (docs/workflow.md).", program);
  prepare_app(app);
  value_flag(app, "--algorithm", joined(algorithms(), "|"),
             "the method: SimBelief (default) or a baseline in its off-policy form (docs/baselines.md)",
             [&c](const std::string& v) { c.algorithm = one_of("--algorithm", v, algorithms()); });
  value_flag(app, "--preset", joined(presets, "|"),
             "the preset (default " + presets.front() + "; a baseline gets SimBelief's values with its own learner" +
                 (native_for.empty() ? std::string(")") : ", or with native its own values: " + native_for + ")"),
             [&c, presets](const std::string& v) { c.preset = one_of("--preset", v, presets); });
  integer_flag(app, "--seed", "S", "the seed: task set, initialisation, training (default 1)",
               [&c](long v) { c.seed = std::uint64_t(v); }, 0);
  integer_flag(app, "--iterations", "N", "training iterations (default: the preset's)", [&c](long v) { c.iterations = v; }, 1);
  integer_flag(app, "--eval-every", "K", "evaluate every K iterations (default: the preset's)",
               [&c](long v) { c.eval_every = v; }, 1);
  integer_flag(app, "--threads", "N", "threads, 1 to 256 (default 2; results are the same for every count)",
               [&c](long v) { c.threads = v; }, 1, 256, "; results are the same for every count");
  path_flag(app, "--out", "DIR", "the run's folder (default " + ex.default_out + "; --eval-only: RUN/eval_only_<K>ep)", c.out);
  switch_flag(app, "--overwrite", "write into an existing, non-empty --out (and over an --export-policy file)", c.overwrite);
  value_flag(app, "--ablation", joined(ablations(), "|"), "switch off or move a part of the method (default none)",
             [&c](const std::string& v) { c.ablation = one_of("--ablation", v, ablations()); });
  CLI::Option* config = path_flag(app, "--config", "FILE", "the run's config (a config.json); flags override it", c.config_file);
  switch_flag(app, "--dump-config", "print the effective config as JSON and exit (writes no run folder)", c.dump_config);
  switch_flag(app, "--dump-beliefs", "per-step trajectories and beliefs at every evaluation (DIR/dumps/)", c.dump_beliefs);
  integer_flag(app, "--checkpoint-every", "K", "write DIR/checkpoints/latest.ckpt every K iterations (default: never)",
               [&c](long v) { c.checkpoint_every = v; }, 1);
  CLI::Option* resume = path_flag(app, "--resume", "DIR", "continue the run in DIR from its checkpoint", c.resume);
  CLI::Option* eval_only = path_flag(app, "--eval-only", "CHECKPOINT|RUN_DIR",
                                     "evaluate a checkpoint (a file, or a run folder's latest) and exit", c.eval_only);
  CLI::Option* episodes = integer_flag(app, "--episodes", "K", "--eval-only: episodes per meta-episode (default: the trained N)",
                                       [&c](long v) { c.episodes = v; }, 1);
  std::string digest;
  path_flag(app, "--checkpoint-digest", "DIR", "print a checksum of the training state in DIR's checkpoint and exit", digest);
  path_flag(app, "--export-policy", "FILE", "also write the policy as a C++ header (docs/export.md)", c.export_policy);
  integer_flag(app, "--rl-updates", "N", "RL updates per iteration (default: the preset's)", [&c](long v) { c.rl_updates = v; }, 0);
  integer_flag(app, "--vae-updates", "N", "VAE updates per iteration (default: the preset's)", [&c](long v) { c.vae_updates = v; }, 0);
  integer_flag(app, "--progress-every", "SECONDS",
               "not a terminal: a plain progress line at most this often (default 60; 0: every iteration)",
               [&c](long v) { c.progress_every = v; }, 0);
  value_flag(app, "--products", "float32|bfloat16", "precision of the RL updates' products (bfloat16 needs AVX512-BF16)",
             [&c](const std::string& v) { c.products = one_of("--products", v, {"float32", "bfloat16"}); });
  for (const std::string& flag : ex.env_flags) {
    // Repeatable, one value per occurrence; the example's apply_env_flag checks the values.
    app.add_option_function<std::vector<std::string>>(flag, [&c, flag](const std::vector<std::string>& v) { c.env_values[flag] = v; },
                                                      "an environment flag, repeatable (below)")
        ->type_name("VALUE")
        ->allow_extra_args(false);
  }
  if (!ex.env_usage.empty()) app.footer("Environment flags:\n  " + ex.env_usage);
  resume->excludes(eval_only)->excludes(config);
  eval_only->excludes(config);
  episodes->needs(eval_only);
  parse_flags(app, argc, argv, program, [](const CLI::ParseError& e) -> std::string {
    if (dynamic_cast<const CLI::ExcludesError*>(&e))
      return "--resume, --eval-only and --config exclude each other (a checkpoint holds its config)";
    if (dynamic_cast<const CLI::RequiresError*>(&e)) return "--episodes is for --eval-only";
    return "";
  });
  if (!digest.empty()) print_checkpoint_digest(program, resolve_checkpoint(digest));
  return c;
}

}  // namespace example
