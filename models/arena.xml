<!-- The 300 x 200 m map of the paper: floor, lights, a top-down camera over the whole map.
     Physics options live here too, so every track shares them. -->
<mujoco>
  <option timestep="0.02" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="2048"/>
    <!-- znear/zfar are fractions of the model extent (~450 m on the paper track). -->
    <map znear="0.0002" zfar="3"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>
  <default>
    <default class="wall">
      <geom type="box" material="wall" contype="2" conaffinity="2" group="0"/>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" pos="150 100 0" size="160 110 0.1" material="floor"
          contype="1" conaffinity="1" friction="1.0 0.005 0.0001"/>
    <light name="sun" directional="true" pos="150 100 300" dir="0 0.2 -1" diffuse="0.6 0.6 0.6"
           castshadow="false"/>
    <camera name="top" pos="150 100 280" xyaxes="1 0 0 0 1 0" fovy="45"/>
  </worldbody>
</mujoco>
