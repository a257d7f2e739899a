<!-- Free-space twin of gen3_cabinets.xml (the paper's comparison run, Table I): the same Gen3,
     2.5 kg payload, start and goal keyframes, but no cabinets, so no contact surfaces. Only the
     robot's pedestal and the ground (z = -0.6) remain, as obstacles. Keep the robot, payload and
     keyframes identical to gen3_cabinets.xml.
     insat_contact_surfaces is a single blank (" "): MuJoCo 2.2 rejects an empty text field
     ("text field cannot be empty"); a blank parses to an empty list of names. -->
<mujoco model="gen3_cabinets_freespace">
  <compiler angle="radian" autolimits="true" eulerseq="XYZ"/>
  <option timestep="0.002" integrator="Euler" gravity="0 0 -9.81"/>

  <visual>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.5 0.5 0.5"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.85" rgb2="0.15 0.2 0.3" width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.8" rgb2="0.7 0.7 0.68" width="256" height="256"/>
    <material name="ground_mat" texture="grid" texrepeat="8 8" reflectance="0.05"/>
  </asset>

  <default>
    <default class="payload">
      <geom type="box" size="0.05 0.05 0.05" pos="0 0 0.05" mass="2.5"/>
    </default>
    <default class="env">
      <geom contype="0" conaffinity="1" condim="3" friction="0.6 0.005 0.0001" rgba="0.62 0.47 0.30 1"/>
    </default>
  </default>

  <include file="../robots/gen3.xml"/>

  <worldbody>
    <light name="key_light" pos="0.5 -2 3" dir="-0.2 0.6 -0.8" diffuse="0.8 0.8 0.8" directional="true"/>
    <geom name="ground" class="env" type="plane" size="3 3 0.05" material="ground_mat" rgba="0.5 0.5 0.5 1" pos="0 0 -0.6"/>
    <geom name="pedestal" class="env" type="box" size="0.12 0.12 0.3" pos="0 0 -0.3" rgba="0.3 0.3 0.32 1"/>
  </worldbody>

  <keyframe>
    <key name="start" qpos="-0.433030 0.947167 0 0.825645 0 1.368781 -0.433030" qvel="0 0 0 0 0 0 0"/>
    <key name="goal" qpos="0.382684 0.645377 0 1.435505 0 1.060710 0.382684" qvel="0 0 0 0 0 0 0"/>
  </keyframe>

  <custom>
    <numeric name="insat_velocity_limit" data="1.3963 1.3963 1.3963 1.3963 1.2218 1.2218 1.2218"/>
    <numeric name="insat_acceleration_limit" data="5 5 5 5 8 8 8"/>
    <text name="insat_contact_surfaces" data=" "/>
    <text name="insat_payload_body" data="payload"/>
  </custom>
</mujoco>
