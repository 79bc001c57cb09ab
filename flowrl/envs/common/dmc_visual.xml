<!-- The DeepMind Control Suite's visual settings, as the authors' locomotion scenes include them
     in their XML: a bright, low-specular headlight does the lighting; near clip 0.01 of the extent. -->
<mujoco>
  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.8 0.8 0.8" specular="0.1 0.1 0.1"/>
    <map znear="0.01"/>
    <quality shadowsize="2048"/>
  </visual>
</mujoco>
