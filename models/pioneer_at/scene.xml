<!--
  The indoor sand track of Ojeda & Borenstein, Section 3: 12 m x 2 m, about 3 cm of sand with
  footstep-like depressions. The heightfield's elevation data and size are written at run time
  by rover_sim/model.py from a seeded TrackConfig (a flat patch here, so that this file also
  loads on its own); the soil (rover_sim/soil: the terramechanics that carries the tyres, its
  rut memory and its sensor) is attached there too, from the run's SoilConfig. Loaded alone,
  this file has no soil and the robot stands on the floor under the sand.

  The robot starts at the world origin facing +x; the track spans x in [-1, 11], y in [-1, 1].
-->
<mujoco model="pioneer_at sand track">
  <include file="pioneer_at.xml"/>

  <!-- The physics step is the run's (RunConfig.timestep_s, rover_sim/config.py: the rates have
       their one home there); loaded on its own this file steps at MuJoCo's default. -->
  <option integrator="implicitfast" cone="elliptic"/>

  <statistic center="5 0 0.2" extent="6"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="160" elevation="-25"/>
  </visual>

  <default>
    <default class="sand">
      <!-- The sand surface as a MuJoCo contact for the chassis only (conaffinity 1): the soil
           plugin carries the tyres. A chassis sliding on dry sand: friction tan(29 deg). -->
      <geom type="hfield" condim="3" friction="0.55 0.005 0.0001" contype="0" conaffinity="1"
            material="sand"/>
    </default>
    <default class="floor">
      <!-- The rigid floor under the sand (its height is the soil's sand_depth_m): the chassis
           and the tyres (conaffinity 1 and 2) touch it; a tyre on a sand-dusted floor, 0.6.
           Its impedance starts from zero at touch and reaches MuJoCo's default 0.95 over the
           first millimetre (solimp d0 = 0, where MuJoCo's default is 0.9): a tyre pressing
           through the layer meets a force that grows from nothing instead of a stiff wall, so
           it neither bounces on the floor at the physics step's rate nor slides below the
           friction above (models/pioneer_at/README.md, "Convergence in the physics step"). -->
      <geom type="plane" priority="1" condim="3" friction="0.6 0.005 0.0001"
            solimp="0 0.95 0.001" contype="0" conaffinity="3" material="floor"/>
    </default>
  </default>

  <asset>
    <texture name="sand" type="2d" builtin="flat" rgb1="0.85 0.75 0.55" rgb2="0.75 0.65 0.45"
             width="64" height="64" mark="random" random="0.3" markrgb="0.6 0.5 0.35"/>
    <material name="sand" texture="sand" texrepeat="24 4" reflectance="0"/>
    <material name="floor" rgba="0.35 0.35 0.38 1"/>
    <hfield name="sand" nrow="2" ncol="2" size="6 1 0.001 0.05"/>
  </asset>

  <worldbody>
    <light name="sun" pos="5 0 6" dir="0 0 -1" directional="true"/>
    <geom name="floor" class="floor" size="8 3 0.1" pos="5 0 -0.03"/>
    <geom name="sand" class="sand" hfield="sand" pos="5 0 0"/>
  </worldbody>
</mujoco>
