<!--
  KUKA LBR iiwa 14 R820 for ghc_gym, written for this project with primitive geometry.

  Kinematics (public facts): every joint rotates about its local z axis. Joint frame origins in
  the parent frame, with URDF-style fixed-axis rpy (R = Rz(yaw) Ry(pitch) Rx(roll)) converted by
  hand to MuJoCo quaternions (w x y z):
    J1: z 0.1575 (in the base/world frame), rpy 0          -> no rotation
    J2: z 0.2025, rpy (pi/2, 0, pi)                        -> quat 0 0 0.7071 0.7071
    J3: y 0.2045, rpy (pi/2, 0, pi)                        -> quat 0 0 0.7071 0.7071
    J4: z 0.2155, rpy (pi/2, 0, 0)                         -> quat 0.7071 0.7071 0 0
    J5: y 0.1845, rpy (-pi/2, pi, 0)                       -> quat 0 0 0.7071 0.7071
        (Ry(pi) Rx(-pi/2) = Rz(pi) Rx(pi/2): the same rotation as J2's)
    J6: z 0.2155, rpy (pi/2, 0, 0)                         -> quat 0.7071 0.7071 0 0
    J7: y 0.081,  rpy (-pi/2, pi, 0)                       -> quat 0 0 0.7071 0.7071
    flange: +z 0.045 in link 7's frame.
  In the zero pose the arm is straight up: J2 0.36 m above the base plate, J4 0.42 m above J2,
  J6 0.40 m above J4, the flange 0.126 m above J6 (the published segment lengths). Joint axes in
  the world at the zero pose: J1 +z, J2 +y, J3 +z, J4 -y, J5 +z, J6 +y, J7 +z.

  Inertials (published values, link frame at each joint, COM in the link frame; the published
  Ixx, Iyy, Izz are taken as the principal moments about the COM with principal axes along the
  link frame's axes, i.e. zero products of inertia):
    link 1: mass 5.76, COM (0, -0.03, 0.12),       0.0333 0.033  0.0123
    link 2: 6.35,      (0.0003, 0.059, 0.042),     0.0305 0.0304 0.011
    link 3: 3.5,       (0, 0.03, 0.13),            0.025  0.0238 0.0076
    link 4: 3.5,       (0, 0.067, 0.034),          0.017  0.0164 0.006
    link 5: 3.5,       (0.0001, 0.021, 0.076),     0.01   0.0087 0.00449
    link 6: 1.8,       (0, 0.0006, 0.0004),        0.0049 0.0047 0.0036
    link 7: 1.2,       (0, 0, 0.02),               0.001  0.001  0.001
  All satisfy the triangle inequality; nothing had to be derived. The base (5.0 kg, COM
  (-0.1, 0, 0.07)) is fixed and merged into the world (visual geom only). A massless tool
  (0.05 m, as on the LWR) is mounted on the flange; site "ee" is its tip, the only geom that makes
  contact ("tool_tip").

  Limits (datasheet): position +-170/120/170/120/170/120/175 deg, velocity
  85/85/100/75/130/135/135 deg/s (kept in ghc_gym.robots), torque 320/320/176/176/110/40/40 N m
  (actuator ctrlrange). No joint friction, damping or armature.
-->
<mujoco model="kuka_iiwa14">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="Euler"/>
  <default>
    <joint limited="true" damping="0" armature="0" frictionloss="0"/>
    <geom contype="0" conaffinity="0" rgba="0.96 0.45 0.05 1"/>
    <motor ctrllimited="true" gear="1"/>
    <site size="0.01" rgba="0.1 0.8 0.1 1"/>
  </default>
  <worldbody>
    <geom name="base" type="cylinder" pos="0 0 0.07875" size="0.09 0.07875" rgba="0.3 0.3 0.3 1"/>
    <body name="link1" pos="0 0 0.1575">
      <inertial pos="0 -0.03 0.12" mass="5.76" diaginertia="0.0333 0.033 0.0123" quat="1 0 0 0"/>
      <joint name="joint1" type="hinge" axis="0 0 1" range="-2.96706 2.96706"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.2025" size="0.07"/>
      <body name="link2" pos="0 0 0.2025" quat="0 0 0.7071067811865476 0.7071067811865476">
        <inertial pos="0.0003 0.059 0.042" mass="6.35" diaginertia="0.0305 0.0304 0.011" quat="1 0 0 0"/>
        <joint name="joint2" type="hinge" axis="0 0 1" range="-2.09440 2.09440"/>
        <geom type="capsule" fromto="0 0 0 0 0.2045 0" size="0.07"/>
        <body name="link3" pos="0 0.2045 0" quat="0 0 0.7071067811865476 0.7071067811865476">
          <inertial pos="0 0.03 0.13" mass="3.5" diaginertia="0.025 0.0238 0.0076" quat="1 0 0 0"/>
          <joint name="joint3" type="hinge" axis="0 0 1" range="-2.96706 2.96706"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.2155" size="0.065"/>
          <body name="link4" pos="0 0 0.2155" quat="0.7071067811865476 0.7071067811865476 0 0">
            <inertial pos="0 0.067 0.034" mass="3.5" diaginertia="0.017 0.0164 0.006" quat="1 0 0 0"/>
            <joint name="joint4" type="hinge" axis="0 0 1" range="-2.09440 2.09440"/>
            <site name="elbow" pos="0 0 0"/>
            <geom type="capsule" fromto="0 0 0 0 0.1845 0" size="0.065"/>
            <body name="link5" pos="0 0.1845 0" quat="0 0 0.7071067811865476 0.7071067811865476">
              <inertial pos="0.0001 0.021 0.076" mass="3.5" diaginertia="0.01 0.0087 0.00449" quat="1 0 0 0"/>
              <joint name="joint5" type="hinge" axis="0 0 1" range="-2.96706 2.96706"/>
              <geom type="capsule" fromto="0 0 0 0 0 0.2155" size="0.06"/>
              <body name="link6" pos="0 0 0.2155" quat="0.7071067811865476 0.7071067811865476 0 0">
                <inertial pos="0 0.0006 0.0004" mass="1.8" diaginertia="0.0049 0.0047 0.0036" quat="1 0 0 0"/>
                <joint name="joint6" type="hinge" axis="0 0 1" range="-2.09440 2.09440"/>
                <geom type="capsule" fromto="0 0 0 0 0.081 0" size="0.06"/>
                <body name="link7" pos="0 0.081 0" quat="0 0 0.7071067811865476 0.7071067811865476">
                  <inertial pos="0 0 0.02" mass="1.2" diaginertia="0.001 0.001 0.001" quat="1 0 0 0"/>
                  <joint name="joint7" type="hinge" axis="0 0 1" range="-3.05433 3.05433"/>
                  <geom type="cylinder" fromto="0 0 0.015 0 0 0.045" size="0.045" rgba="0.3 0.3 0.3 1"/>
                  <geom name="tool" type="cylinder" fromto="0 0 0.045 0 0 0.085" size="0.01" rgba="0.6 0.6 0.6 1"/>
                  <geom name="tool_tip" type="sphere" pos="0 0 0.085" size="0.01" contype="1" conaffinity="1" condim="3" rgba="0.8 0.1 0.1 1"/>
                  <site name="ee" pos="0 0 0.095"/>
                  <site name="flange" pos="0 0 0.045"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="joint1" joint="joint1" ctrlrange="-320 320"/>
    <motor name="joint2" joint="joint2" ctrlrange="-320 320"/>
    <motor name="joint3" joint="joint3" ctrlrange="-176 176"/>
    <motor name="joint4" joint="joint4" ctrlrange="-176 176"/>
    <motor name="joint5" joint="joint5" ctrlrange="-110 110"/>
    <motor name="joint6" joint="joint6" ctrlrange="-40 40"/>
    <motor name="joint7" joint="joint7" ctrlrange="-40 40"/>
  </actuator>
</mujoco>
