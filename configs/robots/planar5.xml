<!-- planar5: planar 5-link arm (INSAT paper scenario (a)).

     Include from a scenario file (configs/scenarios/*.xml) with <include file="../robots/planar5.xml"/>.
     The scenario must define the default class "payload" (geom type/size/pos/mass of the held
     object) BEFORE the include; the body "payload" below uses it.

     Units: m, kg, s, rad (compiler angle="radian"). All hinge axes are "0 1 0": the arm moves in the
     x-z plane, gravity -z. q = 0: every link hangs straight down; q_i > 0 rotates link i (and the
     links after it) towards -x, q_i < 0 towards +x. Each joint is at the top of its link; link i
     points along its body's -z.
     Base (joint1) fixed at (0, 0, 1.3) on a wall mount.
     Links: 5 capsules, length 0.22 m, radius 0.025 m, masses 0.5 0.45 0.4 0.35 0.3 kg (2.0 kg).
     Joint damping 0.01 N·m·s/rad, armature 0.01 kg·m², no friction loss.
     Torque limits (motor ctrlrange, N·m): 12 8 5 4 2.
     Collision filter: robot geoms contype=1 conaffinity=0 (never collide with each other);
     environment geoms use contype=0 conaffinity=1. Friction 0.6 (sliding). -->
<mujoco>
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="planar5">
      <joint type="hinge" axis="0 1 0" limited="true" damping="0.01" armature="0.01" frictionloss="0"/>
      <geom type="capsule" size="0.025" contype="1" conaffinity="0" condim="3"
            friction="0.6 0.005 0.0001" rgba="0.45 0.55 0.75 1"/>
      <motor gear="1" ctrllimited="true"/>
    </default>
  </default>

  <worldbody>
    <!-- Static wall mount (welded to the world: MuJoCo never collides it with world geoms). -->
    <body name="planar5_mount" pos="0 0 1.3">
      <geom name="planar5_mount_geom" class="planar5" type="box" size="0.04 0.03 0.04" pos="0 0.07 0"
            mass="1" rgba="0.3 0.3 0.35 1"/>
      <body name="link1" pos="0 0 0">
        <joint name="joint1" class="planar5" range="-2.8 2.8"/>
        <geom name="link1_geom" class="planar5" fromto="0 0 0 0 0 -0.22" mass="0.5"/>
        <body name="link2" pos="0 0 -0.22">
          <joint name="joint2" class="planar5" range="-2.6 2.6"/>
          <geom name="link2_geom" class="planar5" fromto="0 0 0 0 0 -0.22" mass="0.45"/>
          <body name="link3" pos="0 0 -0.22">
            <joint name="joint3" class="planar5" range="-2.6 2.6"/>
            <geom name="link3_geom" class="planar5" fromto="0 0 0 0 0 -0.22" mass="0.4"/>
            <body name="link4" pos="0 0 -0.22">
              <joint name="joint4" class="planar5" range="-2.6 2.6"/>
              <geom name="link4_geom" class="planar5" fromto="0 0 0 0 0 -0.22" mass="0.35"/>
              <body name="link5" pos="0 0 -0.22">
                <joint name="joint5" class="planar5" range="-2.6 2.6"/>
                <geom name="link5_geom" class="planar5" fromto="0 0 0 0 0 -0.22" mass="0.3"/>
                <!-- End effector: tip of link 5. The payload is welded here (no joint). -->
                <body name="planar5_tip" pos="0 0 -0.22">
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
  </worldbody>

  <actuator>
    <motor name="joint1_motor" class="planar5" joint="joint1" ctrlrange="-12 12"/>
    <motor name="joint2_motor" class="planar5" joint="joint2" ctrlrange="-8 8"/>
    <motor name="joint3_motor" class="planar5" joint="joint3" ctrlrange="-5 5"/>
    <motor name="joint4_motor" class="planar5" joint="joint4" ctrlrange="-4 4"/>
    <motor name="joint5_motor" class="planar5" joint="joint5" ctrlrange="-2 2"/>
  </actuator>
</mujoco>
