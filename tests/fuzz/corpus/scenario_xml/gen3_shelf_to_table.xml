<!-- Scenario (c) of the INSAT paper: Kinova Gen3 (7 DoF, torque limits 39/9 N·m) moves an
     overweight 4.7 kg payload (Kinova's continuous mid-range payload: 4 kg) out of a confined shelf
     and places it on a table.

     The robot stands on a pedestal (world z = 0 is the robot base; ground at z = -0.6). The payload,
     a 0.1 m cube held from above (tool pointing down), starts resting on the shelf board, 0.62 m in
     front of the robot: there joint_2 cannot hold it in free space (|G_2| = 46.7 > 39 N·m) but can
     with the board carrying it; without payload the arm alone needs only 18.1 N·m. The robot must
     slide the payload towards the shelf's open front (less lever arm), lift it out, swing it
     (joint_1 -pi/2) over to the table on its left (+y) and put it down on the table top 0.55 m
     from the base (again only holdable with the table's support: |G_2| = 42.1 N·m).
     Shelf compartment: board top z = 0.2503, underside of the upper board z = 0.66 (0.41 m clear),
     side walls y = +-0.25, back x = 0.86, open front x = 0.40.
     Table top z = 0.1003, x in [-0.30, 0.35], y in [0.35, 0.85].
     Contact surfaces: shelf board, shelf side walls, table top. Keyframe contacts: payload bottom
     0.3 mm into the board / table top (MuJoCo reports box-box dist -0.00015 m). -->
<mujoco model="gen3_shelf_to_table">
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
    <!-- The payload: a 0.1 m cube, 4.7 kg, its centre 0.05 m out along the end-effector z axis. -->
    <default class="payload">
      <geom type="box" size="0.05 0.05 0.05" pos="0 0 0.05" mass="4.7"/>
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

    <!-- Shelf unit in front of the robot (+x). -->
    <geom name="shelf_board" class="env" type="box" size="0.23 0.25 0.01" pos="0.63 0 0.2403"/>
    <geom name="shelf_top" class="env" type="box" size="0.24 0.27 0.01" pos="0.64 0 0.67"/>
    <geom name="shelf_side_left" class="env" type="box" size="0.24 0.01 0.64" pos="0.64 0.26 0.04"/>
    <geom name="shelf_side_right" class="env" type="box" size="0.24 0.01 0.64" pos="0.64 -0.26 0.04"/>
    <geom name="shelf_back" class="env" type="box" size="0.01 0.25 0.64" pos="0.87 0 0.04"/>

    <!-- Table on the robot's left (+y). -->
    <geom name="table_top" class="env" type="box" size="0.325 0.25 0.015" pos="0.025 0.6 0.0853"/>
    <geom name="table_leg_1" class="env" type="box" size="0.02 0.02 0.3427" pos="-0.28 0.38 -0.2573"/>
    <geom name="table_leg_2" class="env" type="box" size="0.02 0.02 0.3427" pos="0.33 0.38 -0.2573"/>
    <geom name="table_leg_3" class="env" type="box" size="0.02 0.02 0.3427" pos="-0.28 0.82 -0.2573"/>
    <geom name="table_leg_4" class="env" type="box" size="0.02 0.02 0.3427" pos="0.33 0.82 -0.2573"/>
  </worldbody>

  <keyframe>
    <!-- start: payload centre (0.62, -0.02485, 0.30) resting on the shelf board, tool down.
         goal:  payload centre (0.02485, 0.55, 0.15) resting on the table top, tool down. -->
    <key name="start" qpos="0 0.828108 0 0.908552 0 1.404932 0" qvel="0 0 0 0 0 0 0"/>
    <key name="goal" qpos="-1.5707963 0.826455 0 1.443935 0 0.871210 0" qvel="0 0 0 0 0 0 0"/>
  </keyframe>

  <custom>
    <numeric name="insat_velocity_limit" data="1.3963 1.3963 1.3963 1.3963 1.2218 1.2218 1.2218"/>
    <numeric name="insat_acceleration_limit" data="5 5 5 5 8 8 8"/>
    <text name="insat_contact_surfaces" data="shelf_board shelf_side_left shelf_side_right table_top"/>
    <text name="insat_payload_body" data="payload"/>
  </custom>
</mujoco>
