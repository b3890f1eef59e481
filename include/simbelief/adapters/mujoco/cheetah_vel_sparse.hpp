// SPDX-License-Identifier: MIT
/// @file
/// @brief CheetahVelSparse (Cheetah-Vel-Sparse, docs/environments.md §6, docs/algorithm.md §6.3) and its fixed
/// task set CheetahVelSparseTasks (§5.1, §6.6), on MuJoCo with the project's half-cheetah MJCF.
///
/// The task is a target forward velocity v*. One step applies the action as `ctrl` for `frame_skip`
/// (5) MuJoCo steps of 0.01 s, so dt = 0.05 s; then v = (x_after - x_before) / dt with x = qpos[0],
/// e = |v - v*| and r = (2 - e) * [e <= 0.5] - 0.05 * |a|^2 (inclusive band). No success criterion
/// (`success` is always false). H = 200; `done` only on step H.
///
/// Observation (20; the BamdpWrapper appends the done flag): qpos[1:9] (rootz, rooty, 6 joints),
/// qvel[0:9], then the torso body-frame position `xpos` (3). That last block is what gym's
/// `get_body_com("torso")` returns (the frame origin, not the centre of mass), read as MuJoCo leaves
/// it after the last `mj_step`, i.e. from the kinematics at the start of that step, like gym. At reset
/// it equals (qpos[0], 0, 0.7 + qpos[1]); it leaks the absolute x position, as in the reference.
/// Two options, off by default (not in the reference), change what is reported: `obs_velocity_scale`
/// multiplies the qvel block, `observe_x_position = false` reports the torso x as 0 (the layout and
/// the size stay the same; the reward still uses the true x).
///
/// Reset (gym's HalfCheetah): `mj_resetData`, qpos = qpos0 + U(-0.1, 0.1) (9 draws), then
/// qvel = 0.1 * N(0, 1) (9 Box-Muller normals), then `mj_forward`.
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
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace simbelief {

/// Configuration of CheetahVelSparse. Defaults are the reference's HalfCheetahVelSparse-v0.
struct CheetahVelSparseConfig {
  Index episode_length = 200;     ///< H: `done` is reported on step H (the reference's TimeLimit)
  int frame_skip = 5;             ///< MuJoCo steps per env step (dt = frame_skip * 0.01 s)
  double band = 0.5;              ///< reward band: the velocity term is paid while |v - v*| <= band
  double band_reward = 2.0;       ///< inside the band the velocity term is band_reward - |v - v*|
  double ctrl_cost_weight = 0.05; ///< control cost weight * |a|^2 is subtracted every step
  double reset_qpos_noise = 0.1;  ///< qpos = qpos0 + U(-noise, noise)
  double reset_qvel_noise = 0.1;  ///< qvel = noise * N(0, 1)
  std::string model_path{};       ///< empty: the embedded MJCF; else an MJCF file with nq = nv = 9, nu = 6
  /// Observation scaling (not in the reference; the defaults keep its raw observation):
  double obs_velocity_scale = 1.0;  ///< the 9 qvel entries are reported times this (> 0; 1 = the reference)
  bool observe_x_position = true;   ///< false: the torso-x entry (index 17, the absolute x) is reported as 0
  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, CheetahVelSparseConfig>
  friend void describe(V& v, Self& c) {
    v("episode_length", c.episode_length);
    v("frame_skip", c.frame_skip);
    v("band", c.band);
    v("band_reward", c.band_reward);
    v("ctrl_cost_weight", c.ctrl_cost_weight);
    v("reset_qpos_noise", c.reset_qpos_noise);
    v("reset_qvel_noise", c.reset_qvel_noise);
    v("model_path", c.model_path);
    v("obs_velocity_scale", c.obs_velocity_scale);
    v("observe_x_position", c.observe_x_position);
  }
};

/// The half-cheetah running at a target velocity with the sparse band reward. Copies are deep.
///
/// `set_task(v_star)` takes effect at the next `reset` (the Environment contract). Stepping after `done`
/// throws std::logic_error; a wrong-size or non-finite action throws std::invalid_argument. Actions
/// are clipped to [-1, 1] (the model's ctrlrange) and the control cost uses the clipped action.
class CheetahVelSparse {
 public:
  using Config = CheetahVelSparseConfig;
  using Task = double;  ///< the target velocity v*

  static constexpr Index kObservationDim = 20;
  static constexpr Index kActionDim = 6;

  explicit CheetahVelSparse(Config config = {})
      : config_(validated(config)),
        sim_(detail::load_mujoco_model(config_.model_path, mujoco_models::half_cheetah_xml,
                                       "simbelief_half_cheetah.xml")) {
    detail::require_model_sizes(sim_, "CheetahVelSparse::Config", config_.model_path, 9, 9, 6);
    torso_ = sim_.body_id("torso");
    dt_ = sim_.model()->opt.timestep * config_.frame_skip;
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

  /// Applies the pending task, resets the simulation with the reference's noise and returns the
  /// observation.
  const Eigen::VectorXd& reset(Rng& rng) {
    target_velocity_ = pending_target_;
    mjModel* m = sim_.model();
    mjData* d = sim_.data();
    mj_resetData(m, d);
    for (int i = 0; i < m->nq; ++i)
      d->qpos[i] = m->qpos0[i] + uniform(rng, -config_.reset_qpos_noise, config_.reset_qpos_noise);
    for (int i = 0; i < m->nv; ++i) d->qvel[i] = config_.reset_qvel_noise * standard_normal(rng);
    mj_forward(m, d);
    steps_ = 0;
    velocity_ = 0;
    write_observation();
    return obs_;
  }

  /// One env step (frame_skip MuJoCo steps). Throws (state unchanged) for a bad action or after H steps.
  StepResult step(const Eigen::VectorXd& action) {
    if (action.size() != kActionDim) {
      throw std::invalid_argument("CheetahVelSparse::step: action has size " + std::to_string(action.size()) +
                                  ", expected 6");
    }
    if (!action.allFinite()) {
      throw std::invalid_argument("CheetahVelSparse::step: action contains a non-finite value (NaN or Inf)");
    }
    if (steps_ >= config_.episode_length) {
      throw std::logic_error("CheetahVelSparse::step: the episode is over (step " + std::to_string(steps_) + " of " +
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
    result.done = steps_ >= config_.episode_length;
    return result;
  }

  const Eigen::VectorXd& observation() const { return obs_; }

  /// Stores the target velocity; it becomes active at the next reset.
  void set_task(const Task& target_velocity) { pending_target_ = target_velocity; }

  /// The reward for forward velocity `velocity` under the active task and a squared action norm
  /// |a|^2 = `control_sq_norm`: (band_reward - e) * [e <= band] - ctrl_cost_weight * |a|^2.
  double reward(double velocity, double control_sq_norm) const {
    const double e = std::abs(velocity - target_velocity_);
    const double forward = e <= config_.band ? config_.band_reward - e : 0.0;
    return forward - config_.ctrl_cost_weight * control_sq_norm;
  }

  /// The active target velocity (the one set before the last reset).
  double target_velocity() const { return target_velocity_; }
  /// Forward velocity of the last step, (x_after - x_before) / dt (0 after reset).
  double velocity() const { return velocity_; }
  /// Seconds per env step: timestep * frame_skip (0.05 with the embedded model).
  double dt() const { return dt_; }
  /// Steps taken in the current episode.
  Index steps() const { return steps_; }
  const Config& config() const { return config_; }
  /// The simulation (tests, benchmarks, custom starts: call mj_forward after editing qpos/qvel, then
  /// refresh_observation).
  const MujocoSim& sim() const { return sim_; }
  MujocoSim& sim() { return sim_; }
  /// Rewrites `observation()` from the current simulation state.
  void refresh_observation() { write_observation(); }

 private:
  static Config validated(Config c) {
    const char* where = "CheetahVelSparse::Config";
    detail::require(c.episode_length >= 1, where, "episode_length", "must be >= 1", c.episode_length);
    detail::require(c.frame_skip >= 1, where, "frame_skip", "must be >= 1", c.frame_skip);
    detail::require(std::isfinite(c.band) && c.band >= 0, where, "band", "must be >= 0 and finite", c.band);
    detail::require(std::isfinite(c.band_reward), where, "band_reward", "must be finite", c.band_reward);
    detail::require(std::isfinite(c.ctrl_cost_weight) && c.ctrl_cost_weight >= 0, where, "ctrl_cost_weight",
                    "must be >= 0 and finite", c.ctrl_cost_weight);
    detail::require(std::isfinite(c.reset_qpos_noise) && c.reset_qpos_noise >= 0, where, "reset_qpos_noise",
                    "must be >= 0 and finite", c.reset_qpos_noise);
    detail::require(std::isfinite(c.reset_qvel_noise) && c.reset_qvel_noise >= 0, where, "reset_qvel_noise",
                    "must be >= 0 and finite", c.reset_qvel_noise);
    detail::require(std::isfinite(c.obs_velocity_scale) && c.obs_velocity_scale > 0, where, "obs_velocity_scale",
                    "must be > 0 and finite", c.obs_velocity_scale);
    return c;
  }

  void write_observation() {
    const mjData* d = sim_.data();
    double* o = obs_.data();
    for (int i = 1; i < 9; ++i) *o++ = d->qpos[i];
    for (int i = 0; i < 9; ++i) *o++ = config_.obs_velocity_scale * d->qvel[i];
    for (int i = 0; i < 3; ++i) *o++ = d->xpos[3 * torso_ + i];
    if (!config_.observe_x_position) obs_[17] = 0.0;
  }

  Config config_;
  MujocoSim sim_;
  int torso_ = 1;
  double dt_ = 0.05;
  Eigen::VectorXd action_low_;
  Eigen::VectorXd action_high_;
  Eigen::VectorXd obs_;
  double target_velocity_ = 0;
  double pending_target_ = 0;
  double velocity_ = 0;
  Index steps_ = 0;
};

static_assert(Environment<CheetahVelSparse>);

/// Configuration of CheetahVelSparseTasks. Defaults are the reference's (120 tasks, 100 / 20, v* ~ U(0, 3)).
struct CheetahVelSparseTasksConfig {
  Index num_tasks = 120;       ///< size of the fixed task set
  Index num_train = 100;       ///< training tasks: the first num_train ids of the split permutation
  Index num_eval = 20;         ///< evaluation tasks: the last num_eval ids (train + eval <= num_tasks)
  double velocity_low = 0.0;   ///< v* ~ U(velocity_low, velocity_high); the paper's OOD uses [3, 4], [4, 5]
  double velocity_high = 3.0;  ///< upper end of the target-velocity range
  CheetahVelSparseConfig env{};  ///< configuration of every environment make_environment() returns
  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, CheetahVelSparseTasksConfig>
  friend void describe(V& v, Self& c) {
    v("num_tasks", c.num_tasks);
    v("num_train", c.num_train);
    v("num_eval", c.num_eval);
    v("velocity_low", c.velocity_low);
    v("velocity_high", c.velocity_high);
    v("env", c.env);
  }
};

/// The fixed, seeded Cheetah-Vel-Sparse task set: u_i ~ U(0, 1) drawn in order, v*_i = lo + (hi - lo) u_i;
/// then the train/eval split by permutation_split. Everything is a function of the Rng state.
class CheetahVelSparseTasks {
 public:
  using Config = CheetahVelSparseTasksConfig;
  using Environment = CheetahVelSparse;
  using Task = CheetahVelSparse::Task;

  CheetahVelSparseTasks(Config config, Rng& rng) : config_(validated(config)) {
    units_.resize(static_cast<std::size_t>(config_.num_tasks));
    for (double& u : units_) u = uniform01(rng);
    rebuild();
    split_ = permutation_split(config_.num_tasks, config_.num_train, config_.num_eval, rng);
  }

  Index num_tasks() const { return config_.num_tasks; }
  /// Target velocity of task i, 0 <= i < num_tasks(); throws std::out_of_range otherwise.
  const Task& task(Index i) const { return velocities_[checked(i)]; }
  const std::vector<Index>& train_tasks() const { return split_.train; }
  const std::vector<Index>& eval_tasks() const { return split_.eval; }
  /// A fresh CheetahVelSparse with `config().env` (task not yet set).
  CheetahVelSparse make_environment() const { return CheetahVelSparse(config_.env); }
  const Config& config() const { return config_; }

  /// The same task set (draws, split, env config) with v* in [low, high) instead, for
  /// out-of-distribution evaluation (docs/algorithm.md §6.6). Throws ConfigError unless low <= high, both finite.
  CheetahVelSparseTasks with_velocity_range(double low, double high) const {
    CheetahVelSparseTasks copy = *this;
    copy.config_.velocity_low = low;
    copy.config_.velocity_high = high;
    validated(copy.config_);
    copy.rebuild();
    return copy;
  }

 private:
  static Config validated(Config c) {
    const char* where = "CheetahVelSparseTasks::Config";
    detail::require(c.num_tasks >= 1, where, "num_tasks", "must be >= 1", c.num_tasks);
    detail::require(c.num_train >= 0, where, "num_train", "must be >= 0", c.num_train);
    detail::require(c.num_eval >= 0, where, "num_eval", "must be >= 0", c.num_eval);
    const std::string at_most = "must be <= num_tasks = " + std::to_string(c.num_tasks);
    detail::require(c.num_train + c.num_eval <= c.num_tasks, where, "num_train + num_eval", at_most.c_str(),
                    c.num_train + c.num_eval);
    detail::require(std::isfinite(c.velocity_low), where, "velocity_low", "must be finite", c.velocity_low);
    detail::require(std::isfinite(c.velocity_high) && c.velocity_high >= c.velocity_low, where, "velocity_high",
                    "must be finite and >= velocity_low", c.velocity_high);
    return c;
  }

  std::size_t checked(Index i) const {
    if (i < 0 || i >= config_.num_tasks) {
      throw std::out_of_range("CheetahVelSparseTasks::task: index " + std::to_string(i) + " not in [0, " +
                              std::to_string(config_.num_tasks) + ")");
    }
    return static_cast<std::size_t>(i);
  }

  void rebuild() {
    velocities_.clear();
    velocities_.reserve(units_.size());
    for (double u : units_) velocities_.push_back(config_.velocity_low + (config_.velocity_high - config_.velocity_low) * u);
  }

  Config config_;
  std::vector<double> units_;
  std::vector<Task> velocities_;
  TaskSplit split_;
};

static_assert(TaskDistribution<CheetahVelSparseTasks>);

}  // namespace simbelief
