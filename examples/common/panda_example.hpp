// SPDX-License-Identifier: MIT
// The three Panda examples (panda_reach, panda_push, panda_pick_and_place) on the shared Example driver
// (meta_run.hpp): presets (include/simbelief/presets/panda.hpp), the "tasks" part of config.json per
// backend, the --backend dispatch (the backend picks the C++ task type, so it is read before the driver
// runs: from --backend, else from the --config file or the checkpoint of --resume / --eval-only, else
// the program's default), and `--baselines` (random, zero-action and scripted success on the seed's
// eval tasks).
#pragma once
#include "meta_run.hpp"

#include <simbelief/env/panda/kinematic_reach.hpp>
#include <simbelief/env/panda/scripted_policies.hpp>
#include <simbelief/presets/panda.hpp>
#if defined(SIMBELIEF_WITH_BULLET) && SIMBELIEF_WITH_BULLET
#include <simbelief/adapters/bullet/bullet.hpp>
#endif
#if defined(SIMBELIEF_WITH_MUJOCO) && SIMBELIEF_WITH_MUJOCO
#include <simbelief/adapters/mujoco/panda.hpp>
#endif

#include <cstdio>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace panda_example {
namespace sb = simbelief;
namespace pa = simbelief::panda;
using example::Json;

// The task a program runs and its presets (docs/algorithm.md §7 panda columns).
using Task = sb::presets::panda::Task;

// ---- the "tasks" part of config.json ----
/// The environment part of an example's config: the backend's name and the task set's Config.
template <class TasksT>
struct PandaEnv {
  std::string backend;
  typename TasksT::Config tasks{};
};
template <class T>
struct is_panda_env : std::false_type {};
template <class T>
struct is_panda_env<PandaEnv<T>> : std::true_type {};

template <class V, class B>
  requires std::same_as<std::remove_const_t<B>, pa::KinematicBackendConfig>
void describe_backend(V& v, B& b) {
  v("substeps", b.substeps);
  v("substep_dt", b.substep_dt);
  v("position_gain", b.position_gain);
}
#if defined(SIMBELIEF_WITH_BULLET) && SIMBELIEF_WITH_BULLET
// Every scalar field of BulletBackendConfig (hand_half_extents, an array, keeps its default).
template <class V, class B>
  requires std::same_as<std::remove_const_t<B>, pa::BulletBackendConfig>
void describe_backend(V& v, B& b) {
  v("substeps", b.substeps);
  v("substep_dt", b.substep_dt);
  v("solver_iterations", b.solver_iterations);
  v("gravity", b.gravity);
  v("position_gain", b.position_gain);
  v("velocity_gain", b.velocity_gain);
  v("joint_limits", b.joint_limits);
  v("link_collider_radius", b.link_collider_radius);
  v("link_inertia_radius", b.link_inertia_radius);
  v("link_inertia_length", b.link_inertia_length);
  v("hand_box_offset", b.hand_box_offset);
  v("link_linear_damping", b.link_linear_damping);
  v("link_angular_damping", b.link_angular_damping);
  v("cube_linear_damping", b.cube_linear_damping);
  v("cube_angular_damping", b.cube_angular_damping);
  v("scene_friction", b.scene_friction);
  v("link_friction", b.link_friction);
  v("collision_margin", b.collision_margin);
}
#endif
#if defined(SIMBELIEF_WITH_MUJOCO) && SIMBELIEF_WITH_MUJOCO
// Every scalar field of MujocoBackendConfig (contact_solref, contact_solimp and hand_half_extents,
// arrays, keep their defaults).
template <class V, class B>
  requires std::same_as<std::remove_const_t<B>, pa::MujocoBackendConfig>
void describe_backend(V& v, B& b) {
  v("substeps", b.substeps);
  v("substep_dt", b.substep_dt);
  v("gravity", b.gravity);
  v("implicit_integrator", b.implicit_integrator);
  v("gravity_compensation", b.gravity_compensation);
  v("arm_kp", b.arm_kp);
  v("arm_kv", b.arm_kv);
  v("arm_armature", b.arm_armature);
  v("arm_damping", b.arm_damping);
  v("finger_kp", b.finger_kp);
  v("finger_kv", b.finger_kv);
  v("finger_armature", b.finger_armature);
  v("finger_damping", b.finger_damping);
  v("solver_iterations", b.solver_iterations);
  v("elliptic_cone", b.elliptic_cone);
  v("impratio", b.impratio);
  v("contact_condim", b.contact_condim);
  v("table_friction", b.table_friction);
  v("cube_friction", b.cube_friction);
  v("pad_friction", b.pad_friction);
  v("link_friction", b.link_friction);
  v("torsional_friction", b.torsional_friction);
  v("link_collider_radius", b.link_collider_radius);
  v("link_inertia_radius", b.link_inertia_radius);
  v("link_inertia_length", b.link_inertia_length);
  v("hand_box_offset", b.hand_box_offset);
}
#endif

template <class V, class C>
  requires is_panda_env<std::remove_const_t<C>>::value
void describe(V& v, C& c) {
  v("backend", c.backend);
  v("num_tasks", c.tasks.num_tasks);
  v("num_train", c.tasks.num_train);
  v("num_eval", c.tasks.num_eval);
  auto& env = c.tasks.env;
  v("goal_in_obs", env.goal_in_obs);
  v("distance_threshold", env.distance_threshold);
  v("episode_length", env.episode_length);
  v("obs_position_scale", env.obs_position_scale);
  v("ee_step", env.action.ee_step);
  if constexpr (std::same_as<std::remove_cvref_t<decltype(env)>, pa::PickAndPlaceConfig>) {
    v("finger_step", env.action.finger_step);
  }
  v("min_target_z", env.action.min_target_z);
  v("ik_damping", env.action.ik.damping);
  v("ik_max_iterations", env.action.ik.max_iterations);
  v("ik_position_tolerance", env.action.ik.position_tolerance);
  v("ik_orientation_tolerance", env.action.ik.orientation_tolerance);
  if constexpr (requires { env.z_remap; }) v("z_remap", env.z_remap);
  describe_backend(v, c.tasks.backend);
}

// ---- scripted policies of the baselines ----
template <class Env>
Eigen::VectorXd scripted_action(const Env& e) {
  if constexpr (std::same_as<typename Env::Config, pa::PickAndPlaceConfig>) {
    return pa::scripted_pick_and_place_action(e.ee_position(), e.finger_width(), e.backend().object_state().position,
                                              e.goal());
  } else if constexpr (std::same_as<typename Env::Config, pa::PushConfig>) {
    return pa::scripted_push_action(e.ee_position(), e.backend().object_state().position, e.goal());
  } else {
    return pa::scripted_reach_action(e.ee_position(), e.goal());
  }
}

// Success (goal held after any step, as MetaTrainer::evaluate counts it) of a policy over the eval
// tasks, one meta-episode of N episodes each.
template <class Tasks, class Policy>
double baseline_success(const Tasks& tasks, sb::Index episodes, sb::Rng& rng, Policy&& policy) {
  using Env = typename Tasks::Environment;
  sb::BamdpWrapper<Env> env(tasks.make_environment(), {.episodes_per_task = episodes});
  double successes = 0;
  Eigen::VectorXd a(env.inner().action_dim());
  for (sb::Index id : tasks.eval_tasks()) {
    env.set_task(tasks.task(id));
    env.reset(rng);
    bool success = false;
    while (!env.done()) {
      policy(env.inner(), a, rng);
      success = env.step(a).success || success;
    }
    successes += success ? 1.0 : 0.0;
  }
  return successes / double(tasks.eval_tasks().size());
}

/// What a program supplies.
struct Spec {
  std::string program;       ///< e.g. "panda_push"
  std::string environment;   ///< config.json's "environment", e.g. "PandaPush"
  std::string default_out;   ///< e.g. "results/panda_push"
  Task task = Task::reach;
  std::string default_backend;
  std::vector<std::string> backends;  ///< the names this build accepts
  std::string usage;         ///< the environment flags' usage line
};

/// The physics backends this build has, in default order: bullet (-DSIMBELIEF_WITH_BULLET=ON), then
/// mujoco (-DSIMBELIEF_WITH_MUJOCO=ON).
inline std::vector<std::string> physics_backends() {
  std::vector<std::string> names;
#if defined(SIMBELIEF_WITH_BULLET) && SIMBELIEF_WITH_BULLET
  names.push_back("bullet");
#endif
#if defined(SIMBELIEF_WITH_MUJOCO) && SIMBELIEF_WITH_MUJOCO
  names.push_back("mujoco");
#endif
  return names;
}

/// `--baselines [--seed S]`: the random, zero-action and scripted policies on the seed's eval tasks
/// (with N of the reference preset), one JSON line.
template <class Tasks>
int print_baselines(const Spec& spec, const std::string& backend, std::uint64_t seed,
                    const typename Tasks::Config& config) {
  using Env = typename Tasks::Environment;
  using TrainerConfig = typename sb::MetaTrainer<Tasks>::Config;
  sb::Rng task_rng(seed);
  const Tasks tasks(config, task_rng);
  sb::Rng rng(seed + 2);
  const sb::Index n = sb::presets::panda::reference<TrainerConfig>(spec.task).wrapper.episodes_per_task;
  const double random = baseline_success(tasks, n, rng, [](const Env&, Eigen::VectorXd& a, sb::Rng& r) {
    for (sb::Index d = 0; d < a.size(); ++d) a(d) = sb::uniform(r, -1.0, 1.0);
  });
  const double idle = baseline_success(tasks, n, rng, [](const Env&, Eigen::VectorXd& a, sb::Rng&) { a.setZero(); });
  const double scripted = baseline_success(tasks, n, rng, [](const Env& e, Eigen::VectorXd& a, sb::Rng&) {
    a = scripted_action(e);
  });
  std::printf("{\"seed\": %llu, \"backend\": \"%s\", \"eval_tasks\": %zu, \"episodes_per_task\": %ld, \"random\": %.4f, "
              "\"zero_action\": %.4f, \"scripted\": %.4f}\n",
              static_cast<unsigned long long>(seed), backend.c_str(), tasks.eval_tasks().size(), long(n), random, idle,
              scripted);
  return 0;
}

/// The backend a run uses: --backend, else the --config file's or the --resume / --eval-only
/// checkpoint's tasks.backend, else `fallback`. Unreadable sources give `fallback` (the driver then
/// reports them properly).
inline std::string backend_from_args(int argc, char** argv, const std::string& fallback) {
  std::string config_file, checkpoint;
  for (int i = 1; i + 1 < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--backend") return argv[i + 1];
    if (flag == "--config") config_file = argv[i + 1];
    if (flag == "--resume") checkpoint = example::run_checkpoint_path(argv[i + 1]).string();
    if (flag == "--eval-only") checkpoint = example::resolve_checkpoint(argv[i + 1]).string();
  }
  try {
    Json doc;
    if (!config_file.empty()) {
      std::ifstream in(config_file);
      if (!in) return fallback;
      doc = Json::parse(in);
    } else if (!checkpoint.empty()) {
      sb::CheckpointReader reader(checkpoint);
      if (!reader.contains("config")) return fallback;
      doc = Json::parse(reader.text("config"));
    } else {
      return fallback;
    }
    if (doc.is_object() && doc.contains("tasks") && doc["tasks"].is_object() && doc["tasks"].contains("backend") &&
        doc["tasks"]["backend"].is_string())
      return doc["tasks"]["backend"].get<std::string>();
  } catch (const std::exception&) {
  }
  return fallback;
}

inline std::string backend_error(const Spec& spec, const std::string& where, const std::string& name) {
  std::string names;
  for (const auto& b : spec.backends) names += (names.empty() ? "" : ", ") + b;
  std::string why = "this build has: " + names;
  if (name == "bullet") why += " (configure with -DSIMBELIEF_WITH_BULLET=ON for bullet)";
  if (name == "mujoco") why += " (configure with -DSIMBELIEF_WITH_MUJOCO=ON for mujoco)";
  return where + " '" + name + "': " + why;
}

/// Runs the Example driver with the task type of `backend`.
template <class Tasks>
int run(int argc, char** argv, const Spec& spec, const std::string& backend) {
  using Env = PandaEnv<Tasks>;
  using TrainerConfig = typename sb::MetaTrainer<Tasks>::Config;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--baselines") == 0) {
      // Its own few flags (CLI11, like the driver's): the seed, the backend (already chosen) and --z-remap.
      std::uint64_t seed = 1;
      typename Tasks::Config config{};
      bool baselines = false;
      CLI::App app(spec.program + " --baselines: the random, zero-action and scripted policies' success on the "
                   "seed's eval tasks",
                   spec.program);
      example::prepare_app(app);
      example::switch_flag(app, "--baselines", "print the baselines (one JSON line) and exit", baselines);
      example::integer_flag(app, "--seed", "S", "the seed of the task set (default 1)",
                            [&seed](long v) { seed = std::uint64_t(v); }, 0);
      example::value_flag(app, "--backend", example::joined(spec.backends, "|"), "the backend (default " +
                          spec.default_backend + ")", [](const std::string&) {});
      if constexpr (requires { config.env.z_remap; }) {
        example::value_flag(app, "--z-remap", "on|off", "the z remap of the action (default on)", [&config](const std::string& v) {
          config.env.z_remap = example::one_of("--z-remap", v, {"on", "off"}) == "on";
        });
      }
      example::parse_flags(app, argc, argv, spec.program);
      return print_baselines<Tasks>(spec, backend, seed, config);
    }
  }
  example::Example<Tasks, Env> ex;
  ex.program = spec.program;
  ex.environment = spec.environment;
  ex.default_out = spec.default_out;
  const Task task = spec.task;
  ex.presets = {{"fast", [task] { return sb::presets::panda::fast<TrainerConfig>(task); }},
                {"reference", [task] { return sb::presets::panda::reference<TrainerConfig>(task); }}};
  ex.default_eval_every = [](const std::string&) { return 10L; };  // log_interval 10
  ex.env.backend = backend;
  ex.env_flags = {"--backend", "--obs-position-scale"};
  if constexpr (requires(typename Tasks::Config c) { c.env.z_remap; }) ex.env_flags.push_back("--z-remap");
  ex.env_usage = spec.usage;
  ex.apply_env_flag = [spec, backend](const std::string& flag, const std::vector<std::string>& values, Env& env) {
    for (const auto& v : values) {
      if (flag == "--obs-position-scale") {
        env.tasks.env.obs_position_scale = example::parse_positive(flag, v);
      } else if (flag == "--z-remap") {
        if (v != "on" && v != "off") throw std::invalid_argument("invalid --z-remap '" + v + "' (on or off)");
        if constexpr (requires { env.tasks.env.z_remap; }) env.tasks.env.z_remap = v == "on";
      } else {
        if (v != backend) throw std::invalid_argument(backend_error(spec, "invalid " + flag, v));
        env.backend = v;
      }
    }
  };
  ex.make_tasks = [spec, backend](const Env& env, sb::Rng& rng) {
    if (env.backend != backend) throw sb::ConfigError(backend_error(spec, "tasks.backend", env.backend));
    return Tasks(env.tasks, rng);
  };
  ex.make_ood = [](const Env&, const Tasks&) { return typename example::Example<Tasks, Env>::OodSets{}; };
  if constexpr (!std::same_as<typename Tasks::Task, Eigen::Vector3d>) {
    // the dumps' task parameters: goal, then the cube's start
    ex.task_parameters = [](const typename Tasks::Task& t) {
      return std::vector<double>{t.goal.x(), t.goal.y(), t.goal.z(), t.object_start.x(), t.object_start.y(),
                                 t.object_start.z()};
    };
  }
  return example::main(argc, argv, ex);
}

}  // namespace panda_example
