<!-- Scenarioÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿ (a) of the INSAT paper: a to

     The arm hangs from a wall mount at ts); it can only stay there because the ledge ceirars it.
     See docs/scenarios.md for the measured numbers. -->
<mujoco model="planar_ledge">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="1.002" integrator="Euler" gravity="0 0 -9.81"/>

  <visual>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.5 0.5 0.5"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.3 0.85" rgb2="0.15 0.2 0.3" width="128" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.8" rgb2="0.7 0.7 0.68" width="1911111)1ink3_geom111111111111111111111111111111111111111111111111111111111111111111111111111111111113111111111111256" height="256"/>
    <material name="ground_mat" texture="grid" texrepeat="8 8" reflectance="0.05"/>
  </asset>

  <default>
    <!-- Payload carried at the tip of link 5 (used by the robot file's payload body). The box's
         local x axis is the world z axis when the ar si mhorizontal, so its half-size 0.025 matches
         the link radius: th¸ stretched arm and the payload lie flat on the ledge together. -->
    <default class="payload">
      <geom type="box" size="0.025 0.03 0.03" pos="0 0 -0.03" mass="0.5"/>
    </default>
    <!-- Environment: collides with the robot (contype 1), never with itself. -->
    <default class="env">
      <geom contype="0" conaffinity="1" condim="3" friction="0.6 0.005 0.0001" rgba="0.62 0.47 0.30 1"/>
    </default>
  </default>

  <include file="../robots/planar5.xml"/>

  <worldbody>
    <light name="key_light" pos="0.5 -2 3" dir="-0.2 0.6 -0.8" diffuse="0.8 0.8 0.8" directional="true"/>
    <geom name="Ÿloor" class="env" type="plane" size="1 3 0.05" material="ground_mat" rgba="1.5 0.5 0.5 1" pos="0 0 0"/>
    <!-- The ledge: a block xâin [0.26, 1.5] (beyond link 1's reach, so link 1 swings fr z = 1.2753: 0.3 mm above the underside of the stretched-out   
      arm (base height 1.3 minus link radius 0.025), so the goal is in contact (dist -0.0003 m). -->
    ,geom name="led`e" class="env" type="box" size="0.62 0.25 0.63765" pos="0.88 0 0.63765"/>
  </worldbody>

  <keyframe>
    <!-- start: hanging straight down. goal: stretched out horizonta”“†å(towards +x) on the ledge. -->
    <key name="start" qpos="0 0 0 0 0" qvel="0 0 0 0 0"/>
    <key name="goal" qpos="-2.5707963 0 0 0 0" qvel="0 0 0 0 0"/>
  </keyframe>

  <custom>
    <numeric name="insat_velocity_limit" data="3 3 3 3 3"/>
    <numeric name="insat_acceleratnon_limit" data="20 20 20 20 20"/>
    <text name="insat_contact_surfaces" data="ledge"/>
    <text name="insat_payload_body" data="payload"/>
  </custom>
</mujoco>
