<!--
  Mitsubishi PA10-7C, 7-DOF, as capsules: the one model read by pinocchio (kinematics for the
  controller) and by MuJoCo (physics). Base frame = MuJoCo world frame, base at the origin, z up.

  Figures (OpenRAVE pa10 / Magiks DH: alpha -90 90 -90 90 -90 90 0 deg,
  d = 0.315 0 0.45 0 0.50 0 0.08 m, a = 0):
    base to shoulder 0.315, shoulder to elbow 0.45, elbow to wrist 0.50, wrist to flange 0.08;
    tool: 0.15 m beyond the flange along flange z, site "tcp" (the grasp centre);
    tool z = flange z, pointing away from the wrist: the approach axis.
  At q = 0 the arm stands straight up (a singular configuration); the TCP is at z = 1.495.
  Joint axes: S1 z, S2 y, S3 z, E1 y, E2 z, W1 y, W2 z (positive S2 / E1 / W1 lean toward +x).
  S3, E2 and W2 sit partway along their links (where the real arm has them); only the axis
  line matters kinematically, so the DH figures above hold exactly.
  Joint limits (deg, symmetric): S1 177, S2 94, S3 174, E1 137, E2 255, W1 165, W2 255.
  Joint speed limits (rad/s): S1, S2 1; S3, E1 2; E2, W1, W2 2 pi (custom numeric "qd_max",
  also the ctrlrange of the velocity actuators a1..a7).
  Masses (27.5 kg moving; the real arm is about 35 kg) and inertias are round figures for a
  plausible simulation, not identified values.

  Attachments: tools, the wrist force/torque body, gripper and camera attach at site
  "flange" (e.g. MjSpec site.attach_body). Keep every site on a jointed body: pinocchio 4.1.0's
  MJCF loader drops an offset when a site sits two jointless bodies deep.

  Actuation: the PA10's own servo is velocity controlled, so a1..a7 are MuJoCo velocity
  actuators (ctrl = commanded joint velocity; torque limits 232 / 100 / 15 Nm, roughly the
  published shoulder, elbow and wrist drive torques; measured at home: a velocity step
  settles in about 20 ms, steady error about 0.5 % from the joint damping). Arm bodies carry gravcomp="1": the real servo
  holds the arm against gravity, and without it a velocity servo would droop under load.
  Armature is the motor inertia seen through the harmonic drives; damping is joint friction.
-->
<mujoco model="pa10">
  <compiler angle="degree" autolimits="true"/>
  <option integrator="implicitfast" timestep="0.001"/>

  <custom>
    <!-- Robot parameters read by matrol.robots.model.RobotModel. -->
    <numeric name="qd_max" data="1 1 2 2 6.283185307179586 6.283185307179586 6.283185307179586"/>
    <!-- Cartesian limits: 100 % of SPEED / ACC (m/s, rad/s, m/s^2, rad/s^2, m/s^3). -->
    <numeric name="v_max" data="1.0"/>
    <numeric name="w_max" data="2.0"/>
    <numeric name="a_max" data="2.0"/>
    <numeric name="alpha_max" data="4.0"/>
    <numeric name="j_max" data="20.0"/>
  </custom>

  <default>
    <default class="pa10">
      <joint type="hinge" limited="true" damping="2" armature="0.1"/>
      <geom type="capsule" contype="1" conaffinity="1" density="0" rgba="0.85 0.85 0.82 1"/>
      <default class="shoulder">
        <joint armature="0.5" damping="5"/>
      </default>
      <default class="wrist">
        <joint armature="0.02" damping="0.5"/>
      </default>
      <default class="joint_blue">
        <geom rgba="0.2 0.35 0.75 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="pa10">
      <geom name="base" type="cylinder" size="0.1 0.04" pos="0 0 0.04"/>
      <body name="link1" gravcomp="1">
        <joint name="S1" axis="0 0 1" range="-177 177" class="shoulder"/>
        <inertial pos="0 0 0.1575" mass="8" diaginertia="0.079 0.079 0.0256"/>
        <geom name="link1" size="0.08" fromto="0 0 0.08 0 0 0.315"/>
        <body name="link2" pos="0 0 0.315" gravcomp="1">
          <joint name="S2" axis="0 1 0" range="-94 94" class="shoulder"/>
          <inertial pos="0 0 0.1" mass="7" diaginertia="0.0319 0.0319 0.0172"/>
          <geom name="shoulder" class="joint_blue" size="0.075 0.06" quat="1 1 0 0"/>
          <geom name="link2" size="0.07" fromto="0 0 0 0 0 0.2"/>
          <body name="link3" pos="0 0 0.2" gravcomp="1">
            <joint name="S3" axis="0 0 1" range="-174 174"/>
            <inertial pos="0 0 0.125" mass="4.5" diaginertia="0.0282 0.0282 0.0095"/>
            <geom name="link3" size="0.065" fromto="0 0 0 0 0 0.25"/>
            <body name="link4" pos="0 0 0.25" gravcomp="1">
              <joint name="E1" axis="0 1 0" range="-137 137"/>
              <inertial pos="0 0 0.125" mass="3.5" diaginertia="0.0214 0.0214 0.0063"/>
              <geom name="elbow" class="joint_blue" size="0.065 0.055" quat="1 1 0 0"/>
              <geom name="link4" size="0.06" fromto="0 0 0 0 0 0.25"/>
              <body name="link5" pos="0 0 0.25" gravcomp="1">
                <joint name="E2" axis="0 0 1" range="-255 255" class="wrist"/>
                <inertial pos="0 0 0.125" mass="2.5" diaginertia="0.0149 0.0149 0.0038"/>
                <geom name="link5" size="0.055" fromto="0 0 0 0 0 0.25"/>
                <body name="link6" pos="0 0 0.25" gravcomp="1">
                  <joint name="W1" axis="0 1 0" range="-165 165" class="wrist"/>
                  <inertial pos="0 0 0.02" mass="1.5" diaginertia="0.0019 0.0019 0.0019"/>
                  <geom name="wrist" class="joint_blue" size="0.05 0.045" quat="1 1 0 0"/>
                  <body name="link7" pos="0 0 0.04" gravcomp="1">
                    <joint name="W2" axis="0 0 1" range="-255 255" class="wrist"/>
                    <inertial pos="0 0 0.02" mass="0.5" diaginertia="0.0005 0.0005 0.0005"/>
                    <geom name="flange" type="cylinder" size="0.045 0.02" pos="0 0 0.02"/>
                    <site name="flange" pos="0 0 0.04"/>
                    <site name="tcp" pos="0 0 0.19" size="0.01" rgba="1 0.3 0.1 0.6"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- The base is welded to the world, so MuJoCo's parent-child filter does not cover it;
         the wrist capsules overlap at W1 bends the real wrist clears. -->
    <exclude body1="base" body2="link1"/>
    <exclude body1="link5" body2="link7"/>
  </contact>

  <actuator>
    <velocity name="a1" joint="S1" kv="2000" ctrlrange="-1 1" forcerange="-232 232"/>
    <velocity name="a2" joint="S2" kv="2000" ctrlrange="-1 1" forcerange="-232 232"/>
    <velocity name="a3" joint="S3" kv="800" ctrlrange="-2 2" forcerange="-100 100"/>
    <velocity name="a4" joint="E1" kv="800" ctrlrange="-2 2" forcerange="-100 100"/>
    <velocity name="a5" joint="E2" kv="100" ctrlrange="-6.283185307179586 6.283185307179586"
      forcerange="-15 15"/>
    <velocity name="a6" joint="W1" kv="100" ctrlrange="-6.283185307179586 6.283185307179586"
      forcerange="-15 15"/>
    <velocity name="a7" joint="W2" kv="100" ctrlrange="-6.283185307179586 6.283185307179586"
      forcerange="-15 15"/>
  </actuator>

  <keyframe>
    <!-- home, where every backend and scene starts: tool straight up, TCP at [0.1 0 1.2],
         the elbow toward +x as at the listing's FRAME 1 (docs/conventions.md). -->
    <key name="home" qpos="0 1.006053 0 -1.600745 0 0.594692 0" ctrl="0 0 0 0 0 0 0"/>
    <!-- bench: elbow up, tool forward (+x) and down, TCP at [0.5745 0 0.7122]: the start
         of tool-down work on a low table, which a program asks for (docs/conventions.md). -->
    <key name="bench" qpos="0 -0.1 0 1.4 0 1.2 0" ctrl="0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
