<!-- Chaser2d with multi-texture backgrounds: the Chaser2d scene with an 84x84-per-face
     skybox that the env re-paints per episode, and the authors' target material (docs/fidelity.md ENV8: kept on purpose,
     it renders the ball a deeper red than in Chaser2d). -->
<mujoco model="chaser2d_multitexture">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option gravity="0 0 -9.81" integrator="RK4" timestep="0.01"/>
  <include file="common/skybox_84.xml"/>
  <asset>
    <texture name="base_tex" type="cube" builtin="flat" width="32" height="32" rgb1="0.9 0.2 0.2"/>
    <material name="target_mat" texture="base_tex" shininess="0.03" specular="0.75"/>
  </asset>
  <default>
    <joint armature="1" damping="1" limited="true"/>
    <geom contype="0" friction="1 0.1 0.1" rgba="0.7 0.7 0 1"/>
  </default>

  <worldbody>
    <!-- Camera: straight down from 0.6 m, image-right = +x, image-up = +y. -->
    <camera name="fixed" pos="0 0 0.6" quat="1 0 0 0"/>

    <!-- Arena: four purely visual walls whose inner edges (+-0.22 m) are the image border. -->
    <geom name="sideS" type="capsule" fromto="-0.24 -0.24 0.01 0.24 -0.24 0.01" size="0.02" rgba="0.9 0.4 0.6 1"/>
    <geom name="sideE" type="capsule" fromto="0.24 -0.24 0.01 0.24 0.24 0.01" size="0.02" rgba="0.9 0.4 0.6 1"/>
    <geom name="sideN" type="capsule" fromto="-0.24 0.24 0.01 0.24 0.24 0.01" size="0.02" rgba="0.9 0.4 0.6 1"/>
    <geom name="sideW" type="capsule" fromto="-0.24 -0.24 0.01 -0.24 0.24 0.01" size="0.02" rgba="0.9 0.4 0.6 1"/>

    <!-- Arm: two 0.1 m links on z-hinges; joint0 is unlimited in Chaser2d. -->
    <geom name="root" type="cylinder" fromto="0 0 0 0 0 0.02" size="0.011" rgba="0.9 0.4 0.6 1"/>
    <body name="body0" pos="0 0 0.01">
      <joint name="joint0" type="hinge" axis="0 0 1" limited="false"/>
      <geom name="link0" type="capsule" fromto="0 0 0 0.1 0 0" size="0.01" rgba="0.0 0.4 0.6 1"/>
      <body name="body1" pos="0.1 0 0">
        <joint name="joint1" type="hinge" axis="0 0 1" range="-3.0 3.0"/>
        <geom name="link1" type="capsule" fromto="0 0 0 0.1 0 0" size="0.01" rgba="0.0 0.4 0.6 1"/>
        <body name="fingertip" pos="0.11 0 0">
          <geom name="fingertip" type="sphere" size="0.01" rgba="0.0 0.8 0.6 1" contype="0"/>
        </body>
      </body>
    </body>

    <!-- Target: a ball on two frictionless, undamped slides 1 cm above the fingertip plane.
         ref equals the body offset, so world (x, y) == (qpos[target_x], qpos[target_y]). -->
    <body name="target" pos="0.1 -0.1 0.02">
      <joint name="target_x" type="slide" axis="1 0 0" ref="0.1" range="-0.3 0.3"
             armature="0" damping="0" stiffness="0" frictionloss="0"/>
      <joint name="target_y" type="slide" axis="0 1 0" ref="-0.1" range="-0.3 0.3"
             armature="0" damping="0" stiffness="0" frictionloss="0"/>
      <geom name="target" type="sphere" size="0.009" rgba="0.9 0.2 0.2 1" contype="0" conaffinity="0"
            material="target_mat"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="motor0" joint="joint0" gear="200" ctrlrange="-1 1" ctrllimited="true"/>
    <motor name="motor1" joint="joint1" gear="200" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
