<!-- Gradient sky of the authors' 2D scenes: 800x800 texels per face, 1% white random marks. -->
<mujoco>
  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.4 0.6 0.8" rgb2="0 0 0"
             width="800" height="800" mark="random" markrgb="1 1 1" random="0.01"/>
  </asset>
</mujoco>
