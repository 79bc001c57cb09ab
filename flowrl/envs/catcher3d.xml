<!-- Catcher3d: a mocap-welded Fetch arm catches balls thrown on parabolas.
     Our rewrite of the authors' catcher.xml. The Fetch robot (robot.xml) and its shared assets, defaults and
     weld (shared.xml) come from the installed gymnasium-robotics package (fetch/); flowrl/envs/_fetch.py
     resolves the two includes there, points meshdir/texturedir at the package and applies the authors'
     robot_catcher.xml changes (mocap geoms removed, cameras fixed/top/top_w on the base, joint limits as compiled
     by MuJoCo 1.50). -->
<mujoco model="catcher3d">
  <!-- No inertiafromgeom: the Fetch <inertial> elements hold (MuJoCo's "auto"). -->
  <compiler angle="radian" coordinate="local"/>
  <!-- Euler (the default integrator), 2 ms; the env runs 20 substeps per step (dt = 0.04 s). -->
  <option timestep="0.002" gravity="0 0 -9.81">
    <flag warmstart="enable"/>
  </option>

  <include file="shared.xml"/>

  <worldbody>
    <!-- Floor: dark grey plane, x in [-2.05, 3.65], y in [0.05, 1.45]; no table. -->
    <geom name="floor0" type="plane" pos="0.8 0.75 0" size="2.85 0.7 1" condim="3" material="floor_mat"/>

    <!-- Target: a 5 cm, 2 kg ball on three lightly damped world-axis slides (unlimited), so its world
         position is (2.2, 0.75, 1.0) + (qpos[tar:x], qpos[tar:y], qpos[tar:z]). It collides with the robot
         and the floor. -->
    <body name="tar" pos="2.2 0.75 1">
      <joint name="tar:x" type="slide" axis="1 0 0" damping="0.01" stiffness="0" frictionloss="0"/>
      <joint name="tar:y" type="slide" axis="0 1 0" damping="0.01" stiffness="0" frictionloss="0"/>
      <joint name="tar:z" type="slide" axis="0 0 1" damping="0.01" stiffness="0" frictionloss="0"/>
      <geom name="tar" type="sphere" size="0.025" condim="3" rgba="1 0 0 1" mass="2"/>
      <site name="tar" type="sphere" size="0.02" rgba="1 0 0 1"/>
    </body>

    <!-- Robot: the Fetch model; base_link at (0.2869, 0.2641, 0) on three slides damped by 1e11. -->
    <include file="robot.xml"/>

    <light name="light0" directional="true" pos="0 0 4" dir="0 0 -1" ambient="0.2 0.2 0.2"
           diffuse="0.8 0.8 0.8" specular="0.3 0.3 0.3" castshadow="false"/>
  </worldbody>
</mujoco>
