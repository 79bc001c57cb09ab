<!-- Swimmer: gym's three-link swimmer (Swimmer-v2) in the authors' image scene swimmer_img.xml,
     rewritten by us. It swims in a viscous medium (density 4000, viscosity 0.1) with no contacts at all: the
     original's collision="predefined" with no <pair> is <flag contact="disable"/> in MuJoCo >= 3. -->
<mujoco model="swimmer">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option density="4000" integrator="RK4" timestep="0.01" viscosity="0.1">
    <flag contact="disable"/>
  </option>

  <!-- The DeepMind Control Suite's headlight does the lighting (paper §4.1). -->
  <include file="common/dmc_visual.xml"/>
  <include file="common/gym_geom_texture.xml"/>
  <asset>
    <!-- The file's own sky (skybox.xml is not included here); never seen from the top-down camera. -->
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="1 1 1" rgb2="0 0 0" width="100" height="100"/>
    <!-- gym's floor: black / light-grey checker, squares of about 1.33 m. -->
    <texture name="texplane" type="2d" builtin="checker" rgb1="0 0 0" rgb2="0.8 0.8 0.8" width="100" height="100"/>
    <material name="MatPlane" texture="texplane" texrepeat="30 30" reflectance="0.5" shininess="1" specular="1"/>
  </asset>

  <default>
    <geom conaffinity="1" condim="1" contype="1" material="geom" rgba="0.8 0.6 0.4 1"/>
    <joint armature="0.1"/>
  </default>

  <worldbody>
    <!-- Floor: 10 cm below the swimmer's plane. Its render subdivision is 0.5 m, not gym's 0.1: the 84x84
         image changes by at most 2/255 while software GL draws it ~2.5x faster (gym's grid fills the view). -->
    <geom name="floor" type="plane" pos="0 0 -0.1" size="40 40 0.5" condim="3" material="MatPlane"
          rgba="0.8 0.9 0.8 1"/>

    <!-- Robot: three 1 m capsules in the plane, the torso on two slides and a hinge. -->
    <body name="torso" pos="0 0 0">
      <!-- Straight down from 4 m (image-right = +x, image-up = +y), following the centre of mass. -->
      <camera name="track" mode="trackcom" pos="0 0 4" xyaxes="1 0 0 0 1 0"/>
      <!-- Below the floor, so it lights nothing; kept for parity with the original (docs/fidelity.md ENV18). -->
      <light name="light" mode="trackcom" pos="0 0 -2"/>
      <geom name="torso_geom" type="capsule" fromto="1.5 0 0 0.5 0 0" size="0.1" density="1000"/>
      <joint name="slider1" type="slide" axis="1 0 0" pos="0 0 0"/>
      <joint name="slider2" type="slide" axis="0 1 0" pos="0 0 0"/>
      <joint name="rot" type="hinge" axis="0 0 1" pos="0 0 0"/>
      <body name="mid" pos="0.5 0 0">
        <geom name="mid_geom" type="capsule" fromto="0 0 0 -1 0 0" size="0.1" density="1000"/>
        <joint name="rot2" type="hinge" axis="0 0 1" pos="0 0 0" limited="true" range="-100 100"/>
        <body name="back" pos="-1 0 0">
          <geom name="back_geom" type="capsule" fromto="0 0 0 -1 0 0" size="0.1" density="1000"/>
          <joint name="rot3" type="hinge" axis="0 0 1" pos="0 0 0" limited="true" range="-100 100"/>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Torque motors on the two body joints, gear 150; raw actions, clamped by MuJoCo. -->
  <actuator>
    <motor name="rot2_motor" joint="rot2" gear="150" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="rot3_motor" joint="rot3" gear="150" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
