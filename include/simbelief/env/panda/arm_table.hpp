// SPDX-License-Identifier: MIT
/// @file
/// @brief The Franka Panda arm and the panda-gym scene as constexpr data: the one source of truth for
/// the kinematics in this folder and for every physics backend (docs/environments.md §3, §5, §7).
///
/// Built by this project from public Franka kinematic facts (the published joint frames, limits and
/// identified link masses) and panda-gym v3's documented scene; nothing is copied from a URDF, mesh or
/// simulator package. Conventions are URDF's: joint i's frame is its parent's frame translated by
/// `origin` and rotated by `roll` about the parent's x axis; every joint turns (or slides) about its own
/// local z axis. Lengths are metres, angles radians, masses kilograms, forces newtons (torques N m).
#pragma once
#include <array>
#include <numbers>

namespace simbelief::panda {

/// Degrees of freedom of the arm (the fingers are separate).
inline constexpr int arm_dof = 7;

/// One revolute arm joint and the link it moves.
struct JointSpec {
  std::array<double, 3> origin;  ///< joint frame origin in the parent frame (m)
  double roll;                   ///< rotation about the parent's x axis (rad); the axis is local z
  double lower;                  ///< lower position limit (rad)
  double upper;                  ///< upper position limit (rad)
  double max_force;              ///< panda-gym's motor force (torque) limit (N m)
  double link_mass;              ///< identified mass of the link this joint moves (kg)
};

/// Joints 1..7 (index 0..6), from the base to the flange.
inline constexpr std::array<JointSpec, arm_dof> joints{{
    {{0.0, 0.0, 0.333}, 0.0, -2.8973, 2.8973, 87.0, 4.971},
    {{0.0, 0.0, 0.0}, -std::numbers::pi / 2, -1.7628, 1.7628, 87.0, 0.647},
    {{0.0, -0.316, 0.0}, std::numbers::pi / 2, -2.8973, 2.8973, 87.0, 3.229},
    {{0.0825, 0.0, 0.0}, std::numbers::pi / 2, -3.0718, -0.0698, 87.0, 3.588},
    {{-0.0825, 0.384, 0.0}, -std::numbers::pi / 2, -2.8973, 2.8973, 12.0, 1.226},
    {{0.0, 0.0, 0.0}, std::numbers::pi / 2, -0.0175, 3.7525, 120.0, 1.667},
    {{0.088, 0.0, 0.0}, std::numbers::pi / 2, -2.8973, 2.8973, 120.0, 0.736},
}};

/// Fixed base position in the world (panda-gym: (-0.6, 0, 0), identity orientation).
inline constexpr std::array<double, 3> base_position{-0.6, 0.0, 0.0};
/// Flange: this far along joint 7's z axis.
inline constexpr double flange_offset = 0.107;
/// Hand frame: the flange frame turned by this yaw about its z axis.
inline constexpr double hand_yaw = -std::numbers::pi / 4;
/// Hand mass (kg).
inline constexpr double hand_mass = 0.73;
/// Grasp point (panda-gym's end effector `panda_grasptarget`): this far along the hand z axis.
inline constexpr double grasp_offset = 0.105;

/// Both prismatic finger joints sit this far along the hand z axis.
inline constexpr double finger_offset = 0.0584;
/// Finger joint range, each finger (m); the opening (width) is q_left + q_right in [0, 0.08].
inline constexpr double finger_lower = 0.0;
inline constexpr double finger_upper = 0.04;
/// Finger slide axes in the hand frame: the left finger moves along +y, the right along -y.
inline constexpr std::array<double, 3> left_finger_axis{0.0, 1.0, 0.0};
inline constexpr std::array<double, 3> right_finger_axis{0.0, -1.0, 0.0};
/// Mass of each finger (kg).
inline constexpr double finger_mass = 0.015;
/// panda-gym's finger motor force limit (N), each finger.
inline constexpr double finger_max_force = 170.0;
/// Finger friction (panda-gym: lateral 1.0, spinning 0.001).
inline constexpr double finger_lateral_friction = 1.0;
inline constexpr double finger_spinning_friction = 0.001;
/// Finger pad boxes (full sizes x, y, z in the finger frame, m): 2 x 1.6 x 5.35 cm. The inner face
/// lies on the finger frame's y = 0 plane (so the gap between the pads is q_left + q_right) and the
/// pad extends outward along the finger's slide axis.
inline constexpr std::array<double, 3> pad_size{0.02, 0.016, 0.0535};
/// Pad centre along the hand z axis, measured from the finger frame (our choice: the pad starts at
/// the finger frame and so covers the grasp point, 0.105 - 0.0584 = 0.0466 beyond it).
inline constexpr double pad_center_offset = 0.0535 / 2;

/// panda-gym's neutral joint positions (arm), set by teleport on every reset; the fingers start at 0.
inline constexpr std::array<double, arm_dof> neutral_joints{0.0, 0.41, 0.0, -1.85, 0.0, 2.26, 0.79};
/// Force limits of the nine controlled joints in panda-gym's order (7 arm joints, 2 fingers).
inline constexpr std::array<double, 9> max_forces{87.0, 87.0, 87.0, 87.0, 12.0, 120.0, 120.0, 170.0, 170.0};

// ---- The panda-gym scene (docs/environments.md §5), for physics backends ----

/// Physics substep (s) and substeps per environment step: 20 x 1/500 s = 0.04 s (25 Hz).
inline constexpr double substep_dt = 1.0 / 500.0;
inline constexpr int substeps_per_step = 20;
/// Gravity along world z (m/s^2).
inline constexpr double gravity_z = -9.81;
/// Ground plane height (m).
inline constexpr double plane_z = -0.4;
/// Table: a box of these half extents centred here; its top is at z = 0.
inline constexpr std::array<double, 3> table_half_extents{0.55, 0.35, 0.2};
inline constexpr std::array<double, 3> table_center{-0.3, 0.0, -0.2};
/// The cube of Push and Pick-And-Place: edge 4 cm, 1 kg, lateral friction 0.5.
inline constexpr double cube_size = 0.04;
inline constexpr double cube_mass = 1.0;
inline constexpr double cube_friction = 0.5;

}  // namespace simbelief::panda
