// SPDX-License-Identifier: MIT
/// @file
/// @brief WalkerRandParams (Walker-Rand-Params, docs/environments.md §2, §6, §9; docs/algorithm.md §6.4) and its
/// fixed task set WalkerRandParamsTasks, on MuJoCo with the project's walker2d MJCF.
///
/// Reconstructed: the reference's walker is not runnable. The task is the walker's physics, a vector
/// of 65 numbers written into the mjModel at reset: 8 body masses, 8 x 3 body inertias, 9 dof
/// dampings, 8 x 3 geom frictions (WalkerParams; world body and floor included, as in the reference).
/// Task sampling multiplies each base value by an independent log-uniform factor: 1.5^U(-3, 3) for
/// masses, inertias and frictions, 1.3^U(-3, 3) for dampings. mj_setConst is never called (the
/// reference's mujoco-py `setattr` does not), so derived constants keep their compiled values.
///
/// Reward: the paper's sparse target-velocity reward (Appendix E), the same formula as MetaCURE's
/// public `walker_rand_params_wrapper.py` (docs/environments.md §9): with v = (x_after - x_before) / dt,
/// dt = 4 * 0.004 s, r = (0.8 - |v - 1.5|) * [|v - 1.5| <= 0.5] - 1e-3 * |a|^2 (inclusive band, no
/// alive bonus). H = 200. No success criterion (`success` is always false).
///
/// Termination: off by default (as in MetaCURE; the paper is silent). With
/// `terminate_when_fallen`, the dense gym walker's rule ends the episode early when the torso height
/// qpos[1] leaves (0.8, 2.0) or |qpos[2]| >= 1 (the BamdpWrapper then starts the next inner episode).
///
/// Observation (17; the BamdpWrapper appends the done flag): qpos[1:9] ‖ clip(qvel, -10, 10).
/// Reset: `mj_resetData`, qpos = qpos0 + U(-0.005, 0.005) (9 draws), qvel = U(-0.005, 0.005)
/// (9 draws), `mj_forward`.
///
/// Needs the `simbelief::mujoco` CMake target.
#pragma once
#include <simbelief/adapters/mujoco/models.hpp>
#include <simbelief/adapters/mujoco/mujoco_model.hpp>
#include <simbelief/core/concepts.hpp>
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/random.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/env/environment.hpp>
#include <simbelief/env/task_split.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace simbelief {

/// The 65 physics numbers of one walker task, in the order of the reference's task dict.
struct WalkerParams {
  static constexpr Index kBodies = 8;
  static constexpr Index kDofs = 9;
  static constexpr Index kGeoms = 8;
  static constexpr Index kMass = 0;                          ///< body_mass[8]
  static constexpr Index kInertia = kMass + kBodies;         ///< body_inertia[8 x 3]
  static constexpr Index kDamping = kInertia + 3 * kBodies;  ///< dof_damping[9]
  static constexpr Index kFriction = kDamping + kDofs;       ///< geom_friction[8 x 3]
  static constexpr Index kSize = kFriction + 3 * kGeoms;     ///< 65

  std::array<double, kSize> values{};

  double mass(Index body) const { return values[std::size_t(kMass + body)]; }
  double inertia(Index body, Index axis) const { return values[std::size_t(kInertia + 3 * body + axis)]; }
  double damping(Index dof) const { return values[std::size_t(kDamping + dof)]; }
  double friction(Index geom, Index k) const { return values[std::size_t(kFriction + 3 * geom + k)]; }
  bool operator==(const WalkerParams&) const = default;
};
static_assert(WalkerParams::kSize == 65);

/// Configuration of WalkerRandParams. Defaults are the paper's sparse Walker-Rand-Params.
struct WalkerRandParamsConfig {
  Index episode_length = 200;         ///< H: `done` on step H (earlier on a fall if terminate_when_fallen)
  int frame_skip = 4;                 ///< MuJoCo steps per env step (dt = 4 * 0.004 = 0.016 s)
  double target_velocity = 1.5;       ///< v*, fixed: the task is the physics
  double band = 0.5;                  ///< the velocity term is paid while |v - v*| <= band
  double band_reward = 0.8;           ///< inside the band the velocity term is band_reward - |v - v*|
  double ctrl_cost_weight = 1e-3;     ///< control cost weight * |a|^2 is subtracted every step
  double reset_noise = 0.005;         ///< qpos = qpos0 + U(-n, n), qvel = U(-n, n)
  double velocity_clip = 10.0;        ///< the observed qvel is clipped to [-clip, clip]
  bool terminate_when_fallen = false; ///< end the episode when the walker falls (the dense walker's rule)
  double healthy_height_low = 0.8;    ///< fallen: height <= low ...
  double healthy_height_high = 2.0;   ///< ... or height >= high ...
  double healthy_angle = 1.0;         ///< ... or |torso angle| >= this
  std::string model_path{};           ///< empty: the embedded MJCF; else a file with 8 bodies, 8 geoms, nv = 9, nu = 6
  double obs_velocity_scale = 1.0;    ///< the clipped qvel entries are reported times this (> 0; 1 = as specified)
  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, WalkerRandParamsConfig>
  friend void describe(V& v, Self& c) {
    v("episode_length", c.episode_length);
    v("frame_skip", c.frame_skip);
    v("target_velocity", c.target_velocity);
    v("band", c.band);
    v("band_reward", c.band_reward);
    v("ctrl_cost_weight", c.ctrl_cost_weight);
    v("reset_noise", c.reset_noise);
    v("velocity_clip", c.velocity_clip);
    v("terminate_when_fallen", c.terminate_when_fallen);
    v("healthy_height_low", c.healthy_height_low);
    v("healthy_height_high", c.healthy_height_high);
    v("healthy_angle", c.healthy_angle);
    v("model_path", c.model_path);
    v("obs_velocity_scale", c.obs_velocity_scale);
  }
};

/// The planar walker with randomised physics and the sparse target-velocity reward. Copies are deep
/// (each copy owns its model, randomised parameters included).
///
/// `set_task(params)` takes effect at the next `reset`, which writes the 65 numbers into the model.
/// A task with a negative or non-finite entry throws std::invalid_argument from `set_task`.
class WalkerRandParams {
 public:
  using Config = WalkerRandParamsConfig;
  using Task = WalkerParams;

  static constexpr Index kObservationDim = 17;
  static constexpr Index kActionDim = 6;

  explicit WalkerRandParams(Config config = {})
      : config_(validated(config)),
        sim_(detail::load_mujoco_model(config_.model_path, mujoco_models::walker2d_xml, "simbelief_walker2d.xml")) {
    detail::require_model_sizes(sim_, "WalkerRandParams::Config", config_.model_path, 9, 9, 6);
    const mjModel* m = sim_.model();
    if (m->nbody != WalkerParams::kBodies || m->ngeom != WalkerParams::kGeoms) {
      throw ConfigError("WalkerRandParams::Config: model_path must name a model with 8 bodies and 8 geoms, got '" +
                        config_.model_path + "' with " + std::to_string(m->nbody) + " bodies and " +
                        std::to_string(m->ngeom) + " geoms");
    }
    base_ = read_params();
    active_ = base_;
    pending_ = base_;
    dt_ = m->opt.timestep * config_.frame_skip;
    action_low_ = Eigen::VectorXd::Constant(kActionDim, -1.0);
    action_high_ = Eigen::VectorXd::Constant(kActionDim, 1.0);
    obs_ = Eigen::VectorXd::Zero(kObservationDim);
    mj_forward(sim_.model(), sim_.data());
    write_observation();
  }

  Index observation_dim() const { return kObservationDim; }
  Index action_dim() const { return kActionDim; }
  Index episode_length() const { return config_.episode_length; }
  const Eigen::VectorXd& action_low() const { return action_low_; }
  const Eigen::VectorXd& action_high() const { return action_high_; }

  /// Writes the pending task's physics into the model, resets with the reference's noise and returns
  /// the observation.
  const Eigen::VectorXd& reset(Rng& rng) {
    write_params(pending_);
    active_ = pending_;
    mjModel* m = sim_.model();
    mjData* d = sim_.data();
    mj_resetData(m, d);
    const double n = config_.reset_noise;
    for (int i = 0; i < m->nq; ++i) d->qpos[i] = m->qpos0[i] + uniform(rng, -n, n);
    for (int i = 0; i < m->nv; ++i) d->qvel[i] = uniform(rng, -n, n);
    mj_forward(m, d);
    steps_ = 0;
    episode_over_ = false;
    velocity_ = 0;
    write_observation();
    return obs_;
  }

  /// One env step (frame_skip MuJoCo steps). Throws (state unchanged) for a bad action or after the
  /// episode ended.
  StepResult step(const Eigen::VectorXd& action) {
    if (action.size() != kActionDim) {
      throw std::invalid_argument("WalkerRandParams::step: action has size " + std::to_string(action.size()) +
                                  ", expected 6");
    }
    if (!action.allFinite()) {
      throw std::invalid_argument("WalkerRandParams::step: action contains a non-finite value (NaN or Inf)");
    }
    if (episode_over_) {
      throw std::logic_error("WalkerRandParams::step: the episode is over (step " + std::to_string(steps_) + " of " +
                             std::to_string(config_.episode_length) + "); call reset first");
    }
    const mjModel* m = sim_.model();
    mjData* d = sim_.data();
    double control_sq = 0;
    for (int i = 0; i < kActionDim; ++i) {
      const double a = std::clamp(action[i], -1.0, 1.0);
      d->ctrl[i] = a;
      control_sq += a * a;
    }
    const double x_before = d->qpos[0];
    for (int k = 0; k < config_.frame_skip; ++k) mj_step(m, d);
    velocity_ = (d->qpos[0] - x_before) / dt_;
    ++steps_;
    write_observation();
    StepResult result;
    result.reward = reward(velocity_, control_sq);
    result.done = steps_ >= config_.episode_length || (config_.terminate_when_fallen && fallen());
    episode_over_ = result.done;
    return result;
  }

  const Eigen::VectorXd& observation() const { return obs_; }

  /// Stores the physics; they are written into the model at the next reset. Throws
  /// std::invalid_argument for a negative or non-finite entry (naming its index).
  void set_task(const Task& params) {
    for (std::size_t i = 0; i < params.values.size(); ++i) {
      if (!std::isfinite(params.values[i]) || params.values[i] < 0) {
        throw std::invalid_argument("WalkerRandParams::set_task: entry " + std::to_string(i) +
                                    " must be >= 0 and finite, got " + detail::to_text(params.values[i]));
      }
    }
    pending_ = params;
  }

  /// The reward for forward velocity `velocity` and squared action norm `control_sq_norm`:
  /// (band_reward - e) * [e <= band] - ctrl_cost_weight * |a|^2 with e = |v - target_velocity|.
  double reward(double velocity, double control_sq_norm) const {
    const double e = std::abs(velocity - config_.target_velocity);
    const double forward = e <= config_.band ? config_.band_reward - e : 0.0;
    return forward - config_.ctrl_cost_weight * control_sq_norm;
  }

  /// The dense walker's fall test on the current state: height qpos[1] not in (low, high) or
  /// |angle qpos[2]| >= healthy_angle.
  bool fallen() const {
    const double h = sim_.data()->qpos[1];
    const double angle = sim_.data()->qpos[2];
    return !(h > config_.healthy_height_low && h < config_.healthy_height_high && std::abs(angle) < config_.healthy_angle);
  }

  /// The compiled model's physics (every multiplier 1): restores the unrandomised walker.
  const Task& default_task() const { return base_; }
  /// The physics in the model now (the task of the last reset).
  const Task& active_task() const { return active_; }
  /// Forward velocity of the last step (0 after reset).
  double velocity() const { return velocity_; }
  /// Seconds per env step: timestep * frame_skip (0.016 with the embedded model).
  double dt() const { return dt_; }
  Index steps() const { return steps_; }
  const Config& config() const { return config_; }
  const MujocoSim& sim() const { return sim_; }
  MujocoSim& sim() { return sim_; }
  void refresh_observation() { write_observation(); }

 private:
  static Config validated(Config c) {
    const char* where = "WalkerRandParams::Config";
    detail::require(c.episode_length >= 1, where, "episode_length", "must be >= 1", c.episode_length);
    detail::require(c.frame_skip >= 1, where, "frame_skip", "must be >= 1", c.frame_skip);
    detail::require(std::isfinite(c.target_velocity), where, "target_velocity", "must be finite", c.target_velocity);
    detail::require(std::isfinite(c.band) && c.band >= 0, where, "band", "must be >= 0 and finite", c.band);
    detail::require(std::isfinite(c.band_reward), where, "band_reward", "must be finite", c.band_reward);
    detail::require(std::isfinite(c.ctrl_cost_weight) && c.ctrl_cost_weight >= 0, where, "ctrl_cost_weight",
                    "must be >= 0 and finite", c.ctrl_cost_weight);
    detail::require(std::isfinite(c.reset_noise) && c.reset_noise >= 0, where, "reset_noise",
                    "must be >= 0 and finite", c.reset_noise);
    detail::require(detail::finite_positive(c.velocity_clip), where, "velocity_clip", "must be > 0 and finite",
                    c.velocity_clip);
    detail::require(detail::finite_positive(c.obs_velocity_scale), where, "obs_velocity_scale",
                    "must be > 0 and finite", c.obs_velocity_scale);
    detail::require(std::isfinite(c.healthy_height_low), where, "healthy_height_low", "must be finite",
                    c.healthy_height_low);
    detail::require(std::isfinite(c.healthy_height_high) && c.healthy_height_high > c.healthy_height_low, where,
                    "healthy_height_high", "must be finite and > healthy_height_low", c.healthy_height_high);
    detail::require(detail::finite_positive(c.healthy_angle), where, "healthy_angle", "must be > 0 and finite",
                    c.healthy_angle);
    return c;
  }

  Task read_params() const {
    const mjModel* m = sim_.model();
    Task p;
    for (Index i = 0; i < WalkerParams::kBodies; ++i) p.values[std::size_t(WalkerParams::kMass + i)] = m->body_mass[i];
    for (Index i = 0; i < 3 * WalkerParams::kBodies; ++i)
      p.values[std::size_t(WalkerParams::kInertia + i)] = m->body_inertia[i];
    for (Index i = 0; i < WalkerParams::kDofs; ++i) p.values[std::size_t(WalkerParams::kDamping + i)] = m->dof_damping[i];
    for (Index i = 0; i < 3 * WalkerParams::kGeoms; ++i)
      p.values[std::size_t(WalkerParams::kFriction + i)] = m->geom_friction[i];
    return p;
  }

  void write_params(const Task& p) {
    mjModel* m = sim_.model();
    for (Index i = 0; i < WalkerParams::kBodies; ++i) m->body_mass[i] = p.values[std::size_t(WalkerParams::kMass + i)];
    for (Index i = 0; i < 3 * WalkerParams::kBodies; ++i)
      m->body_inertia[i] = p.values[std::size_t(WalkerParams::kInertia + i)];
    for (Index i = 0; i < WalkerParams::kDofs; ++i) m->dof_damping[i] = p.values[std::size_t(WalkerParams::kDamping + i)];
    for (Index i = 0; i < 3 * WalkerParams::kGeoms; ++i)
      m->geom_friction[i] = p.values[std::size_t(WalkerParams::kFriction + i)];
  }

  void write_observation() {
    const mjData* d = sim_.data();
    double* o = obs_.data();
    for (int i = 1; i < 9; ++i) *o++ = d->qpos[i];
    for (int i = 0; i < 9; ++i)
      *o++ = config_.obs_velocity_scale * std::clamp(d->qvel[i], -config_.velocity_clip, config_.velocity_clip);
  }

  Config config_;
  MujocoSim sim_;
  Task base_{};
  Task active_{};
  Task pending_{};
  double dt_ = 0.016;
  Eigen::VectorXd action_low_;
  Eigen::VectorXd action_high_;
  Eigen::VectorXd obs_;
  double velocity_ = 0;
  Index steps_ = 0;
  bool episode_over_ = false;
};

static_assert(Environment<WalkerRandParams>);

/// Configuration of WalkerRandParamsTasks. Defaults are the paper's (120 tasks, 100 / 20,
/// log_scale_limit 3).
struct WalkerRandParamsTasksConfig {
  Index num_tasks = 120;           ///< size of the fixed task set
  Index num_train = 100;           ///< training tasks: the first num_train ids of the split permutation
  Index num_eval = 20;             ///< evaluation tasks: the last num_eval ids (train + eval <= num_tasks)
  double log_scale_limit = 3.0;    ///< exponents ~ U(-limit, limit)
  double mass_base = 1.5;          ///< mass multiplier = mass_base^U(-limit, limit), per body
  double inertia_base = 1.5;       ///< per inertia entry
  double damping_base = 1.3;       ///< per dof
  double friction_base = 1.5;      ///< per friction entry (all 3 per geom, as the reference)
  WalkerRandParamsConfig env{};    ///< configuration of every environment make_environment() returns
  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, WalkerRandParamsTasksConfig>
  friend void describe(V& v, Self& c) {
    v("num_tasks", c.num_tasks);
    v("num_train", c.num_train);
    v("num_eval", c.num_eval);
    v("log_scale_limit", c.log_scale_limit);
    v("mass_base", c.mass_base);
    v("inertia_base", c.inertia_base);
    v("damping_base", c.damping_base);
    v("friction_base", c.friction_base);
    v("env", c.env);
  }
};

/// The fixed, seeded Walker-Rand-Params task set. For each task in order: 8 mass exponents, 24
/// inertia exponents, 9 damping exponents, 24 friction exponents, each U(-limit, limit) (one `uniform`
/// draw each, 65 per task); value = base value * base^exponent. Then the train/eval split by
/// permutation_split. Everything is a function of the Rng state at construction.
class WalkerRandParamsTasks {
 public:
  using Config = WalkerRandParamsTasksConfig;
  using Environment = WalkerRandParams;
  using Task = WalkerParams;

  WalkerRandParamsTasks(Config config, Rng& rng) : config_(validated(config)) {
    const Task base = WalkerRandParams(config_.env).default_task();
    const double lim = config_.log_scale_limit;
    tasks_.reserve(std::size_t(config_.num_tasks));
    for (Index t = 0; t < config_.num_tasks; ++t) {
      Task p = base;
      for (Index i = 0; i < WalkerParams::kSize; ++i) {
        const double b = i < WalkerParams::kInertia   ? config_.mass_base
                         : i < WalkerParams::kDamping  ? config_.inertia_base
                         : i < WalkerParams::kFriction ? config_.damping_base
                                                       : config_.friction_base;
        p.values[std::size_t(i)] *= std::pow(b, uniform(rng, -lim, lim));
      }
      tasks_.push_back(p);
    }
    split_ = permutation_split(config_.num_tasks, config_.num_train, config_.num_eval, rng);
  }

  Index num_tasks() const { return config_.num_tasks; }
  /// Physics of task i, 0 <= i < num_tasks(); throws std::out_of_range otherwise.
  const Task& task(Index i) const {
    if (i < 0 || i >= config_.num_tasks) {
      throw std::out_of_range("WalkerRandParamsTasks::task: index " + std::to_string(i) + " not in [0, " +
                              std::to_string(config_.num_tasks) + ")");
    }
    return tasks_[std::size_t(i)];
  }
  const std::vector<Index>& train_tasks() const { return split_.train; }
  const std::vector<Index>& eval_tasks() const { return split_.eval; }
  /// A fresh WalkerRandParams with `config().env` (unrandomised until a task is set and reset).
  WalkerRandParams make_environment() const { return WalkerRandParams(config_.env); }
  const Config& config() const { return config_; }

 private:
  static Config validated(Config c) {
    const char* where = "WalkerRandParamsTasks::Config";
    detail::require(c.num_tasks >= 1, where, "num_tasks", "must be >= 1", c.num_tasks);
    detail::require(c.num_train >= 0, where, "num_train", "must be >= 0", c.num_train);
    detail::require(c.num_eval >= 0, where, "num_eval", "must be >= 0", c.num_eval);
    const std::string at_most = "must be <= num_tasks = " + std::to_string(c.num_tasks);
    detail::require(c.num_train + c.num_eval <= c.num_tasks, where, "num_train + num_eval", at_most.c_str(),
                    c.num_train + c.num_eval);
    detail::require(std::isfinite(c.log_scale_limit) && c.log_scale_limit >= 0, where, "log_scale_limit",
                    "must be >= 0 and finite", c.log_scale_limit);
    detail::require(detail::finite_positive(c.mass_base), where, "mass_base", "must be > 0 and finite", c.mass_base);
    detail::require(detail::finite_positive(c.inertia_base), where, "inertia_base", "must be > 0 and finite",
                    c.inertia_base);
    detail::require(detail::finite_positive(c.damping_base), where, "damping_base", "must be > 0 and finite",
                    c.damping_base);
    detail::require(detail::finite_positive(c.friction_base), where, "friction_base", "must be > 0 and finite",
                    c.friction_base);
    return c;
  }

  Config config_;
  std::vector<Task> tasks_;
  TaskSplit split_;
};

static_assert(TaskDistribution<WalkerRandParamsTasks>);

}  // namespace simbelief
