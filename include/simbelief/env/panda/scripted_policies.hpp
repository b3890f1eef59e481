// SPDX-License-Identifier: MIT
/// @file
/// @brief Scripted Push and Pick-And-Place policies: stateless feedback laws on the observation (grasp
/// point, finger width, cube position, goal), engine-independent. They are the physics regressions of
/// the object backends (docs/environments.md §3, §7: scripted Push and Pick-And-Place success) and the
/// "scripted" baselines of the examples. (The Reach one is `scripted_reach_action` in
/// task_definitions.hpp.)
#pragma once
#include <simbelief/env/panda/arm_table.hpp>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace simbelief::panda {

/// Parameters of scripted_push_action (metres; speeds are fractions of a full action).
struct ScriptedPushConfig {
  double ee_step = 0.05;          ///< the action law's metres per unit action
  double standoff = 0.055;        ///< the pusher waits this far behind the cube centre, on the cube-goal line
  double contact_offset = 0.03;   ///< pusher-centre-to-cube-centre distance while pushing
  double push_height = 0.018;     ///< grasp-point height while pushing (the pads' bottom is 7 mm lower)
  double approach_height = 0.08;  ///< grasp-point height while moving around the cube
  double push_speed = 0.35;       ///< the push's largest step, as a fraction of ee_step
  double lateral_tolerance = 0.012;  ///< off the line by more than this: re-align before pushing
  double stop_distance = 0.008;   ///< cube this close to the goal: stand still
};

/// Push with the blocked gripper and the plain z action (PushConfig::z_remap = false): move above the
/// point behind the cube on the cube-goal line, descend to push height, push along the line at a limited
/// speed (the cube slides on after contact ends) with a lateral correction toward the line, re-align when
/// the cube turns away, stop when the cube is at the goal. Returns a in [-1, 1]^3.
inline Eigen::Vector3d scripted_push_action(const Eigen::Vector3d& ee, const Eigen::Vector3d& cube,
                                            const Eigen::Vector3d& goal, const ScriptedPushConfig& c = {}) {
  const Eigen::Vector2d to_goal = goal.head<2>() - cube.head<2>();
  const double dist = to_goal.norm();
  Eigen::Vector3d target = ee;
  if (dist > c.stop_distance) {
    const Eigen::Vector2d u = to_goal / dist;
    const Eigen::Vector2d rel = ee.head<2>() - cube.head<2>();
    const double along = rel.dot(u);
    const Eigen::Vector2d lateral = rel - along * u;
    const Eigen::Vector2d behind = cube.head<2>() - c.standoff * u;
    const bool is_behind = along < -(c.contact_offset - 0.006);
    const bool low = ee.z() < c.push_height + 0.02;
    if (is_behind && low && lateral.norm() < c.lateral_tolerance && along > -(c.standoff + 0.02)) {
      // Push: advance along the line toward the pusher's final place, correct sideways.
      const double remaining = (goal.head<2>() - c.contact_offset * u - ee.head<2>()).dot(u);
      const double advance = std::clamp(remaining, 0.0, c.push_speed * c.ee_step);
      target.head<2>() = ee.head<2>() + advance * u - lateral;
      target.z() = c.push_height;
    } else if (is_behind && low && along < -(c.contact_offset + 0.012)) {
      // Low, behind the cube but off the line: slide to the standoff point at push height.
      target.head<2>() = behind;
      target.z() = c.push_height;
    } else if ((ee.head<2>() - behind).norm() < 0.01) {
      target << behind.x(), behind.y(), c.push_height;  // above the standoff point: descend
    } else if (low && rel.norm() < c.standoff + 0.03) {
      target.z() = c.approach_height;  // beside or in front of the cube and low: rise first
    } else {
      target << behind.x(), behind.y(), c.approach_height;
    }
  }
  return ((target - ee) / c.ee_step).cwiseMax(-1.0).cwiseMin(1.0);
}

/// Parameters of scripted_pick_and_place_action (metres).
struct ScriptedPickAndPlaceConfig {
  double ee_step = 0.05;           ///< the action law's metres per unit action
  double hover_height = 0.05;      ///< above the cube centre before descending with open fingers
  double open_width = 0.06;        ///< descend only with at least this opening (the cube is 4 cm)
  double align_tolerance = 0.008;  ///< horizontal grasp-point-to-cube error allowed before descending ...
  double descend_tolerance = 0.015;  ///< ... and once low (hysteresis: the descent itself sways the hand)
  double descend_speed = 0.6;      ///< the descent's largest downward action
  double close_tolerance = 0.008;  ///< grasp point within this height of the cube centre (and aligned): close
  double lift_height = 0.05;       ///< lift the cube to at least this height before moving sideways
  double carry_gain = 0.6;         ///< fraction of the remaining displacement commanded per step while carrying ...
  double carry_speed = 0.5;        ///< ... with the action's norm at most this (a held cube slips under hard accelerations)
  double held_distance = 0.03;     ///< the cube counts as held if its centre is this close to the grasp point ...
};

/// Pick-And-Place: open and hover above the cube, descend to its centre, close, lift before moving
/// sideways (a cube dragged on the table pivots in the grasp), carry it so that its centre reaches the
/// goal, keep squeezing. Re-opens and retries when the fingers close on nothing. Returns a in [-1, 1]^4.
inline Eigen::Vector4d scripted_pick_and_place_action(const Eigen::Vector3d& ee, double width,
                                                      const Eigen::Vector3d& cube, const Eigen::Vector3d& goal,
                                                      const ScriptedPickAndPlaceConfig& c = {}) {
  const Eigen::Vector3d rel = cube - ee;
  // ... and the opening is that of fingers closed on the cube.
  const bool held = width > 0.75 * cube_size && width < cube_size + 0.005 && rel.norm() < c.held_distance;
  const bool low = rel.z() > -0.5 * c.hover_height;  // the grasp point is near the cube's height
  const double xy_error = rel.head<2>().norm();
  Eigen::Vector3d target = ee;
  double fingers = 1.0;  // open
  bool descending = false;
  if (held) {
    fingers = -1.0;  // keep squeezing
    const bool far_sideways = (goal.head<2>() - cube.head<2>()).norm() > 0.02;
    if (far_sideways && cube.z() < c.lift_height - 0.01) {
      target.z() = ee.z() + c.lift_height;  // lift straight up first
    } else {
      // Carry at least at lift height until above the goal, then lower the cube onto it.
      const double carry_z = far_sideways ? std::max(goal.z(), c.lift_height + 0.01) : goal.z();
      target = ee + c.carry_gain * (goal - cube);
      target.z() = ee.z() + (carry_z - cube.z());
    }
  } else if (xy_error > (low ? c.descend_tolerance : c.align_tolerance)) {
    target = cube + Eigen::Vector3d(0, 0, c.hover_height);  // hover (and open) above the cube
    if (low) target.head<2>() = ee.head<2>();                // too low: rise first
  } else if (std::abs(rel.z()) < c.close_tolerance && width > 0.75 * cube_size) {
    target = cube;
    fingers = -1.0;  // at the centre: close
  } else if (width >= c.open_width) {
    target = cube;  // aligned and open: descend to the centre
    descending = true;
  } else if (!low) {
    target = cube + Eigen::Vector3d(0, 0, c.hover_height);  // aligned but not yet open: open while hovering
  } else {
    target = ee + Eigen::Vector3d(0, 0, c.hover_height);  // closed on nothing near the cube: open and rise
  }
  Eigen::Vector4d a;
  a.head<3>() = ((target - ee) / c.ee_step).cwiseMax(-1.0).cwiseMin(1.0);
  if (held && a.head<3>().norm() > c.carry_speed) a.head<3>() *= c.carry_speed / a.head<3>().norm();
  if (descending) a(2) = std::max(a(2), -c.descend_speed);
  a(3) = fingers;
  return a;
}

}  // namespace simbelief::panda
