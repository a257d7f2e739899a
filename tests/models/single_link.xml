<!-- Test model: one link of mass m = 2 kg whose centre of mass is l = 0.5 m from a horizontal hinge.
     q = 0 holds the link horizontal; the hinge axis is -y so that q > 0 lifts it (G(q) = m g l cos q). -->
<mujoco model="single_link">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="Euler"/>
  <worldbody>
    <body name="link" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 -1 0" range="-3 3" limited="true"/>
      <inertial pos="0.5 0 0" mass="2" diaginertia="0.001 0.001 0.001"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0.5 0 0" size="0.02" mass="0" contype="1" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="hinge_motor" joint="hinge" gear="1" ctrllimited="true" ctrlrange="-20 20"/>
  </actuator>
  <custom>
    <numeric name="insat_velocity_limit" data="3"/>
    <numeric name="insat_acceleration_limit" data="20"/>
    <text name="insat_contact_surfaces" data=" "/>
  </custom>
  <keyframe>
    <key name="start" qpos="0" qvel="0"/>
    <key name="goal" qpos="1" qvel="0"/>
  </keyframe>
</mujoco>
