// SPDX-License-Identifier: MIT
/// @file
/// @brief panda-gym v3's action law (docs/environments.md §5): end-effector displacement -> IK joint targets,
/// finger width change -> finger targets; and the reference's PandaPush z remap (docs/algorithm.md §6.1).
#pragma once
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/env/panda/arm_table.hpp>
#include <simbelief/env/panda/backend.hpp>
#include <simbelief/env/panda/kinematics.hpp>

#include <algorithm>
#include <cmath>
#include <string>

namespace simbelief::panda {

/// Configuration of the action law. Defaults are panda-gym v3's.
struct ActionLawConfig {
  double ee_step = 0.05;      ///< metres of end-effector displacement per unit action (a[0:3] * 0.05)
  double finger_step = 0.2;   ///< metres of finger-width change per unit action (a[3] * 0.2)
  double min_target_z = 0.0;  ///< the end-effector target's z is clipped to at least this (the table top)
  IkConfig ik{};              ///< the IK that turns the end-effector target into joint targets
  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, ActionLawConfig>
  friend void describe(V& v, Self& c) {
    v("ee_step", c.ee_step);
    v("finger_step", c.finger_step);
    v("min_target_z", c.min_target_z);
    v("ik", c.ik);
  }
};

/// Throws ConfigError naming the field unless `c` is usable.
inline void validate(const ActionLawConfig& c, const char* where = "panda::ActionLawConfig") {
  simbelief::detail::require(simbelief::detail::finite_positive(c.ee_step), where, "ee_step", "must be > 0 and finite",
                             c.ee_step);
  simbelief::detail::require(std::isfinite(c.finger_step) && c.finger_step >= 0.0, where, "finger_step",
                             "must be >= 0 and finite", c.finger_step);
  simbelief::detail::require(std::isfinite(c.min_target_z), where, "min_target_z", "must be finite", c.min_target_z);
  validate(c.ik, (std::string(where) + ".ik").c_str());
}

/// The end-effector target: ee + ee_step * clip(a[0:3], -1, 1), with its z clipped to >= min_target_z.
/// `action` has at least 3 entries.
inline Eigen::Vector3d ee_target(const Eigen::Vector3d& ee, const Eigen::Ref<const Eigen::VectorXd>& action,
                                 const ActionLawConfig& c) {
  Eigen::Vector3d t = ee + c.ee_step * action.head<3>().cwiseMax(-1.0).cwiseMin(1.0);
  t(2) = std::max(c.min_target_z, t(2));
  return t;
}

/// Finger targets from the current width: width + finger_step * clip(a, -1, 1), clipped to the opening
/// range [2 finger_lower, 2 finger_upper] and split equally between the fingers.
inline Eigen::Vector2d finger_targets(double width, double a, const ActionLawConfig& c) {
  const double w = std::clamp(width + c.finger_step * std::clamp(a, -1.0, 1.0), 2 * finger_lower, 2 * finger_upper);
  return Eigen::Vector2d(0.5 * w, 0.5 * w);
}

/// panda-gym's `set_action`: the arm targets are the IK solution (from the current q, gripper down) for
/// the end-effector target; with `block_gripper` the fingers are held closed (targets 0), otherwise
/// action(3) changes the width. `action` has 3 entries (blocked) or 4.
inline JointTargets action_to_targets(const ArmVector& q, const Eigen::Vector3d& ee, double finger_width,
                                      const Eigen::Ref<const Eigen::VectorXd>& action, bool block_gripper,
                                      const ActionLawConfig& c) {
  JointTargets t;
  t.arm = solve_ik(ee_target(ee, action, c), gripper_down(), q, c.ik).q;
  t.fingers = block_gripper ? Eigen::Vector2d::Zero() : finger_targets(finger_width, action(3), c);
  return t;
}

/// The reference wrapper's PandaPush z remap, applied to the (already box-mapped) z action:
/// -0.4 + (a_z + 1) / 2 * 0.05, clipped to [-0.4, -0.35]; the end effector is then always commanded
/// down by 1.75 to 2 cm per step (0.05 m per unit action).
inline double push_z_remap(double a_z) { return std::clamp(-0.4 + (a_z + 1.0) * 0.5 * 0.05, -0.4, -0.35); }

}  // namespace simbelief::panda
