<!-- gym's body texture for the locomotion robots: a flat sandy cube map with 1% white
     random marks; the material `geom` multiplies it by each geom's rgba. -->
<mujoco>
  <asset>
    <texture name="texgeom" type="cube" builtin="flat" rgb1="0.8 0.6 0.4" rgb2="0.8 0.6 0.4"
             width="127" height="1278" mark="cross" markrgb="1 1 1" random="0.01"/>
    <material name="geom" texture="texgeom" texuniform="true"/>
  </asset>
</mujoco>
