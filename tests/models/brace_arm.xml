<!-- Test model for bracing: a planar two-link arm with a 1 kg payload at its tip above an inclined
     board. Stretched out at the goal (shoulder 0.75 rad above the horizontal) it needs 9.3 N·m at the
     shoulder in free space, more than its 8 N·m limit; lying on the board, which is parallel to the arm
     there, it needs much less. The start (1.1 rad) is holdable in free space (5.7 N·m); the arm can be
     held down to ~0.89 rad, and the last 0.14 rad need the board's support.
     Acceleration limit 100 rad/s²: landing on the board under MuJoCo's default contact stiffness
     takes ~87 rad/s² (interval average) even for a slow computed-torque descent, so a lower limit
     would make the task infeasible for any controller, not just hard for the optimizer
     (scripts/bench-horizons runs that computed-torque reference descent). -->
<mujoco model="brace_arm">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="Euler"/>
  <default>
    <geom contype="1" conaffinity="0" friction="0.7 0.005 0.0001"/>
  </default>
  <worldbody>
    <light pos="0 -2 3" dir="0 1 -1"/>
    <geom name="board" type="box" pos="0.45821 0 1.05170" euler="0 -0.75 0" size="0.175 0.2 0.025"
          contype="2" conaffinity="1" rgba="0.6 0.45 0.3 1"/>
    <body name="link1" pos="0 0 0.7">
      <joint name="shoulder" type="hinge" axis="0 -1 0" range="-2.5 2.5" limited="true"/>
      <geom name="link1_geom" type="capsule" fromto="0 0 0 0.35 0 0" size="0.03" mass="1"/>
      <body name="link2" pos="0.35 0 0">
        <joint name="elbow" type="hinge" axis="0 -1 0" range="-2.5 2.5" limited="true"/>
        <geom name="link2_geom" type="capsule" fromto="0 0 0 0.35 0 0" size="0.03" mass="0.8"/>
        <body name="payload" pos="0.35 0 0">
          <geom name="payload_geom" type="box" size="0.03 0.03 0.03" mass="1"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_motor" joint="shoulder" gear="1" ctrllimited="true" ctrlrange="-8 8"/>
    <motor name="elbow_motor" joint="elbow" gear="1" ctrllimited="true" ctrlrange="-6 6"/>
  </actuator>
  <custom>
    <numeric name="insat_velocity_limit" data="3 3"/>
    <numeric name="insat_acceleration_limit" data="100 100"/>
    <text name="insat_contact_surfaces" data="board"/>
    <text name="insat_payload_body" data="payload"/>
  </custom>
  <keyframe>
    <key name="start" qpos="1.1 0" qvel="0 0"/>
    <key name="goal" qpos="0.75 0" qvel="0 0"/>
  </keyframe>
</mujoco>
