<!--
  The single-wheel test bench of terramechanics (Ding et al. 2011; Ishigami et al. 2007): a
  carriage travels along x at constant speed over a bin of sand; a hub on it is free to move
  vertically and carries the vertical load; the wheel turns on the hub at the rate that gives the
  slip asked for. rover_sim/wheel_rig.py sets the wheel's size, the load (the hub's mass), the
  slip angle (the hub's yaw), the sand bin's surface and the soil (rover_sim/soil) at run time;
  the values here are a Pioneer AT wheel under a quarter of the rover, straight ahead.

  Frame: x along the bin, z up; the sand's nominal surface is z = 0.
-->
<mujoco model="single-wheel rig">
  <compiler angle="radian" autolimits="true"/>
  <option integrator="implicitfast" cone="elliptic"/>

  <default>
    <default class="rig">
      <!-- The carriage and the hub slide without friction: the rig measures the soil alone. -->
      <joint type="slide" damping="0" frictionloss="0" armature="0"/>
      <geom contype="0" conaffinity="0" group="2" mass="0"/>
    </default>
    <default class="tyre">
      <!-- A Pioneer AT wheel (models/pioneer_at): radius 0.111 m, width 0.075 m, 1.2 kg. -->
      <geom type="cylinder" size="0.111 0.0375" euler="1.5707963267948966 0 0" mass="1.2"
            contype="2" conaffinity="0" condim="3" rgba="0.1 0.1 0.1 1"/>
    </default>
  </default>

  <asset>
    <hfield name="bin" nrow="2" ncol="2" size="3 0.5 0.001 0.05"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <!-- The floor under the sand (its height is the soil's sand_depth_m) and the sand surface;
         the floor's contact is the robots' scenes' (models/pioneer_at/scene.xml): friction 0.6,
         impedance from zero at touch. -->
    <geom name="floor" type="plane" size="4 1 0.1" pos="0 0 -0.3" priority="1" condim="3"
          friction="0.6 0.005 0.0001" solimp="0 0.95 0.001" contype="0" conaffinity="3"
          rgba="0.35 0.35 0.38 1"/>
    <geom name="sand" type="hfield" hfield="bin" pos="0 0 -0.001" contype="0" conaffinity="0"
          rgba="0.85 0.75 0.55 1"/>
    <body name="carriage" pos="-2 0 0.2" childclass="rig">
      <joint name="travel" axis="1 0 0"/>
      <geom name="carriage" type="box" size="0.1 0.1 0.02" mass="10"/>
      <body name="hub" pos="0 0 0">
        <joint name="heave" axis="0 0 1"/>
        <geom name="hub" type="box" size="0.02 0.02 0.02" mass="5.32"/>
        <body name="wheel" pos="0 0 0">
          <joint name="spin" type="hinge" axis="0 1 0"/>
          <geom name="tyre" class="tyre"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Stiff velocity servos: the carriage's speed and the wheel's rate are imposed (kv in
         N s/m and N m s/rad; implicitfast integrates their damping implicitly). -->
    <velocity name="travel" joint="travel" kv="200000"/>
    <velocity name="spin" joint="spin" kv="2000"/>
  </actuator>

  <sensor>
    <framepos name="hub_pos" objtype="body" objname="hub"/>
  </sensor>
</mujoco>
