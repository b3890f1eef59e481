// SPDX-License-Identifier: MIT
/// @file
/// @brief The project's own MJCF for the half-cheetah and the walker2d, as string literals.
///
/// Authored for simbelief in local coordinates from the physical facts of the planar cheetah and
/// walker (segment lengths and radii, joint ranges, gains), so that the compiled models reproduce the
/// golden numbers of docs/environments.md §2 (nq, nv, nu, timestep, body masses and total mass, inertias,
/// gears, damping, stiffness, armature, frictions); `tests/adapters/mujoco` asserts them. Visual-only
/// elements (lights, cameras, textures) are left out: they have no effect on the dynamics.
///
/// Half-cheetah: 7 bodies under the world (torso, back thigh/shin/foot, front thigh/shin/foot), 9 dofs
/// (rootx slide, rootz slide, rooty hinge, 6 leg hinges), capsule geoms at density 1000 rescaled to a
/// total mass of 14 kg, Euler integration with timestep 0.01.
///
/// Walker2d: torso and two 3-segment legs, 9 dofs, capsules at density 1000, RK4 with timestep 0.004
/// (Walker-Rand-Params' value; with frame_skip 4 one env step is 0.016 s). `rootz` has ref 1.25, so
/// qpos[1] is the absolute torso height. The right leg is the first in the tree.
#pragma once

namespace simbelief::mujoco_models {

/// Half-cheetah MJCF (file name used inside the VFS: "simbelief_half_cheetah.xml").
inline constexpr const char* half_cheetah_xml = R"MJCF(<mujoco model="simbelief_half_cheetah">
  <compiler angle="radian" coordinate="local" inertiafromgeom="true" settotalmass="14"/>
  <option timestep="0.01" gravity="0 0 -9.81" integrator="Euler"/>
  <default>
    <joint type="hinge" axis="0 1 0" limited="true" armature="0.1" damping="0.01" stiffness="8"
           solreflimit="0.02 1" solimplimit="0 0.8 0.03"/>
    <geom type="capsule" size="0.046" contype="1" conaffinity="0" condim="3" friction="0.4 0.1 0.1"
          solref="0.02 1" solimp="0 0.8 0.01"/>
    <motor ctrllimited="true" ctrlrange="-1 1"/>
  </default>
  <worldbody>
    <geom name="ground" type="plane" size="40 40 40" conaffinity="1"/>
    <body name="torso" pos="0 0 0.7">
      <joint name="rootx" type="slide" axis="1 0 0" limited="false" armature="0" damping="0" stiffness="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" limited="false" armature="0" damping="0" stiffness="0"/>
      <joint name="rooty" type="hinge" axis="0 1 0" limited="false" armature="0" damping="0" stiffness="0"/>
      <geom name="torso" fromto="-0.5 0 0 0.5 0 0"/>
      <geom name="head" pos="0.6 0 0.1" axisangle="0 1 0 0.87" size="0.046 0.15"/>
      <body name="bthigh" pos="-0.5 0 0">
        <joint name="bthigh" range="-0.52 1.05" stiffness="240" damping="6"/>
        <geom name="bthigh" pos="0.1 0 -0.13" axisangle="0 1 0 -3.8" size="0.046 0.145"/>
        <body name="bshin" pos="0.16 0 -0.25">
          <joint name="bshin" range="-0.785 0.785" stiffness="180" damping="4.5"/>
          <geom name="bshin" pos="-0.14 0 -0.07" axisangle="0 1 0 -2.03" size="0.046 0.15"/>
          <body name="bfoot" pos="-0.28 0 -0.14">
            <joint name="bfoot" range="-0.4 0.785" stiffness="120" damping="3"/>
            <geom name="bfoot" pos="0.03 0 -0.097" axisangle="0 1 0 -0.27" size="0.046 0.094"/>
          </body>
        </body>
      </body>
      <body name="fthigh" pos="0.5 0 0">
        <joint name="fthigh" range="-1 0.7" stiffness="180" damping="4.5"/>
        <geom name="fthigh" pos="-0.07 0 -0.12" axisangle="0 1 0 0.52" size="0.046 0.133"/>
        <body name="fshin" pos="-0.14 0 -0.24">
          <joint name="fshin" range="-1.2 0.87" stiffness="120" damping="3"/>
          <geom name="fshin" pos="0.065 0 -0.09" axisangle="0 1 0 -0.6" size="0.046 0.106"/>
          <body name="ffoot" pos="0.13 0 -0.18">
            <joint name="ffoot" range="-0.5 0.5" stiffness="60" damping="1.5"/>
            <geom name="ffoot" pos="0.045 0 -0.07" axisangle="0 1 0 -0.6" size="0.046 0.07"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="bthigh" joint="bthigh" gear="120"/>
    <motor name="bshin" joint="bshin" gear="90"/>
    <motor name="bfoot" joint="bfoot" gear="60"/>
    <motor name="fthigh" joint="fthigh" gear="120"/>
    <motor name="fshin" joint="fshin" gear="60"/>
    <motor name="ffoot" joint="ffoot" gear="30"/>
  </actuator>
</mujoco>
)MJCF";

/// Walker2d MJCF (file name used inside the VFS: "simbelief_walker2d.xml").
inline constexpr const char* walker2d_xml = R"MJCF(<mujoco model="simbelief_walker2d">
  <compiler angle="degree" coordinate="local" inertiafromgeom="true"/>
  <option timestep="0.004" integrator="RK4"/>
  <default>
    <joint type="hinge" axis="0 -1 0" limited="true" armature="0.01" damping="0.1"/>
    <geom type="capsule" density="1000" contype="1" conaffinity="0" condim="3" friction="0.9 0.1 0.1"/>
    <motor ctrllimited="true" ctrlrange="-1 1" gear="100"/>
  </default>
  <worldbody>
    <geom name="ground" type="plane" size="40 40 40" conaffinity="1" friction="0.7 0.1 0.1"/>
    <body name="torso" pos="0 0 1.25">
      <joint name="rootx" type="slide" axis="1 0 0" limited="false" armature="0" damping="0" stiffness="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" limited="false" armature="0" damping="0" stiffness="0" ref="1.25"/>
      <joint name="rooty" type="hinge" axis="0 -1 0" limited="false" armature="0" damping="0" stiffness="0"/>
      <geom name="torso" fromto="0 0 0.2 0 0 -0.2" size="0.05"/>
      <body name="thigh_right" pos="0 0 -0.2">
        <joint name="thigh_right" range="-150 0"/>
        <geom name="thigh_right" fromto="0 0 0 0 0 -0.45" size="0.05"/>
        <body name="leg_right" pos="0 0 -0.45">
          <joint name="leg_right" range="-150 0"/>
          <geom name="leg_right" fromto="0 0 0 0 0 -0.5" size="0.04"/>
          <body name="foot_right" pos="0 0 -0.5">
            <joint name="foot_right" range="-45 45"/>
            <geom name="foot_right" fromto="0 0 0 0.2 0 0" size="0.06"/>
          </body>
        </body>
      </body>
      <body name="thigh_left" pos="0 0 -0.2">
        <joint name="thigh_left" range="-150 0"/>
        <geom name="thigh_left" fromto="0 0 0 0 0 -0.45" size="0.05"/>
        <body name="leg_left" pos="0 0 -0.45">
          <joint name="leg_left" range="-150 0"/>
          <geom name="leg_left" fromto="0 0 0 0 0 -0.5" size="0.04"/>
          <body name="foot_left" pos="0 0 -0.5">
            <joint name="foot_left" range="-45 45"/>
            <geom name="foot_left" fromto="0 0 0 0.2 0 0" size="0.06" friction="1.9 0.1 0.1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="thigh_right" joint="thigh_right"/>
    <motor name="leg_right" joint="leg_right"/>
    <motor name="foot_right" joint="foot_right"/>
    <motor name="thigh_left" joint="thigh_left"/>
    <motor name="leg_left" joint="leg_left"/>
    <motor name="foot_left" joint="foot_left"/>
  </actuator>
</mujoco>
)MJCF";

}  // namespace simbelief::mujoco_models
