<!-- A differential-drive car: a chassis on two independently driven wheels and two
     frictionless skids. Speed is a consequence of dynamics: force-limited velocity servos
     drive the wheels (the drive controller in mjdrive/suite/track.py sets their targets), so
     acceleration, braking and cornering grip are limited by motor torque and tyre friction
     (mu = 1). Dimensions (m): chassis 1.2 x 0.8 x 0.25, wheel radius 0.2, track width 0.9;
     mass 43 kg, centre of mass 0.15 m above the ground. Top speed 20 m/s.
     The eight rangefinders sit on the chassis 0.55 m above the ground, above the wheel tops
     (0.4 m), so no ray meets the car itself (MuJoCo excludes only the site's own body). -->
<mujoco>
  <default>
    <default class="car">
      <geom contype="2" conaffinity="2" material="car_body"/>
      <default class="wheel_visual">
        <geom type="cylinder" size="0.2 0.06" euler="90 0 0" contype="0" conaffinity="0"
              material="wheel" mass="0"/>
      </default>
      <default class="wheel_contact">
        <!-- A sphere is the cheapest, smoothest wheel-ground contact. -->
        <geom type="sphere" size="0.2" contype="3" conaffinity="1" friction="1.0 0.005 0.0001"
              group="3" mass="1" condim="3"/>
      </default>
      <default class="skid">
        <geom type="sphere" size="0.1" contype="1" conaffinity="1" condim="1" priority="1" friction="0 0 0"
              group="3" mass="0.5"/>
      </default>
      <default class="ranger">
        <site type="sphere" size="0.05" material="sensor" group="4"/>
      </default>
      <joint damping="0.05" armature="0.01"/>
    </default>
  </default>
  <worldbody>
    <body name="car" pos="0 0 0.2" childclass="car">
      <freejoint name="car_root"/>
      <geom name="chassis" type="box" size="0.6 0.4 0.125" pos="0 0 0.125" mass="10"/>
      <!-- Battery ballast under the axle keeps the centre of mass low: the car slides before
           it can roll over. -->
      <geom name="ballast" type="box" size="0.4 0.3 0.04" pos="0 0 -0.1" mass="30" contype="0"
            conaffinity="0" material="wheel"/>
      <geom name="skid_front" class="skid" pos="0.5 0 -0.098"/>
      <geom name="skid_rear" class="skid" pos="-0.5 0 -0.098"/>
      <geom name="mast" type="cylinder" size="0.04 0.05" pos="0 0 0.3" material="sensor" mass="0.1"
            contype="0" conaffinity="0"/>
      <site name="range_0" class="ranger" pos="0 0 0.35" zaxis="1 0 0"/>
      <site name="range_1" class="ranger" pos="0 0 0.35" zaxis="0.70710678 0.70710678 0"/>
      <site name="range_2" class="ranger" pos="0 0 0.35" zaxis="0 1 0"/>
      <site name="range_3" class="ranger" pos="0 0 0.35" zaxis="-0.70710678 0.70710678 0"/>
      <site name="range_4" class="ranger" pos="0 0 0.35" zaxis="-1 0 0"/>
      <site name="range_5" class="ranger" pos="0 0 0.35" zaxis="-0.70710678 -0.70710678 0"/>
      <site name="range_6" class="ranger" pos="0 0 0.35" zaxis="0 -1 0"/>
      <site name="range_7" class="ranger" pos="0 0 0.35" zaxis="0.70710678 -0.70710678 0"/>
      <camera name="chase" pos="-6 0 3.5" xyaxes="0 -1 0 0.45 0 1" fovy="60"/>
      <body name="wheel_left" pos="0 0.45 0">
        <joint name="wheel_left" type="hinge" axis="0 1 0"/>
        <geom name="wheel_left" class="wheel_contact"/>
        <geom name="wheel_left_visual" class="wheel_visual"/>
      </body>
      <body name="wheel_right" pos="0 -0.45 0">
        <joint name="wheel_right" type="hinge" axis="0 1 0"/>
        <geom name="wheel_right" class="wheel_contact"/>
        <geom name="wheel_right_visual" class="wheel_visual"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- Wheel motors as stiff velocity servos: torque = kv (target - wheel speed), capped at the
         40 N m motor limit. The drive controller (mjdrive/suite/track.py) sets the targets. -->
    <velocity name="motor_left" joint="wheel_left" kv="6" ctrlrange="-110 110" forcerange="-40 40"/>
    <velocity name="motor_right" joint="wheel_right" kv="6" ctrlrange="-110 110" forcerange="-40 40"/>
  </actuator>
  <sensor>
    <rangefinder name="range_0" site="range_0"/>
    <rangefinder name="range_1" site="range_1"/>
    <rangefinder name="range_2" site="range_2"/>
    <rangefinder name="range_3" site="range_3"/>
    <rangefinder name="range_4" site="range_4"/>
    <rangefinder name="range_5" site="range_5"/>
    <rangefinder name="range_6" site="range_6"/>
    <rangefinder name="range_7" site="range_7"/>
  </sensor>
</mujoco>
