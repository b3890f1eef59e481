// SPDX-License-Identifier: MIT
/// @file
/// @brief Panda forward kinematics, the analytic geometric Jacobian and damped-least-squares IK, all on
/// fixed-size Eigen types (no heap allocation), from the table in arm_table.hpp.
#pragma once
#include <simbelief/core/describe.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/env/panda/arm_table.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>

namespace simbelief::panda {

using ArmVector = Eigen::Matrix<double, arm_dof, 1>;
/// Geometric Jacobian of the grasp point: rows 0-2 linear velocity, rows 3-5 angular velocity (world).
using ArmJacobian = Eigen::Matrix<double, 6, arm_dof>;

/// The neutral arm configuration of panda-gym.
inline ArmVector neutral_arm() {
  ArmVector q;
  for (int i = 0; i < arm_dof; ++i) q(i) = neutral_joints[std::size_t(i)];
  return q;
}
/// Lower and upper joint limits.
inline ArmVector lower_limits() {
  ArmVector q;
  for (int i = 0; i < arm_dof; ++i) q(i) = joints[std::size_t(i)].lower;
  return q;
}
inline ArmVector upper_limits() {
  ArmVector q;
  for (int i = 0; i < arm_dof; ++i) q(i) = joints[std::size_t(i)].upper;
  return q;
}
/// q clamped into the joint limits.
inline ArmVector clamp_to_limits(const ArmVector& q) { return q.cwiseMax(lower_limits()).cwiseMin(upper_limits()); }

/// The gripper-down orientation panda-gym's IK asks for: quaternion (x, y, z, w) = (1, 0, 0, 0), a half
/// turn about x, i.e. diag(1, -1, -1).
inline Eigen::Matrix3d gripper_down() { return Eigen::Quaterniond(0.0, 1.0, 0.0, 0.0).toRotationMatrix(); }

/// Every frame forward kinematics produces (world coordinates).
struct ArmFrames {
  std::array<Eigen::Vector3d, arm_dof> joint_origin;  ///< p_i: origin of joint i's frame
  std::array<Eigen::Vector3d, arm_dof> joint_axis;    ///< z_i: joint i's rotation axis
  Eigen::Matrix3d hand_rotation;                      ///< orientation of the hand (and grasp) frame
  Eigen::Vector3d hand_position;                      ///< origin of the hand frame (the flange point)
  Eigen::Vector3d grasp_point;                        ///< the end effector, grasp_offset along hand z
};

namespace detail {
inline Eigen::Matrix3d rot_x(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Eigen::Matrix3d r;
  r << 1, 0, 0, 0, c, -s, 0, s, c;
  return r;
}
inline Eigen::Matrix3d rot_z(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Eigen::Matrix3d r;
  r << c, -s, 0, s, c, 0, 0, 0, 1;
  return r;
}
inline Eigen::Vector3d vec(const std::array<double, 3>& v) { return Eigen::Vector3d(v[0], v[1], v[2]); }
}  // namespace detail

/// Forward kinematics: T = Trans(base) * prod_i [Trans(origin_i) Rx(roll_i) Rz(q_i)] * Trans(0, 0, flange)
/// Rz(hand_yaw); grasp point = T * (0, 0, grasp_offset).
inline ArmFrames forward_kinematics(const ArmVector& q) {
  ArmFrames f;
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p = detail::vec(base_position);
  for (int i = 0; i < arm_dof; ++i) {
    const JointSpec& j = joints[std::size_t(i)];
    p += r * detail::vec(j.origin);
    r = r * detail::rot_x(j.roll);
    f.joint_origin[std::size_t(i)] = p;
    f.joint_axis[std::size_t(i)] = r.col(2);  // Rz(q_i) leaves the z axis unchanged
    r = r * detail::rot_z(q(i));
  }
  p += flange_offset * r.col(2);
  r = r * detail::rot_z(hand_yaw);
  f.hand_position = p;
  f.hand_rotation = r;
  f.grasp_point = p + grasp_offset * r.col(2);
  return f;
}

/// The grasp point (panda-gym's end-effector position) at q.
inline Eigen::Vector3d grasp_point(const ArmVector& q) { return forward_kinematics(q).grasp_point; }

/// Geometric Jacobian of the grasp point from computed frames: column i = [z_i x (p_ee - p_i); z_i].
inline ArmJacobian jacobian(const ArmFrames& f) {
  ArmJacobian jac;
  for (int i = 0; i < arm_dof; ++i) {
    const Eigen::Vector3d& z = f.joint_axis[std::size_t(i)];
    jac.block<3, 1>(0, i) = z.cross(f.grasp_point - f.joint_origin[std::size_t(i)]);
    jac.block<3, 1>(3, i) = z;
  }
  return jac;
}
/// Geometric Jacobian of the grasp point at q.
inline ArmJacobian jacobian(const ArmVector& q) { return jacobian(forward_kinematics(q)); }

/// Orientation error that rotates `r` toward `target` (world frame, rad for small errors):
/// 0.5 * sum_k r_k x target_k over the columns (Siciliano et al., Robotics, eq. 3.85).
inline Eigen::Vector3d orientation_error(const Eigen::Matrix3d& r, const Eigen::Matrix3d& target) {
  return 0.5 * (r.col(0).cross(target.col(0)) + r.col(1).cross(target.col(1)) + r.col(2).cross(target.col(2)));
}

/// Configuration of the damped-least-squares IK (docs/environments.md §3).
struct IkConfig {
  double damping = 0.05;                ///< lambda in dq = J^T (J J^T + lambda^2 I)^-1 e
  Index max_iterations = 20;            ///< iterations at most (4-5 on average for panda-gym steps)
  double position_tolerance = 1e-4;     ///< stop when ||p* - p|| is below this (m) ...
  double orientation_tolerance = 1e-3;  ///< ... and the orientation error is below this (rad)
  /// Lists the fields to a config visitor (JSON, --dump-config; core/describe.hpp).
  template <class V, class Self>
    requires std::same_as<std::remove_const_t<Self>, IkConfig>
  friend void describe(V& v, Self& c) {
    v("damping", c.damping);
    v("max_iterations", c.max_iterations);
    v("position_tolerance", c.position_tolerance);
    v("orientation_tolerance", c.orientation_tolerance);
  }
};

/// What solve_ik returns.
struct IkResult {
  ArmVector q;                     ///< the solution, inside the joint limits
  Index iterations = 0;            ///< DLS updates applied
  double position_error = 0.0;     ///< ||p* - p(q)|| at the returned q (m)
  double orientation_error = 0.0;  ///< ||orientation_error(R(q), R*)|| at the returned q
  bool converged = false;          ///< both errors are below their tolerances
};

/// Throws ConfigError naming the field unless the IK configuration is usable.
inline void validate(const IkConfig& c, const char* where = "panda::IkConfig") {
  simbelief::detail::require(std::isfinite(c.damping) && c.damping >= 0.0, where, "damping", "must be >= 0 and finite",
                             c.damping);
  simbelief::detail::require(c.max_iterations >= 1, where, "max_iterations", "must be >= 1", c.max_iterations);
  simbelief::detail::require(simbelief::detail::finite_positive(c.position_tolerance), where, "position_tolerance",
                             "must be > 0 and finite", c.position_tolerance);
  simbelief::detail::require(simbelief::detail::finite_positive(c.orientation_tolerance), where,
                             "orientation_tolerance", "must be > 0 and finite", c.orientation_tolerance);
}

/// Damped least squares on position and orientation from q0: e = [p* - p; orientation_error(R, R*)],
/// dq = J^T (J J^T + lambda^2 I)^-1 e, q <- clamp(q + dq), until both errors are within tolerance or
/// `max_iterations` updates were made. Allocation-free.
inline IkResult solve_ik(const Eigen::Vector3d& target_position, const Eigen::Matrix3d& target_rotation,
                         const ArmVector& q0, const IkConfig& config = {}) {
  IkResult out;
  out.q = clamp_to_limits(q0);
  const double lambda2 = config.damping * config.damping;
  for (;;) {
    const ArmFrames f = forward_kinematics(out.q);
    Eigen::Matrix<double, 6, 1> e;
    e.head<3>() = target_position - f.grasp_point;
    e.tail<3>() = orientation_error(f.hand_rotation, target_rotation);
    out.position_error = e.head<3>().norm();
    out.orientation_error = e.tail<3>().norm();
    out.converged = out.position_error < config.position_tolerance && out.orientation_error < config.orientation_tolerance;
    if (out.converged || out.iterations >= config.max_iterations) return out;
    const ArmJacobian jac = jacobian(f);
    Eigen::Matrix<double, 6, 6> jjt = jac * jac.transpose();
    jjt.diagonal().array() += lambda2;
    const Eigen::Matrix<double, 6, 1> y = jjt.ldlt().solve(e);
    out.q = clamp_to_limits(out.q + jac.transpose() * y);
    ++out.iterations;
  }
}

}  // namespace simbelief::panda
