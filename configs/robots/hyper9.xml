<!-- hyper9: a contrived hyper-redundant UR5-like arm, 9 DoF (INSAT paper scenario (b)).

     Include from a scenario file with <include file="../robots/hyper9.xml"/>. No payload body
     (the tube scenario carries none); the tool tip is the site "end_effector".

     Units: m, kg, s, rad (compiler angle="radian"). Base on the ground at the origin.
     joint1: base yaw (axis z). joint2..joint9: pitch (axis "0 1 0" of the yawed frame). With all
     joints at 0 the arm stands straight up; a positive pitch tilts the rest of the chain towards
     +x (for joint1 = 0).
     UR5 dimensions split among the extra joints (each link is a capsule of radius 0.045 m along
     its body's +z, joint at its lower end):
       shoulder (yaw body)  d1 = 0.089159        3.7 kg
       upper arm a2 = 0.425 split in 3 links (joint2, joint3, joint4): 0.141667 m, 2.797667 kg each
       forearm  a3 = 0.39225 split in 2 links (joint5, joint6): 0.196125 m, 1.1375 kg each
       wrist1 d4 = 0.10915 (joint7) 1.219 kg; wrist2 d5 = 0.09465 (joint8) 1.219 kg;
       wrist3 d6 = 0.0823 (joint9) 0.1879 kg. Base 3.7 kg (static).
     Link inertias: those of the capsule (uniform density) with the stated mass.
     Torque limits (N·m), well below UR5's 150/150/150/28/28/28:
       joint1 40, joint2 35, joint3 30, joint4 25, joint5 18, joint6 10, joint7..9 6.
     Joint ranges: joint1 +-pi, joint2..9 +-2.8. Joint damping 0.1 N·m·s/rad, armature 0.05 kg·m².
     Collision filter: robot geoms contype=1 conaffinity=0; environment contype=0 conaffinity=1.
     Friction 0.6. -->
<mujoco>
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="hyper9">
      <joint type="hinge" axis="0 1 0" limited="true" range="-2.8 2.8" damping="0.1" armature="0.05" frictionloss="0"/>
      <geom type="capsule" size="0.045" contype="1" conaffinity="0" condim="3"
            friction="0.6 0.005 0.0001" rgba="0.55 0.6 0.68 1"/>
      <motor gear="1" ctrllimited="true"/>
    </default>
  </default>

  <worldbody>
    <body name="hyper9_base" pos="0 0 0">
      <geom name="hyper9_base_geom" class="hyper9" type="box" size="0.07 0.07 0.015" pos="0 0 0.015"
            mass="3.7" rgba="0.25 0.25 0.3 1"/>
      <body name="shoulder" pos="0 0 0">
        <joint name="joint1" class="hyper9" axis="0 0 1" range="-3.1416 3.1416"/>
        <geom name="shoulder_geom" class="hyper9" fromto="0 0 0.065 0 0 0.089159" size="0.06" mass="3.7"
              rgba="0.35 0.45 0.7 1"/>
        <body name="upper_arm_1" pos="0 0 0.089159">
          <joint name="joint2" class="hyper9"/>
          <geom name="upper_arm_1_geom" class="hyper9" fromto="0 0 0 0 0 0.141667" mass="2.797667"/>
          <body name="upper_arm_2" pos="0 0 0.141667">
            <joint name="joint3" class="hyper9"/>
            <geom name="upper_arm_2_geom" class="hyper9" fromto="0 0 0 0 0 0.141667" mass="2.797667"/>
            <body name="upper_arm_3" pos="0 0 0.141667">
              <joint name="joint4" class="hyper9"/>
              <geom name="upper_arm_3_geom" class="hyper9" fromto="0 0 0 0 0 0.141666" mass="2.797667"/>
              <body name="forearm_1" pos="0 0 0.141666">
                <joint name="joint5" class="hyper9"/>
                <geom name="forearm_1_geom" class="hyper9" fromto="0 0 0 0 0 0.196125" mass="1.1375"
                      rgba="0.35 0.45 0.7 1"/>
                <body name="forearm_2" pos="0 0 0.196125">
                  <joint name="joint6" class="hyper9"/>
                  <geom name="forearm_2_geom" class="hyper9" fromto="0 0 0 0 0 0.196125" mass="1.1375"
                        rgba="0.35 0.45 0.7 1"/>
                  <body name="wrist_1" pos="0 0 0.196125">
                    <joint name="joint7" class="hyper9"/>
                    <geom name="wrist_1_geom" class="hyper9" fromto="0 0 0 0 0 0.10915" mass="1.219"/>
                    <body name="wrist_2" pos="0 0 0.10915">
                      <joint name="joint8" class="hyper9"/>
                      <geom name="wrist_2_geom" class="hyper9" fromto="0 0 0 0 0 0.09465" mass="1.219"/>
                      <body name="wrist_3" pos="0 0 0.09465">
                        <joint name="joint9" class="hyper9"/>
                        <geom name="wrist_3_geom" class="hyper9" fromto="0 0 0 0 0 0.0823" mass="0.1879"
                              rgba="0.35 0.45 0.7 1"/>
                        <site name="end_effector" pos="0 0 0.0823" size="0.01" rgba="1 1 0 1"/>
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
    <motor name="joint1_motor" class="hyper9" joint="joint1" ctrlrange="-40 40"/>
    <motor name="joint2_motor" class="hyper9" joint="joint2" ctrlrange="-35 35"/>
    <motor name="joint3_motor" class="hyper9" joint="joint3" ctrlrange="-30 30"/>
    <motor name="joint4_motor" class="hyper9" joint="joint4" ctrlrange="-25 25"/>
    <motor name="joint5_motor" class="hyper9" joint="joint5" ctrlrange="-18 18"/>
    <motor name="joint6_motor" class="hyper9" joint="joint6" ctrlrange="-10 10"/>
    <motor name="joint7_motor" class="hyper9" joint="joint7" ctrlrange="-6 6"/>
    <motor name="joint8_motor" class="hyper9" joint="joint8" ctrlrange="-6 6"/>
    <motor name="joint9_motor" class="hyper9" joint="joint9" ctrlrange="-6 6"/>
  </actuator>
</mujoco>
