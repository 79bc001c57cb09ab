<!-- Hopper: gym's one-legged hopper (Hopper-v2) in the authors' image scene hopper_img.xml.
     Rewritten by us in local coordinates from the authors' global-coordinate XML: every body frame keeps the
     original's (physically irrelevant) origin, so joint and geom offsets below are the global values minus
     the body origin. The foot body's invalid "0.13/2" is 0.065. -->
<mujoco model="hopper">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option integrator="RK4" timestep="0.002"/>

  <!-- Scene style of the DeepMind Control Suite (paper §4.1); only skybox.xml's sky is defined (docs/fidelity.md). -->
  <include file="common/dmc_visual.xml"/>
  <visual>
    <map znear="0.02"/>
  </visual>
  <include file="common/skybox.xml"/>
  <include file="common/dmc_grid.xml"/>
  <include file="common/gym_geom_texture.xml"/>

  <default>
    <joint armature="1" damping="1" limited="true"/>
    <geom conaffinity="1" condim="1" contype="1" margin="0.001" material="geom" rgba="0.8 0.6 0.4 1"
          solimp="0.8 0.8 0.01" solref="0.02 1"/>
    <motor ctrllimited="true" ctrlrange="-0.4 0.4"/>
  </default>

  <worldbody>
    <!-- Ground: a 1.6 m wide strip from x = -82 to 198. The authors' strip set no condim and so inherited
         condim 1, which makes every foot contact frictionless (docs/fidelity.md ENV5). We give it gym's condim 3;
         HopperEnv(frictionless_floor=True) sets it back to 1.
         Like the original, it keeps the default geom rgba, which tints the blue grid with the robot's sand. -->
    <geom name="ground" type="plane" pos="58 0 0" size="140 0.8 0.1" condim="3" material="grid"/>

    <!-- Robot: torso at z = 1.25 on two slides and a hinge, then thigh, leg and foot. -->
    <body name="torso" pos="0 0 1.25">
      <!-- Side view from 3 m that follows the robot's centre of mass; camera id 0. -->
      <camera name="track" mode="trackcom" pos="0 -3 -0.25" xyaxes="1 0 0 0 0 1"/>
      <light name="light" mode="trackcom" pos="0 0 0.75"/>
      <joint name="rootx" type="slide" axis="1 0 0" pos="0 0 -1.25" armature="0" damping="0" limited="false"/>
      <joint name="rootz" type="slide" axis="0 0 1" pos="0 0 -1.25" ref="1.25" armature="0" damping="0"
             limited="false"/>
      <joint name="rooty" type="hinge" axis="0 1 0" pos="0 0 0" armature="0" damping="0" limited="false"/>
      <geom name="torso_geom" type="capsule" fromto="0 0 0.2 0 0 -0.2" size="0.05" friction="0.9"/>
      <body name="thigh" pos="0 0 -0.2">
        <joint name="thigh_joint" type="hinge" axis="0 -1 0" pos="0 0 0" range="-150 0"/>
        <geom name="thigh_geom" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05" friction="0.9"/>
        <body name="leg" pos="0 0 -0.7">
          <joint name="leg_joint" type="hinge" axis="0 -1 0" pos="0 0 0.25" range="-150 0"/>
          <geom name="leg_geom" type="capsule" fromto="0 0 0.25 0 0 -0.25" size="0.04" friction="0.9"/>
          <body name="foot" pos="0.065 0 -0.25">
            <joint name="foot_joint" type="hinge" axis="0 -1 0" pos="-0.065 0 0" range="-45 45"/>
            <geom name="foot_geom" type="capsule" fromto="-0.195 0 0 0.195 0 0" size="0.06" friction="2.0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Torque motors, gear 200; the env passes the raw action and MuJoCo clamps ctrl to [-1, 1]. -->
  <actuator>
    <motor name="thigh_motor" joint="thigh_joint" gear="200" ctrlrange="-1 1"/>
    <motor name="leg_motor" joint="leg_joint" gear="200" ctrlrange="-1 1"/>
    <motor name="foot_motor" joint="foot_joint" gear="200" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
