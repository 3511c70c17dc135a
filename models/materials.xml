<!-- Shared textures and materials of every mjdrive scene. -->
<mujoco>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.16 0.18 0.2" rgb2="0.2 0.22 0.24"
             width="256" height="256" mark="edge" markrgb="0.28 0.3 0.32"/>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.45 0.6 0.75" rgb2="0.1 0.12 0.15"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="30 20" texuniform="false" reflectance="0.05"/>
    <material name="wall" rgba="0.82 0.82 0.78 1"/>
    <material name="car_body" rgba="0.95 0.15 0.1 1"/>
    <material name="wheel" rgba="0.08 0.08 0.08 1"/>
    <material name="sensor" rgba="0.1 0.6 1.0 1"/>
  </asset>
</mujoco>
