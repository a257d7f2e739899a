<!-- Scenario (d) of the INSAT paper (its real-robot experiment, Fig. 7 / Table I): Kinova Gen3
     carries a 2.5 kg payload from a shelf in cabinet A to the proximal (front) end of the shelf in
     the adjacent cabinet B, and may brace on the shelf boards and cabinet walls on the way. The
     same start, goal, robot and payload without cabinets: gen3_cabinets_freespace.xml (the paper's
     free-space comparison: bracing must measurably reduce the executed joint torques).

     The robot stands on a pedestal (world z = 0 is the robot base; ground at z = -0.6). Two open
     cabinets side by side in front of it, fronts at x = 0.40, backs at x = 0.85:
       cabinet A (robot's left, y in [0.04, 0.50] inside), cabinet B (right, y in [-0.50, -0.04]),
       the two inner side walls form a 0.08 m thick divider at y in [-0.04, 0.04];
       shelf boards top z = 0.2003, tops' underside z = 0.62.
     The payload (0.1 m cube, 2.5 kg) is held from above (tool pointing down).
     start: payload centre (0.60, 0.25, 0.25) on shelf A, 0.65 m from the base axis;
     goal:  payload centre (0.48, -0.22, 0.25) on shelf B at its front end.
     Both are statically feasible even without the boards (|G_2| = 35.2 and 28.2 of 39 N·m), so the
     free-space twin is solvable; bracing lowers the torques (joint_2 most).
     Keyframe contacts: payload bottom 0.3 mm into the board (MuJoCo reports box-box dist -0.00015 m).
     Contact surfaces: both shelf boards and the four cabinet side walls. -->
<mujoco model="gen3_cabinets">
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
    <!-- The payload: a 0.1 m cube, 2.5 kg, its centre 0.05 m out along the end-effector z axis. -->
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

    <!-- Cabinet A (+y). -->
    <geom name="cab_a_shelf" class="env" type="box" size="0.225 0.23 0.01" pos="0.625 0.27 0.1903"/>
    <geom name="cab_a_top" class="env" type="box" size="0.235 0.25 0.01" pos="0.635 0.27 0.63"/>
    <geom name="cab_a_wall_inner" class="env" type="box" size="0.235 0.01 0.62" pos="0.635 0.03 0.02"/>
    <geom name="cab_a_wall_outer" class="env" type="box" size="0.235 0.01 0.62" pos="0.635 0.51 0.02"/>
    <geom name="cab_a_back" class="env" type="box" size="0.01 0.25 0.62" pos="0.86 0.27 0.02"/>
    <!-- Cabinet B (-y). -->
    <geom name="cab_b_shelf" class="env" type="box" size="0.225 0.23 0.01" pos="0.625 -0.27 0.1903"
          rgba="0.55 0.40 0.26 1"/>
    <geom name="cab_b_top" class="env" type="box" size="0.235 0.25 0.01" pos="0.635 -0.27 0.63"
          rgba="0.55 0.40 0.26 1"/>
    <geom name="cab_b_wall_inner" class="env" type="box" size="0.235 0.01 0.62" pos="0.635 -0.03 0.02"
          rgba="0.55 0.40 0.26 1"/>
    <geom name="cab_b_wall_outer" class="env" type="box" size="0.235 0.01 0.62" pos="0.635 -0.51 0.02"
          rgba="0.55 0.40 0.26 1"/>
    <geom name="cab_b_back" class="env" type="box" size="0.01 0.25 0.62" pos="0.86 -0.27 0.02"
          rgba="0.55 0.40 0.26 1"/>
  </worldbody>

  <keyframe>
    <key name="start" qpos="-0.433030 0.947167 0 0.825645 0 1.368781 -0.433030" qvel="0 0 0 0 0 0 0"/>
    <key name="goal" qpos="0.382684 0.645377 0 1.435505 0 1.060710 0.382684" qvel="0 0 0 0 0 0 0"/>
  </keyframe>

  <custom>
    <numeric name="insat_velocity_limit" data="1.3963 1.3963 1.3963 1.3963 1.2218 1.2218 1.2218"/>
    <numeric name="insat_acceleration_limit" data="5 5 5 5 8 8 8"/>
    <text name="insat_contact_surfaces"
          data="cab_a_shelf cab_b_shelf cab_a_wall_inner cab_a_wall_outer cab_b_wall_inner cab_b_wall_outer"/>
    <text name="insat_payload_body" data="payload"/>
  </custom>
</mujoco>
