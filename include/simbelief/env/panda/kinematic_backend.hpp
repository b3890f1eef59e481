// SPDX-License-Identifier: MIT
/// @file
/// @brief KinematicPandaBackend: a dependency-free Panda "simulator" that tracks joint targets with
/// panda-gym's contact-free motor law (docs/environments.md §4, last paragraph). Reach only: it has no cube.
#pragma once
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/env/panda/arm_table.hpp>
#include <simbelief/env/panda/backend.hpp>
#include <simbelief/env/panda/kinematics.hpp>

#include <algorithm>
#include <cmath>

namespace simbelief::panda {

/// Configuration of KinematicPandaBackend. Defaults are panda-gym's step (20 x 1/500 s) and pybullet's
/// position gain.
struct KinematicBackendConfig {
  Index substeps = substeps_per_step;  ///< substeps per environment step
  double substep_dt = panda::substep_dt;  ///< seconds per substep (joint velocities are per second)
  double position_gain = 0.1;  ///< fraction of the joint error closed per substep (pybullet POSITION_CONTROL)
  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, KinematicBackendConfig>
  friend void describe(V& v, Self& c) {
    v("substeps", c.substeps);
    v("substep_dt", c.substep_dt);
    v("position_gain", c.position_gain);
  }
};

/// Every substep moves each joint by position_gain * (target - q) and clamps it to its limits; with the
/// defaults one step closes 1 - 0.9^20 = 87.8 % of the joint error. Joint velocities are those of the
/// last substep, (q_K - q_{K-1}) / substep_dt. Force limits, gravity and contacts are not modelled.
class KinematicPandaBackend {
 public:
  using Config = KinematicBackendConfig;

  explicit KinematicPandaBackend(Config config = {}) : config_(validated(config)) {}

  void reset(const ArmVector& q, const Eigen::Vector2d& fingers) {
    q_ = clamp_to_limits(q);
    fingers_ = fingers.cwiseMax(finger_lower).cwiseMin(finger_upper);
    qd_.setZero();
    targets_.arm = q_;
    targets_.fingers = fingers_;
  }
  void set_targets(const JointTargets& t) { targets_ = t; }
  void step() {
    const ArmVector lo = lower_limits(), hi = upper_limits();
    ArmVector previous = q_;
    for (Index k = 0; k < config_.substeps; ++k) {
      previous = q_;
      q_ = (q_ + config_.position_gain * (targets_.arm - q_)).cwiseMax(lo).cwiseMin(hi);
      fingers_ = (fingers_ + config_.position_gain * (targets_.fingers - fingers_)).cwiseMax(finger_lower).cwiseMin(finger_upper);
    }
    qd_ = (q_ - previous) / config_.substep_dt;
  }
  const ArmVector& joint_positions() const { return q_; }
  const ArmVector& joint_velocities() const { return qd_; }
  const Eigen::Vector2d& finger_positions() const { return fingers_; }
  double step_duration() const { return double(config_.substeps) * config_.substep_dt; }
  const Config& config() const { return config_; }

 private:
  static Config validated(Config c) {
    const char* where = "KinematicPandaBackend::Config";
    simbelief::detail::require(c.substeps >= 1, where, "substeps", "must be >= 1", c.substeps);
    simbelief::detail::require(simbelief::detail::finite_positive(c.substep_dt), where, "substep_dt",
                               "must be > 0 and finite", c.substep_dt);
    simbelief::detail::require(std::isfinite(c.position_gain) && c.position_gain > 0.0 && c.position_gain <= 1.0,
                               where, "position_gain", "must be in (0, 1]", c.position_gain);
    return c;
  }

  Config config_;
  ArmVector q_ = neutral_arm();
  ArmVector qd_ = ArmVector::Zero();
  Eigen::Vector2d fingers_ = Eigen::Vector2d::Zero();
  JointTargets targets_{neutral_arm(), Eigen::Vector2d::Zero()};
};

static_assert(PandaBackend<KinematicPandaBackend>);
static_assert(!PandaObjectBackend<KinematicPandaBackend>);

}  // namespace simbelief::panda
