<!-- gen3: Kinova Gen3 7-DoF arm without gripper (INSAT paper scenarios (c), (d)).

     Kinematics and inertials from Kinova's public URDF (ros_kortex, gen3 7dof): each <body> below
     is a URDF link, its pos/euler the URDF joint origin (xyz, rpy; URDF rpy = fixed-axis X-Y-Z =
     MuJoCo eulerseq "XYZ"), every joint axis "0 0 1" of the child link. Zero configuration: a
     vertical column, end effector 1.187 m above the base.
     Include from a scenario file with <include file="../robots/gen3.xml"/>. The scenario must
     define the default class "payload" (geom type/size/pos/mass of the held object) BEFORE the
     include; the body "payload" (welded to end_effector_link) uses it. The end_effector_link
     z axis points out of the bracelet (tool direction).

     Units: m, kg, s, rad (compiler angle="radian"). Base at the world origin.
     Joint ranges: joint_1,3,5,7 continuous (+-6.2832 here), joint_2 +-2.2497, joint_4 +-2.5796,
     joint_6 +-2.0996. Torque limits (continuous): 39 N·m (joint_1..4), 9 N·m (joint_5..7).
     Velocity limits (in the scenarios): 1.3963 rad/s (joint_1..4), 1.2218 rad/s (joint_5..7).
     Joint damping 0.02 N·m·s/rad; armature (reflected actuator inertia) 0.05 kg·m² (joint_1..4),
     0.03 kg·m² (joint_5..7).
     Collision: capsules between the joint origins of each link (radius 0.05 big actuators,
     0.04 wrist), contype=1 conaffinity=0 (never collide with each other); environment geoms use
     contype=0 conaffinity=1. Friction 0.6. -->
<mujoco>
  <compiler angle="radian" autolimits="true" eulerseq="XYZ"/>
  <default>
    <default class="gen3">
      <joint type="hinge" axis="0 0 1" limited="true" damping="0.02" armature="0.05" frictionloss="0"/>
      <geom type="capsule" size="0.05" contype="1" conaffinity="0" condim="3" friction="0.6 0.005 0.0001"
            rgba="0.6 0.62 0.66 1"/>
      <motor gear="1" ctrllimited="true"/>
      <default class="gen3_wrist">
        <joint armature="0.03"/>
        <geom size="0.04" rgba="0.35 0.45 0.7 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base_link" pos="0 0 0">
      <inertial pos="-0.000648 -0.000166 0.084487" mass="1.697" diaginertia="0.004622 0.004495 0.002079"/>
      <geom name="base_link_geom" class="gen3" type="box" size="0.05 0.05 0.075" pos="0 0 0.075"
            rgba="0.25 0.25 0.3 1"/>
      <body name="shoulder_link" pos="0 0 0.15643" euler="3.1416 0 0">
        <inertial pos="-2.3e-05 -0.010364 -0.07336" mass="1.3773" diaginertia="0.00457 0.004831 0.001409"/>
        <joint name="joint_1" class="gen3" range="-6.2832 6.2832"/>
        <geom name="shoulder_link_geom" class="gen3" fromto="0 0 -0.01 0 0.005375 -0.12838"/>
        <body name="half_arm_1_link" pos="0 0.005375 -0.12838" euler="1.5708 0 0">
          <inertial pos="-4.4e-05 -0.09958 -0.013278" mass="1.1636" diaginertia="0.011088 0.001072 0.011255"/>
          <joint name="joint_2" class="gen3" range="-2.2497 2.2497"/>
          <geom name="half_arm_1_link_geom" class="gen3" fromto="0 0 0 0 -0.21038 -0.006375"/>
          <body name="half_arm_2_link" pos="0 -0.21038 -0.006375" euler="-1.5708 0 0">
            <inertial pos="-4.4e-05 -0.006641 -0.117892" mass="1.1636" diaginertia="0.010932 0.011127 0.001043"/>
            <joint name="joint_3" class="gen3" range="-6.2832 6.2832"/>
            <geom name="half_arm_2_link_geom" class="gen3" fromto="0 0 0 0 0.006375 -0.21038"/>
            <body name="forearm_link" pos="0 0.006375 -0.21038" euler="1.5708 0 0">
              <inertial pos="-1.8e-05 -0.075478 -0.015006" mass="0.9302" diaginertia="0.008147 0.000631 0.008316"/>
              <joint name="joint_4" class="gen3" range="-2.5796 2.5796"/>
              <geom name="forearm_link_geom" class="gen3" size="0.045" fromto="0 0 0 0 -0.20843 -0.006375"/>
              <body name="spherical_wrist_1_link" pos="0 -0.20843 -0.006375" euler="-1.5708 0 0">
                <inertial pos="1e-06 -0.009432 -0.063883" mass="0.6781" diaginertia="0.001596 0.001607 0.000399"/>
                <joint name="joint_5" class="gen3_wrist" range="-6.2832 6.2832"/>
                <geom name="spherical_wrist_1_link_geom" class="gen3_wrist" fromto="0 0 0 0 0.00017505 -0.10593"/>
                <body name="spherical_wrist_2_link" pos="0 0.00017505 -0.10593" euler="1.5708 0 0">
                  <inertial pos="1e-06 -0.045483 -0.00965" mass="0.6781" diaginertia="0.001641 0.00041 0.001641"/>
                  <joint name="joint_6" class="gen3_wrist" range="-2.0996 2.0996"/>
                  <geom name="spherical_wrist_2_link_geom" class="gen3_wrist" fromto="0 0 0 0 -0.10593 -0.00017505"/>
                  <body name="bracelet_link" pos="0 -0.10593 -0.00017505" euler="-1.5708 0 0">
                    <inertial pos="-9.3e-05 0.000132 -0.022905" mass="0.5006" diaginertia="0.000214 0.000223 0.00024"/>
                    <joint name="joint_7" class="gen3_wrist" range="-6.2832 6.2832"/>
                    <geom name="bracelet_link_geom" class="gen3_wrist" fromto="0 0 0 0 0 -0.05"/>
                    <body name="end_effector_link" pos="0 0 -0.061525" euler="3.14159265 0 0">
                      <site name="end_effector" pos="0 0 0" size="0.01" rgba="1 1 0 1"/>
                      <body name="payload" pos="0 0 0">
                        <geom name="payload_geom" class="payload" contype="1" conaffinity="0" condim="3"
                              friction="0.6 0.005 0.0001" rgba="0.85 0.15 0.1 1"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="joint_1_motor" class="gen3" joint="joint_1" ctrlrange="-39 39"/>
    <motor name="joint_2_motor" class="gen3" joint="joint_2" ctrlrange="-39 39"/>
    <motor name="joint_3_motor" class="gen3" joint="joint_3" ctrlrange="-39 39"/>
    <motor name="joint_4_motor" class="gen3" joint="joint_4" ctrlrange="-39 39"/>
    <motor name="joint_5_motor" class="gen3" joint="joint_5" ctrlrange="-9 9"/>
    <motor name="joint_6_motor" class="gen3" joint="joint_6" ctrlrange="-9 9"/>
    <motor name="joint_7_motor" class="gen3" joint="joint_7" ctrlrange="-9 9"/>
  </actuator>
</mujoco>
