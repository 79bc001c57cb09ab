<!-- KeepUp3d: a mocap-welded Fetch arm keeps a bouncy ball up with a pad.
     Our rewrite of the authors' keep_up.xml. The Fetch robot (robot.xml) and its shared assets, defaults and
     weld (shared.xml) come from the installed gymnasium-robotics package (fetch/); flowrl/envs/_fetch.py
     resolves the two includes there, points meshdir/texturedir at the package and applies the authors'
     robot_keep_up.xml changes (mocap geoms removed, cameras fixed/top/top_w on the base, grip site at the pad
     centre, the pad body "blocker", joint limits as compiled by MuJoCo 1.50). -->
<mujoco model="keepup3d">
  <!-- inertiafromgeom="true": every body's mass and inertia come from its geoms at density 1000; the Fetch
       <inertial> elements are ignored (base 88.8 kg, gripper_link 1.10 kg, pad 0.225 kg). -->
  <compiler angle="radian" coordinate="local" inertiafromgeom="true"/>
  <!-- Euler (the default integrator), 2 ms; the env runs 15 substeps per step (dt = 0.03 s). -->
  <option timestep="0.002" gravity="0 0 -9.81">
    <flag warmstart="enable"/>
  </option>

  <include file="shared.xml"/>

  <worldbody>
    <!-- Floor: dark grey plane, x in [-2.05, 3.65], y in [0.05, 1.45]. -->
    <geom name="floor0" type="plane" pos="0.8 0.75 0" size="2.85 0.7 1" condim="3" material="floor_mat"/>

    <!-- Target: a 5 cm, 10 g ball on three undamped world-axis slides; world position is
         (2.2, 0.75, 1.0) + (qpos[tar:x], qpos[tar:y], qpos[tar:z]). Frictionless, condim 1, and very bouncy:
         solref (0.1, 0.03) is a damping ratio of 0.03, a restitution of about 0.9. -->
    <body name="tar" pos="2.2 0.75 1">
      <joint name="tar:x" type="slide" axis="1 0 0" damping="0" stiffness="0" frictionloss="0"/>
      <joint name="tar:y" type="slide" axis="0 1 0" damping="0" stiffness="0" frictionloss="0"/>
      <joint name="tar:z" type="slide" axis="0 0 1" damping="0" stiffness="0" frictionloss="0"/>
      <geom name="tar" type="sphere" size="0.025" condim="1" rgba="1 0 0 1" mass="0.01" friction="0 0 0"
            solimp="1 1 0" solref="0.1 0.03"/>
      <site name="tar" type="sphere" size="0.02" rgba="1 0 0 1"/>
    </body>

    <!-- Robot: the Fetch model; base_link at (0.2869, 0.2641, 0) on three slides damped by 1e11. -->
    <include file="robot.xml"/>

    <light name="light0" directional="true" pos="0 0 4" dir="0 0 -1" ambient="0.2 0.2 0.2"
           diffuse="0.8 0.8 0.8" specular="0.3 0.3 0.3" castshadow="false"/>
  </worldbody>
</mujoco>
