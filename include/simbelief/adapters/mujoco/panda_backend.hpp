// SPDX-License-Identifier: MIT
/// @file
/// @brief The MuJoCo Panda backends: MujocoPandaBackend (arm and table, for Reach) and
/// MujocoPandaObjectBackend (plus the 4 cm cube, for Push and Pick-And-Place): MJCF generated in C++
/// from arm_table.hpp, loaded through MuJoCo's in-memory VFS, under force-limited position servos with
/// gravity compensation and the implicit integrator (docs/environments.md §4, §5, §7, §8).
///
/// Needs the `simbelief::mujoco` CMake target (-DSIMBELIEF_WITH_MUJOCO=ON; MuJoCo >= 2.2). Not part of
/// <simbelief/simbelief.hpp>, which stays dependency-free.
///
/// The model (`panda_mjcf(config, with_cube)` returns its text; nothing is copied from a URDF, MJCF
/// or mesh of another project, only the table's physical facts are used):
/// - Options: timestep `substep_dt` (1/500 s), gravity -9.81, the `implicit` integrator, the elliptic
///   friction cone, impratio 10. One environment step = `substeps` (20) calls of mj_step1 / mj_step2.
/// - The arm: bodies link1..link7 nested under a fixed base at (-0.6, 0, 0), each with `pos` = the
///   joint origin and `quat` = Rx(roll) (URDF conventions, as arm_table.hpp), a hinge about `0 0 1`
///   with the table's limits and armature `arm_armature` (0.1: without it the light distal links
///   chatter under the stiff servo and a grasped cube squirts out), its identified mass at the joint
///   frame with the inertia of a solid cylinder (as the Bullet backend), and a sphere collider; the hand body 0.107 along joint 7's z
///   with `quat` = Rz(-pi/4), 0.73 kg, a box collider and the grasp point as the site `grasp` 0.105
///   along its z; two finger bodies 0.0584 along the hand z with slide joints along +y and -y,
///   [0, 0.04], 0.015 kg, armature `finger_armature`, damping `finger_damping`, and the pad boxes
///   (2 x 1.6 x 5.35 cm, inner face on the finger frame's y = 0 plane, so the gap is the opening).
///   Arm geoms never collide with each other (contype/conaffinity bits: arm, scene, cube).
/// - Actuators: one `general` affine position servo per controlled joint, force = kp (q* - q) - kv q-dot
///   clamped to panda-gym's limits [87, 87, 87, 87, 12, 120, 120, 170, 170] (`forcelimited`); arm
///   kp `arm_kp` (20000), kv `arm_kv` (500), fingers kp `finger_kp` (8000).
/// - Gravity compensation: MuJoCo 2.2 has no `gravcomp` body attribute, so every substep writes
///   `qfrc_applied = qfrc_bias` on the arm's dofs between mj_step1 and mj_step2 (without it a servo
///   retargeted from the current pose every step lets the arm ratchet downwards, §4).
/// - Scene: the table box (half extents 0.55, 0.35, 0.2 at (-0.3, 0, -0.2), top at z = 0) and a plane at
///   z = -0.4. Frictions are set so that MuJoCo's max-combination reproduces Bullet's products: table
///   0.25, cube 0.25, pads 0.5 (pad-cube 0.5, cube-table 0.25), other arm geoms `link_friction`.
/// - Cube (MujocoPandaObjectBackend only): a free body, a 4 cm box of 1 kg.
/// - Contacts of the pads and the cube: solref "0.004 1", solimp "0.95 0.99 0.001", condim 4 (the soft
///   defaults let the fingers sink 2 mm into the cube, §4).
///
/// **Determinism and copies.** A MujocoSim copy duplicates the model and all of mjData (including the
/// solver's warm start), so a copy continues bit-identically to the original at any time. A reset
/// calls mj_resetData before writing the pose, so an episode depends only on its reset state and its
/// actions, never on earlier episodes. Steps allocate nothing (MuJoCo's arena is preallocated).
#pragma once
#include <simbelief/adapters/mujoco/mujoco_model.hpp>
#include <simbelief/core/error.hpp>
#include <simbelief/core/types.hpp>
#include <simbelief/env/panda/arm_table.hpp>
#include <simbelief/env/panda/backend.hpp>
#include <simbelief/env/panda/kinematics.hpp>

#include <array>
#include <charconv>
#include <cmath>
#include <string>

namespace simbelief::panda {

/// Configuration of the MuJoCo Panda backends. Defaults are docs/environments.md §4's best configuration
/// (arm kp 20000, kv 500, implicit integrator, stiff contacts), which measured Reach 50/50, Push 20/20
/// and Pick-And-Place 20/20 there. The arm's and the cube's physical facts (frames, limits, masses,
/// forces, sizes) are those of arm_table.hpp.
struct MujocoBackendConfig {
  Index substeps = substeps_per_step;     ///< mj_step1/mj_step2 pairs per environment step (20)
  double substep_dt = panda::substep_dt;  ///< the model's timestep (1/500 s)
  double gravity = panda::gravity_z;      ///< world z gravity (m/s^2)
  bool implicit_integrator = true;        ///< MuJoCo's `implicit` integrator (false: semi-implicit Euler)
  bool gravity_compensation = true;       ///< qfrc_applied = qfrc_bias on the arm dofs every substep
  double arm_kp = 20000.0;                ///< arm servo stiffness (N m / rad)
  double arm_kv = 500.0;                  ///< arm servo damping (N m s / rad)
  double arm_armature = 0.1;              ///< armature of the arm joints (kg m^2); 0 lets the light distal links chatter under kp 20000 at 1/500 s
  double arm_damping = 0.0;               ///< passive damping of the arm joints (N m s / rad)
  double finger_kp = 8000.0;              ///< finger servo stiffness (N / m); squeeze ~160 N, below the 170 N limit
  double finger_kv = 0.0;                 ///< finger servo damping (N s / m)
  double finger_armature = 0.2;           ///< armature of the finger joints (kg)
  double finger_damping = 100.0;          ///< passive damping of the finger joints (N s / m)
  Index solver_iterations = 100;          ///< MuJoCo's constraint solver iterations (its default)
  bool elliptic_cone = true;              ///< elliptic friction cone (false: pyramidal)
  double impratio = 10.0;                 ///< frictional-to-normal impedance ratio
  Index contact_condim = 4;               ///< contact dimensionality of the pads and the cube (3, 4 or 6)
  std::array<double, 2> contact_solref{0.004, 1.0};            ///< solref of the pads and the cube
  std::array<double, 3> contact_solimp{0.95, 0.99, 0.001};     ///< solimp of the pads and the cube
  double table_friction = 0.25;           ///< sliding friction of the table and the plane
  double cube_friction = 0.25;            ///< sliding friction of the cube (max-combination: cube-table 0.25)
  double pad_friction = 0.5;              ///< sliding friction of the pads (pad-cube 0.5)
  double link_friction = 0.25;            ///< sliding friction of the link spheres and the hand box
  double torsional_friction = 0.005;      ///< torsional friction of the pads and the cube (condim >= 4; m)
  double link_collider_radius = 0.04;     ///< the sphere collider of each arm link (m), at its joint frame
  double link_inertia_radius = 0.06;      ///< link inertias: solid cylinders of this radius (m) ...
  double link_inertia_length = 0.15;      ///< ... and this length along the joint axis (m)
  std::array<double, 3> hand_half_extents{0.03, 0.1, 0.028};  ///< hand box collider, hand frame (m)
  double hand_box_offset = 0.028;         ///< hand box centre along the hand z axis (m)
};

namespace mujoco_detail {
// Collision bits: arm geoms never collide with each other; the scene and the cube collide with both.
inline constexpr int arm_bit = 2;
inline constexpr int scene_bit = 1;
inline constexpr int cube_bit = 4;
// qpos / qvel layout: 7 arm hinges, 2 finger slides, then (object backend) the cube's free joint.
inline constexpr int num_robot_dofs = arm_dof + 2;
inline constexpr int cube_qpos = num_robot_dofs;  // position 3, quaternion (w, x, y, z) 4
inline constexpr int cube_qvel = num_robot_dofs;  // linear velocity 3 (world), angular velocity 3 (body frame)

// Shortest round-trip decimal text of a double (the MJCF stays exact; locale-independent).
inline std::string num(double x) {
  char buf[32];
  const auto end = std::to_chars(buf, buf + sizeof buf, x).ptr;
  return std::string(buf, end);
}
inline std::string vec3(const std::array<double, 3>& v) { return num(v[0]) + " " + num(v[1]) + " " + num(v[2]); }
// MuJoCo quaternions are (w, x, y, z).
inline std::string quat_rx(double a) { return num(std::cos(a / 2)) + " " + num(std::sin(a / 2)) + " 0 0"; }
inline std::string quat_rz(double a) { return num(std::cos(a / 2)) + " 0 0 " + num(std::sin(a / 2)); }
inline std::string box_inertia(double m, double x, double y, double z) {
  return num(m * (y * y + z * z) / 12) + " " + num(m * (x * x + z * z) / 12) + " " + num(m * (x * x + y * y) / 12);
}
}  // namespace mujoco_detail

/// The MJCF of the Panda scene, generated from arm_table.hpp and `c` (see the file comment).
/// `with_cube` adds the cube's free body after the arm (so the robot's dofs come first).
inline std::string panda_mjcf(const MujocoBackendConfig& c, bool with_cube) {
  using namespace mujoco_detail;
  const std::string arm_geom = " contype=\"" + std::to_string(arm_bit) + "\" conaffinity=\"0\"";
  const std::string contact = " condim=\"" + std::to_string(c.contact_condim) + "\" solref=\"" + num(c.contact_solref[0]) +
                              " " + num(c.contact_solref[1]) + "\" solimp=\"" + num(c.contact_solimp[0]) + " " +
                              num(c.contact_solimp[1]) + " " + num(c.contact_solimp[2]) + "\"";
  std::string x;
  x.reserve(8192);
  x += "<mujoco model=\"simbelief_panda\">\n";
  x += "  <compiler angle=\"radian\" coordinate=\"local\"/>\n";
  x += "  <option timestep=\"" + num(c.substep_dt) + "\" gravity=\"0 0 " + num(c.gravity) + "\" integrator=\"" +
       (c.implicit_integrator ? "implicit" : "Euler") + "\" cone=\"" + (c.elliptic_cone ? "elliptic" : "pyramidal") +
       "\" impratio=\"" + num(c.impratio) + "\" iterations=\"" + std::to_string(c.solver_iterations) + "\"/>\n";
  x += "  <worldbody>\n";
  const std::string scene = " contype=\"" + std::to_string(scene_bit) + "\" conaffinity=\"" +
                            std::to_string(arm_bit | cube_bit) + "\" friction=\"" + num(c.table_friction) +
                            " 0.005 0.0001\"";
  x += "    <geom name=\"plane\" type=\"plane\" pos=\"0 0 " + num(plane_z) + "\" size=\"5 5 0.1\"" + scene + "/>\n";
  x += "    <geom name=\"table\" type=\"box\" pos=\"" + vec3(table_center) + "\" size=\"" + vec3(table_half_extents) +
       "\"" + scene + "/>\n";
  x += "    <body name=\"base\" pos=\"" + vec3(base_position) + "\">\n";
  std::string indent = "      ";
  const double r = c.link_inertia_radius, len = c.link_inertia_length;
  const std::string link_geom = "<geom type=\"sphere\" size=\"" + num(c.link_collider_radius) + "\"" + arm_geom +
                                " friction=\"" + num(c.link_friction) + " 0.005 0.0001\"/>";
  for (int i = 0; i < arm_dof; ++i) {
    const JointSpec& j = joints[std::size_t(i)];
    const std::string n = std::to_string(i + 1);
    const double ixx = j.link_mass * (3 * r * r + len * len) / 12, izz = j.link_mass * r * r / 2;
    x += indent + "<body name=\"link" + n + "\" pos=\"" + vec3(j.origin) + "\" quat=\"" + quat_rx(j.roll) + "\">\n";
    x += indent + "  <joint name=\"joint" + n + "\" type=\"hinge\" axis=\"0 0 1\" limited=\"true\" range=\"" +
         num(j.lower) + " " + num(j.upper) + "\" armature=\"" + num(c.arm_armature) + "\" damping=\"" +
         num(c.arm_damping) + "\"/>\n";
    x += indent + "  <inertial pos=\"0 0 0\" mass=\"" + num(j.link_mass) + "\" diaginertia=\"" + num(ixx) + " " +
         num(ixx) + " " + num(izz) + "\"/>\n";
    x += indent + "  " + link_geom + "\n";
    indent += "  ";
  }
  const auto& h = c.hand_half_extents;
  x += indent + "<body name=\"hand\" pos=\"0 0 " + num(flange_offset) + "\" quat=\"" + quat_rz(hand_yaw) + "\">\n";
  x += indent + "  <inertial pos=\"0 0 0\" mass=\"" + num(hand_mass) + "\" diaginertia=\"" +
       box_inertia(hand_mass, 2 * h[0], 2 * h[1], 2 * h[2]) + "\"/>\n";
  x += indent + "  <geom name=\"hand\" type=\"box\" pos=\"0 0 " + num(c.hand_box_offset) + "\" size=\"" + vec3(h) +
       "\"" + arm_geom + " friction=\"" + num(c.link_friction) + " 0.005 0.0001\"/>\n";
  x += indent + "  <site name=\"grasp\" pos=\"0 0 " + num(grasp_offset) + "\" size=\"0.005\"/>\n";
  const std::string pad_inertia = box_inertia(finger_mass, pad_size[0], pad_size[1], pad_size[2]);
  const std::string pad_half = num(pad_size[0] / 2) + " " + num(pad_size[1] / 2) + " " + num(pad_size[2] / 2);
  for (int f = 0; f < 2; ++f) {
    const char* side = f == 0 ? "left" : "right";
    const std::array<double, 3>& axis = f == 0 ? left_finger_axis : right_finger_axis;
    const double y = f == 0 ? pad_size[1] / 2 : -pad_size[1] / 2;
    x += indent + "  <body name=\"" + side + "_finger\" pos=\"0 0 " + num(finger_offset) + "\">\n";
    x += indent + "    <joint name=\"" + side + "_finger\" type=\"slide\" axis=\"" + vec3(axis) +
         "\" limited=\"true\" range=\"" + num(finger_lower) + " " + num(finger_upper) + "\" armature=\"" +
         num(c.finger_armature) + "\" damping=\"" + num(c.finger_damping) + "\"/>\n";
    x += indent + "    <inertial pos=\"0 0 0\" mass=\"" + num(finger_mass) + "\" diaginertia=\"" + pad_inertia + "\"/>\n";
    x += indent + "    <geom name=\"" + side + "_pad\" type=\"box\" pos=\"0 " + num(y) + " " + num(pad_center_offset) +
         "\" size=\"" + pad_half + "\"" + arm_geom + " friction=\"" + num(c.pad_friction) + " " +
         num(c.torsional_friction) + " 0.0001\"" + contact + "/>\n";
    x += indent + "  </body>\n";
  }
  x += indent + "</body>\n";
  for (int i = arm_dof; i >= 0; --i) {
    indent.resize(indent.size() - 2);
    x += indent + "</body>\n";
  }
  if (with_cube) {
    x += "    <body name=\"cube\" pos=\"0 0 " + num(cube_size / 2) + "\">\n";
    x += "      <freejoint name=\"cube\"/>\n";
    x += "      <geom name=\"cube\" type=\"box\" size=\"" + vec3({cube_size / 2, cube_size / 2, cube_size / 2}) +
         "\" mass=\"" + num(cube_mass) + "\" contype=\"" + std::to_string(cube_bit) + "\" conaffinity=\"" +
         std::to_string(arm_bit | scene_bit | cube_bit) + "\" friction=\"" + num(c.cube_friction) + " " +
         num(c.torsional_friction) + " 0.0001\"" + contact + "/>\n";
    x += "    </body>\n";
  }
  x += "  </worldbody>\n  <actuator>\n";
  for (int i = 0; i < num_robot_dofs; ++i) {
    const bool arm = i < arm_dof;
    const std::string joint = arm ? "joint" + std::to_string(i + 1) : (i == arm_dof ? "left_finger" : "right_finger");
    const double kp = arm ? c.arm_kp : c.finger_kp, kv = arm ? c.arm_kv : c.finger_kv;
    const double f = max_forces[std::size_t(i)];
    x += "    <general name=\"" + joint + "\" joint=\"" + joint +
         "\" gaintype=\"fixed\" biastype=\"affine\" gainprm=\"" + num(kp) + "\" biasprm=\"0 " + num(-kp) + " " +
         num(-kv) + "\" forcelimited=\"true\" forcerange=\"" + num(-f) + " " + num(f) + "\"/>\n";
  }
  x += "  </actuator>\n</mujoco>\n";
  return x;
}

/// The Panda arm on MuJoCo (see the file comment for the model, the servos and the copy semantics).
/// @tparam WithCube false: arm and table (Reach; models PandaBackend); true: plus the cube (Push,
/// Pick-And-Place; models PandaObjectBackend).
/// @throws ConfigError from the constructor for an invalid configuration; MujocoError if MuJoCo
/// refuses the generated model
template <bool WithCube>
class BasicMujocoPandaBackend {
 public:
  using Config = MujocoBackendConfig;
  static constexpr bool with_cube = WithCube;

  explicit BasicMujocoPandaBackend(Config config = {})
      : config_(validated(config)),
        sim_(MujocoSim::from_string(panda_mjcf(config_, WithCube), WithCube ? "simbelief_panda_cube.xml"
                                                                             : "simbelief_panda.xml")) {
    const mjModel* m = sim_.model();
    const int nq = mujoco_detail::num_robot_dofs + (WithCube ? 7 : 0);
    const int nv = mujoco_detail::num_robot_dofs + (WithCube ? 6 : 0);
    if (m->nq != nq || m->nv != nv || m->nu != mujoco_detail::num_robot_dofs) {
      throw MujocoError("MujocoPandaBackend: the generated model has unexpected sizes");
    }
    grasp_site_ = mj_name2id(m, mjOBJ_SITE, "grasp");
    reset(neutral_arm(), Eigen::Vector2d::Zero());
  }

  /// Teleports the arm to q (clamped to the limits) and the fingers (clamped to [0, 0.04]) with zero
  /// velocities, servo targets = that pose; the cube (if any) keeps its pose, at rest. Clears all of
  /// MuJoCo's history (mj_resetData), so the next episode does not depend on earlier ones.
  void reset(const ArmVector& q, const Eigen::Vector2d& fingers) {
    const ArmVector qc = clamp_to_limits(q);
    const Eigen::Vector2d fc = fingers.cwiseMax(finger_lower).cwiseMin(finger_upper);
    const ObjectState cube = cube_;
    mjData* d = sim_.data();
    mj_resetData(sim_.model(), d);
    for (int i = 0; i < arm_dof; ++i) d->qpos[i] = qc(i);
    d->qpos[arm_dof] = fc(0);
    d->qpos[arm_dof + 1] = fc(1);
    if constexpr (WithCube) write_cube(cube.position, cube.orientation);
    set_targets({qc, fc});
    mj_forward(sim_.model(), d);
    read();
  }
  /// Servo targets for the next step (arm in rad, fingers in m).
  void set_targets(const JointTargets& t) {
    mjData* d = sim_.data();
    for (int i = 0; i < arm_dof; ++i) d->ctrl[i] = t.arm(i);
    d->ctrl[arm_dof] = t.fingers(0);
    d->ctrl[arm_dof + 1] = t.fingers(1);
  }
  /// One environment step: `substeps` MuJoCo steps of `substep_dt`, with gravity compensation injected
  /// between mj_step1 and mj_step2.
  void step() {
    const mjModel* m = sim_.model();
    mjData* d = sim_.data();
    for (Index k = 0; k < config_.substeps; ++k) {
      mj_step1(m, d);
      if (config_.gravity_compensation) {
        for (int i = 0; i < arm_dof; ++i) d->qfrc_applied[i] = d->qfrc_bias[i];
      }
      mj_step2(m, d);
    }
    read();
  }
  const ArmVector& joint_positions() const { return q_; }
  const ArmVector& joint_velocities() const { return qd_; }
  const Eigen::Vector2d& finger_positions() const { return fingers_; }
  const Eigen::Vector2d& finger_velocities() const { return finger_velocities_; }
  double step_duration() const { return double(config_.substeps) * config_.substep_dt; }
  const Config& config() const { return config_; }

  /// Places the cube (normalised orientation) at rest; recomputes the derived quantities (mj_forward).
  void reset_object(const Eigen::Vector3d& position, const Eigen::Quaterniond& orientation)
    requires WithCube
  {
    mjData* d = sim_.data();
    write_cube(position, orientation.normalized());
    for (int i = 0; i < 6; ++i) d->qvel[mujoco_detail::cube_qvel + i] = 0.0;
    mj_forward(sim_.model(), d);
    read();
  }
  /// The cube's pose and twist, world frame (the free joint's angular velocity is turned from the body
  /// frame into the world frame).
  const ObjectState& object_state() const
    requires WithCube
  {
    return cube_;
  }

  /// The MuJoCo model and data. For tests and diagnostics: changing them directly bypasses the cached
  /// joint and cube state until the next step or reset.
  const MujocoSim& sim() const { return sim_; }
  MujocoSim& sim() { return sim_; }
  /// Id of the grasp-point site.
  int grasp_site() const { return grasp_site_; }

 private:
  static Config validated(Config c) {
    const char* where = "MujocoPandaBackend::Config";
    using simbelief::detail::finite_positive;
    using simbelief::detail::require;
    auto non_negative = [&](double v, const char* field) {
      require(std::isfinite(v) && v >= 0.0, where, field, "must be >= 0 and finite", v);
    };
    require(c.substeps >= 1, where, "substeps", "must be >= 1", c.substeps);
    require(finite_positive(c.substep_dt), where, "substep_dt", "must be > 0 and finite", c.substep_dt);
    require(std::isfinite(c.gravity), where, "gravity", "must be finite", c.gravity);
    require(finite_positive(c.arm_kp), where, "arm_kp", "must be > 0 and finite", c.arm_kp);
    non_negative(c.arm_kv, "arm_kv");
    non_negative(c.arm_armature, "arm_armature");
    non_negative(c.arm_damping, "arm_damping");
    require(finite_positive(c.finger_kp), where, "finger_kp", "must be > 0 and finite", c.finger_kp);
    non_negative(c.finger_kv, "finger_kv");
    non_negative(c.finger_armature, "finger_armature");
    non_negative(c.finger_damping, "finger_damping");
    require(c.solver_iterations >= 1, where, "solver_iterations", "must be >= 1", c.solver_iterations);
    require(finite_positive(c.impratio), where, "impratio", "must be > 0 and finite", c.impratio);
    require(c.contact_condim == 3 || c.contact_condim == 4 || c.contact_condim == 6, where, "contact_condim",
            "must be 3, 4 or 6", c.contact_condim);
    require(finite_positive(c.contact_solref[0]), where, "contact_solref[0]", "must be > 0 and finite",
            c.contact_solref[0]);
    require(finite_positive(c.contact_solref[1]), where, "contact_solref[1]", "must be > 0 and finite",
            c.contact_solref[1]);
    for (int i = 0; i < 2; ++i) {
      const double v = c.contact_solimp[std::size_t(i)];
      require(std::isfinite(v) && v > 0.0 && v < 1.0, where, i == 0 ? "contact_solimp[0]" : "contact_solimp[1]",
              "must be in (0, 1)", v);
    }
    require(finite_positive(c.contact_solimp[2]), where, "contact_solimp[2]", "must be > 0 and finite",
            c.contact_solimp[2]);
    non_negative(c.table_friction, "table_friction");
    non_negative(c.cube_friction, "cube_friction");
    non_negative(c.pad_friction, "pad_friction");
    non_negative(c.link_friction, "link_friction");
    non_negative(c.torsional_friction, "torsional_friction");
    require(finite_positive(c.link_collider_radius), where, "link_collider_radius", "must be > 0 and finite",
            c.link_collider_radius);
    require(finite_positive(c.link_inertia_radius), where, "link_inertia_radius", "must be > 0 and finite",
            c.link_inertia_radius);
    require(finite_positive(c.link_inertia_length), where, "link_inertia_length", "must be > 0 and finite",
            c.link_inertia_length);
    for (double h : c.hand_half_extents) {
      require(finite_positive(h), where, "hand_half_extents", "must be > 0 and finite", h);
    }
    require(std::isfinite(c.hand_box_offset), where, "hand_box_offset", "must be finite", c.hand_box_offset);
    return c;
  }

  void write_cube(const Eigen::Vector3d& p, const Eigen::Quaterniond& o) {
    mjtNum* qpos = sim_.data()->qpos + mujoco_detail::cube_qpos;
    qpos[0] = p.x();
    qpos[1] = p.y();
    qpos[2] = p.z();
    qpos[3] = o.w();
    qpos[4] = o.x();
    qpos[5] = o.y();
    qpos[6] = o.z();
  }

  // Caches the state the accessors return (from qpos and qvel: valid right after mj_step2).
  void read() {
    const mjData* d = sim_.data();
    for (int i = 0; i < arm_dof; ++i) {
      q_(i) = d->qpos[i];
      qd_(i) = d->qvel[i];
    }
    fingers_ = Eigen::Vector2d(d->qpos[arm_dof], d->qpos[arm_dof + 1]);
    finger_velocities_ = Eigen::Vector2d(d->qvel[arm_dof], d->qvel[arm_dof + 1]);
    if constexpr (WithCube) {
      const mjtNum* qpos = d->qpos + mujoco_detail::cube_qpos;
      const mjtNum* qvel = d->qvel + mujoco_detail::cube_qvel;
      cube_.position = Eigen::Vector3d(qpos[0], qpos[1], qpos[2]);
      cube_.orientation = Eigen::Quaterniond(qpos[3], qpos[4], qpos[5], qpos[6]).normalized();
      cube_.linear_velocity = Eigen::Vector3d(qvel[0], qvel[1], qvel[2]);
      cube_.angular_velocity = cube_.orientation * Eigen::Vector3d(qvel[3], qvel[4], qvel[5]);
    }
  }

  Config config_;
  MujocoSim sim_;
  int grasp_site_ = -1;
  ArmVector q_ = neutral_arm();
  ArmVector qd_ = ArmVector::Zero();
  Eigen::Vector2d fingers_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d finger_velocities_ = Eigen::Vector2d::Zero();
  ObjectState cube_{.position = {0.0, 0.0, cube_size / 2}};
};

/// Arm and table (Panda-Reach).
using MujocoPandaBackend = BasicMujocoPandaBackend<false>;
/// Arm, table and the 4 cm cube (Panda-Push, Panda-Pick-And-Place).
using MujocoPandaObjectBackend = BasicMujocoPandaBackend<true>;

static_assert(PandaBackend<MujocoPandaBackend>);
static_assert(!PandaObjectBackend<MujocoPandaBackend>);
static_assert(PandaObjectBackend<MujocoPandaObjectBackend>);

}  // namespace simbelief::panda
