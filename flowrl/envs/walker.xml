<!-- Walker: gym's planar biped (Walker2d-v2) in the authors' image scene walker2d_img.xml.
     Rewritten by us in local coordinates from the original's global coordinates: every body frame keeps the
     original's (physically irrelevant) origin, so joint and geom offsets below are the global values minus
     the body origin. Both feet's invalid "0.2/2" is 0.1. -->
<mujoco model="walker">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option integrator="RK4" timestep="0.002"/>

  <!-- Scene style of the DeepMind Control Suite (paper §4.1); only skybox.xml's sky is defined (docs/fidelity.md). -->
  <include file="common/dmc_visual.xml"/>
  <include file="common/skybox.xml"/>
  <include file="common/dmc_grid.xml"/>

  <default>
    <joint armature="0.01" damping="0.1" limited="true"/>
    <!-- conaffinity 0 on the robot: its geoms collide with the ground only, never with each other. -->
    <geom conaffinity="0" condim="3" contype="1" density="1000" friction="0.7 0.1 0.1" rgba="0.8 0.6 0.4 1"/>
    <default class="left">
      <geom rgba="0.7 0.3 0.6 1"/>
    </default>
  </default>

  <worldbody>
    <!-- Ground: a 1.6 m wide strip from x = -82 to 198, condim 3 and friction 0.7 from the defaults. Like the
         original, it keeps the default geom rgba, which tints the blue grid with the robot's sand. -->
    <geom name="ground" type="plane" pos="58 0 0" size="140 0.8 0.1" conaffinity="1" material="grid"/>

    <!-- Robot: torso at z = 1.25 on two slides and a hinge, then a right and a left leg. -->
    <body name="torso" pos="0 0 1.25">
      <!-- Side view from 3 m that follows the robot's centre of mass; camera id 0. -->
      <camera name="track" mode="trackcom" pos="0 -3 -0.25" xyaxes="1 0 0 0 0 1"/>
      <light name="light" mode="trackcom" pos="0 0 0.75"/>
      <joint name="rootx" type="slide" axis="1 0 0" pos="0 0 -1.25" armature="0" damping="0" limited="false"/>
      <joint name="rootz" type="slide" axis="0 0 1" pos="0 0 -1.25" ref="1.25" armature="0" damping="0"
             limited="false"/>
      <joint name="rooty" type="hinge" axis="0 1 0" pos="0 0 0" armature="0" damping="0" limited="false"/>
      <geom name="torso_geom" type="capsule" fromto="0 0 0.2 0 0 -0.2" size="0.05" friction="0.9"/>

      <!-- Right leg. -->
      <body name="thigh" pos="0 0 -0.2">
        <joint name="thigh_joint" type="hinge" axis="0 -1 0" pos="0 0 0" range="-150 0"/>
        <geom name="thigh_geom" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05" friction="0.9"/>
        <body name="leg" pos="0 0 -0.7">
          <joint name="leg_joint" type="hinge" axis="0 -1 0" pos="0 0 0.25" range="-150 0"/>
          <geom name="leg_geom" type="capsule" fromto="0 0 0.25 0 0 -0.25" size="0.04" friction="0.9"/>
          <body name="foot" pos="0.1 0 -0.25">
            <joint name="foot_joint" type="hinge" axis="0 -1 0" pos="-0.1 0 0" range="-45 45"/>
            <geom name="foot_geom" type="capsule" fromto="-0.1 0 0 0.1 0 0" size="0.06" friction="0.9"/>
          </body>
        </body>
      </body>

      <!-- Left leg: the same geometry in purple; its foot has friction 1.9. -->
      <body name="thigh_left" pos="0 0 -0.2" childclass="left">
        <joint name="thigh_left_joint" type="hinge" axis="0 -1 0" pos="0 0 0" range="-150 0"/>
        <geom name="thigh_left_geom" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05" friction="0.9"/>
        <body name="leg_left" pos="0 0 -0.7">
          <joint name="leg_left_joint" type="hinge" axis="0 -1 0" pos="0 0 0.25" range="-150 0"/>
          <geom name="leg_left_geom" type="capsule" fromto="0 0 0.25 0 0 -0.25" size="0.04" friction="0.9"/>
          <body name="foot_left" pos="0.1 0 -0.25">
            <joint name="foot_left_joint" type="hinge" axis="0 -1 0" pos="-0.1 0 0" range="-45 45"/>
            <geom name="foot_left_geom" type="capsule" fromto="-0.1 0 0 0.1 0 0" size="0.06" friction="1.9"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Torque motors, gear 100; the env passes the raw action and MuJoCo clamps ctrl to [-1, 1]. -->
  <actuator>
    <motor name="thigh_motor" joint="thigh_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="leg_motor" joint="leg_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="foot_motor" joint="foot_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="thigh_left_motor" joint="thigh_left_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="leg_left_motor" joint="leg_left_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="foot_left_motor" joint="foot_left_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
