<!-- Scenario (b) of the INSAT paper: a contrived hyper-redundant (9-DoF) UR5-like arm enters a
     rectangular tube and crawls over a step inside it.

     The arm starts folded (upper arm upright, forearm tilted forward, wrist hanging), turned
     0.5 rad away from the tube axis, outside the tube. The tube runs along +x: floor slab
     x in [0.15, 1.40] (top z = 0.044459; it sticks out 0.25 m in front of the entrance as an
     apron), side walls (inner faces y = +-0.15) and ceiling (underside z = 0.394459: 0.35 m clear
     height) x in [0.40, 1.40], and a step (raised floor x in [0.62, 0.775], 0.08 m high) inside.
     Goal: the arm lies in the tube, upper arm on the floor, forearm climbing onto the step, wrist
     back down on the floor beyond the step (tip at x = 1.05). Stretched out like this the arm
     cannot hold itself in free space (joint2, joint3 exceed their limits); it rests on the floor
     and the step. No payload.
     Tube floor, step and walls are contact surfaces; the ceiling and the ground are obstacles.
     Surfaces sit 0.3 mm into the goal configuration's capsules (contact dist -0.0003 m). -->
<mujoco model="hyper9_tube_step">
  <compiler angle="radian" autolimits="true"/>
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
    <default class="env">
      <geom contype="0" conaffinity="1" condim="3" friction="0.6 0.005 0.0001" rgba="0.62 0.47 0.30 1"/>
    </default>
  </default>

  <include file="../robots/hyper9.xml"/>

  <worldbody>
    <light name="key_light" pos="0.5 -2 3" dir="-0.2 0.6 -0.8" diffuse="0.8 0.8 0.8" directional="true"/>
    <geom name="ground" class="env" type="plane" size="3 3 0.05" material="ground_mat" rgba="0.5 0.5 0.5 1" pos="0 0 0"/>
    <!-- Tube: floor slab x in [0.15, 1.40] (it sticks out 0.25 m in front of the entrance as an
         apron), side walls and ceiling x in [0.40, 1.40] (entrance at x = 0.40). -->
    <geom name="tube_floor" class="env" type="box" size="0.625 0.2 0.0222295" pos="0.775 0 0.0222295"/>
    <geom name="tube_wall_left" class="env" type="box" size="0.5 0.015 0.19" pos="0.9 0.165 0.234459"
          rgba="0.62 0.47 0.30 0.35"/>
    <geom name="tube_wall_right" class="env" type="box" size="0.5 0.015 0.19" pos="0.9 -0.165 0.234459"
          rgba="0.62 0.47 0.30 0.35"/>
    <geom name="tube_ceiling" class="env" type="box" size="0.5 0.18 0.015" pos="0.9 0 0.409459"
          rgba="0.55 0.42 0.28 0.35"/>
    <!-- Step: raised floor inside the tube, x in [0.62, 0.775], 0.08 m high. -->
    <geom name="tube_step" class="env" type="box" size="0.0775 0.15 0.04" pos="0.6975 0 0.084459"
          rgba="0.5 0.36 0.22 1"/>
  </worldbody>

  <keyframe>
    <!-- start: yaw 0.5 (arm plane turned away from the tube axis), upper arm upright, forearm
         tilted forward, wrist pointing down.
         goal: yaw 0; joint2 = pi/2 lays the upper arm on the floor; joint5/6 = -/+0.420156 lift
         the forearm onto the step (asin(0.08/0.196125)); joint7/8 = +/-0.822628 bring the wrist
         back down to the floor (asin(0.08/0.10915)). -->
    <key name="start" qpos="0.5 0 0 0 0.6 0.2 1.2 0.8 0" qvel="0 0 0 0 0 0 0 0 0"/>
    <key name="goal" qpos="0 1.5707963 0 0 -0.4201563 0.4201563 0.8226282 -0.8226282 0"
         qvel="0 0 0 0 0 0 0 0 0"/>
  </keyframe>

  <custom>
    <numeric name="insat_velocity_limit" data="1.5708 1.5708 1.5708 1.5708 1.5708 1.5708 1.5708 1.5708 1.5708"/>
    <numeric name="insat_acceleration_limit" data="10 10 10 10 10 10 10 10 10"/>
    <text name="insat_contact_surfaces" data="tube_floor tube_step tube_wall_left tube_wall_right"/>
  </custom>
</mujoco>
