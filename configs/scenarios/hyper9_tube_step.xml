<!-- Scenario (b) of the INSAT paper: a contrived hyper-redundant (9-DoF) UR5-like arm enters a
     rectangular tube and crawls over a step inside it.

     The arm starts upright-folded, turned 90 deg away from the tube (yaw joint1 = pi/2). The tube
     runs along +x from x = 0.20 to 1.40 m: floor slab (top z = 0.044459), side walls (inner faces
     y = +-0.15), ceiling (underside z = 0.344459: 0.30 m clear height), and a step (raised floor
     x in [0.62, 0.775], 0.08 m high) inside. Goal: the arm lies inside the tube, upper arm on the
     tube floor, forearm climbing onto the step, wrist back down on the floor beyond the step.
     Stretched out like this the arm cannot hold itself in free space (joint2..joint5 exceed their
     limits); it rests on the floor and the step. No payload.
     Tube floor, step and walls are contact surfaces; the ceiling and the ground are obstacles.
     Surfaces sit 0.3 mm into the goal configuration's capsules (contact dist -0.0003 m). -->
<mujoco model="hyper9_tube_step">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="Euler" gravity="0 0 -9.81"/>

  <visual>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.5 0.5 0.5"/>
  </visual>

  <default>
    <default class="env">
      <geom contype="0" conaffinity="1" condim="3" friction="0.6 0.005 0.0001" rgba="0.62 0.47 0.30 1"/>
    </default>
  </default>

  <include file="../robots/hyper9.xml"/>

  <worldbody>
    <light name="key_light" pos="0.5 -2 3" dir="-0.2 0.6 -0.8" diffuse="0.8 0.8 0.8" directional="true"/>
    <geom name="ground" class="env" type="plane" size="3 3 0.05" pos="0 0 0" rgba="0.8 0.8 0.8 1"/>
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
    <!-- start: yaw pi/2 (arm plane facing +y, away from the tube), upper arm upright, forearm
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
