<!-- Test model: torque-limited pendulum. 1 kg at l = 0.5 m (m g l = 4.905 N·m), torque limit 1.5 N·m:
     it cannot lift itself statically past ~18° and must pump energy to swing up. q = 0 hangs down. -->
<mujoco model="pendulum">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="Euler"/>
  <worldbody>
    <body name="link" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0" range="-4.5 4.5" limited="true"/>
      <inertial pos="0 0 -0.5" mass="1" diaginertia="0.001 0.001 0.001"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02" mass="0" contype="1" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="hinge_motor" joint="hinge" gear="1" ctrllimited="true" ctrlrange="-1.5 1.5"/>
  </actuator>
  <custom>
    <numeric name="insat_velocity_limit" data="12"/>
    <numeric name="insat_acceleration_limit" data="60"/>
    <text name="insat_contact_surfaces" data=" "/>
  </custom>
  <keyframe>
    <key name="start" qpos="0" qvel="0"/>
    <key name="goal" qpos="3.14159265358979" qvel="0"/>
  </keyframe>
</mujoco>
