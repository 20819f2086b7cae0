<!--
  KUKA LWR 4+ for ghc_gym, written for this project with primitive geometry.

  Kinematics (straight-up zero pose; public facts): J2 sits 0.3105 m above the base plate,
  J4 0.40 m above J2, J6 0.39 m above J4, the flange 0.078 m above J6. Axes: J1 +z, J2 -y,
  J3 +z, J4 +y, J5 +z, J6 -y, J7 +z. J1's frame is placed 0.2 m below J2, J3 0.2 m above J2 and
  J5 0.2 m above J4 (where the published link frames sit); J7's frame coincides with J6's.

  Inertials (published CAD values, link frame at each joint, COM in the link frame, inertia about
  the COM, fullinertia = Ixx Iyy Izz Ixy Ixz Iyz):
    link 1: mass 2.303, COM (0, 0.0233, 0.118). The published inertia is ~10x that of link 3
            (a typo); link 3's tensor is used, mirrored in y (Iyz sign flipped) like the COM.
    link 2: 2.303, (0, -0.0327, 0.0737), 0.0142 0.0141 0.00425, Iyz 0.00228
    link 3: 2.303, (0, -0.0233, 0.118),  0.0156 0.0153 0.00441, Iyz -0.00319
    link 4: 2.303, (0, 0.0327, 0.0737),  0.0142 0.0141 0.00425, Iyz -0.00228
    link 5: 1.601, (0, 0.0208, 0.0862),  0.0088 0.0081 0.0036,  Iyz 0.0026
    link 6: 1.493, (0, -0.0045, -0.003). Derived (published values implausible): solid cylinder
            of radius 0.06 m and height 0.12 m along z: Ixx = Iyy = m (3 r^2 + h^2) / 12
            = 3.135e-3, Izz = m r^2 / 2 = 2.687e-3.
    link 7: 0.109, COM 0.0158 m below the flange (the published link-7 frame is at the flange),
            i.e. z = 0.078 - 0.0158 = 0.0622 above J7's frame here. Derived: solid cylinder of
            radius 0.04 m and height 0.03 m: Ixx = Iyy = 5.178e-5, Izz = 8.720e-5.
  The base (1.21 kg) is fixed and merged into the world. A massless tool (0.05 m) is mounted on
  the flange; site "ee" is its tip, the only geom that makes contact ("tool_tip").

  Limits (datasheet): position +-170/120/170/120/170/120/170 deg, velocity
  110/110/128/128/204/184/184 deg/s (kept in ghc_gym.robots), torque
  176/176/100/100/100/38/38 N m (actuator ctrlrange). No joint friction, damping or armature.
-->
<mujoco model="kuka_lwr4">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="Euler"/>
  <default>
    <joint limited="true" damping="0" armature="0" frictionloss="0"/>
    <geom contype="0" conaffinity="0" rgba="0.96 0.45 0.05 1"/>
    <motor ctrllimited="true" gear="1"/>
    <site size="0.01" rgba="0.1 0.8 0.1 1"/>
  </default>
  <worldbody>
    <geom name="base_plate" type="cylinder" pos="0 0 0.05" size="0.07 0.05" rgba="0.3 0.3 0.3 1"/>
    <body name="link1" pos="0 0 0.1105">
      <inertial pos="0 0.0233 0.118" mass="2.303" fullinertia="0.0156 0.0153 0.00441 0 0 0.00319"/>
      <joint name="joint1" type="hinge" axis="0 0 1" range="-2.96706 2.96706"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.06"/>
      <body name="link2" pos="0 0 0.2">
        <inertial pos="0 -0.0327 0.0737" mass="2.303" fullinertia="0.0142 0.0141 0.00425 0 0 0.00228"/>
        <joint name="joint2" type="hinge" axis="0 -1 0" range="-2.09440 2.09440"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.06"/>
        <body name="link3" pos="0 0 0.2">
          <inertial pos="0 -0.0233 0.118" mass="2.303" fullinertia="0.0156 0.0153 0.00441 0 0 -0.00319"/>
          <joint name="joint3" type="hinge" axis="0 0 1" range="-2.96706 2.96706"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.06"/>
          <body name="link4" pos="0 0 0.2">
            <inertial pos="0 0.0327 0.0737" mass="2.303" fullinertia="0.0142 0.0141 0.00425 0 0 -0.00228"/>
            <joint name="joint4" type="hinge" axis="0 1 0" range="-2.09440 2.09440"/>
            <site name="elbow" pos="0 0 0"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.055"/>
            <body name="link5" pos="0 0 0.2">
              <inertial pos="0 0.0208 0.0862" mass="1.601" fullinertia="0.0088 0.0081 0.0036 0 0 0.0026"/>
              <joint name="joint5" type="hinge" axis="0 0 1" range="-2.96706 2.96706"/>
              <geom type="capsule" fromto="0 0 0 0 0 0.19" size="0.05"/>
              <body name="link6" pos="0 0 0.19">
                <inertial pos="0 -0.0045 -0.003" mass="1.493" fullinertia="0.003135 0.003135 0.002687 0 0 0"/>
                <joint name="joint6" type="hinge" axis="0 -1 0" range="-2.09440 2.09440"/>
                <geom type="sphere" size="0.06"/>
                <body name="link7" pos="0 0 0">
                  <inertial pos="0 0 0.0622" mass="0.109" fullinertia="5.178e-5 5.178e-5 8.720e-5 0 0 0"/>
                  <joint name="joint7" type="hinge" axis="0 0 1" range="-2.96706 2.96706"/>
                  <geom type="cylinder" fromto="0 0 0.05 0 0 0.078" size="0.04" rgba="0.3 0.3 0.3 1"/>
                  <geom name="tool" type="cylinder" fromto="0 0 0.078 0 0 0.118" size="0.01" rgba="0.6 0.6 0.6 1"/>
                  <geom name="tool_tip" type="sphere" pos="0 0 0.118" size="0.01" contype="1" conaffinity="1" condim="3" rgba="0.8 0.1 0.1 1"/>
                  <site name="ee" pos="0 0 0.128"/>
                  <site name="flange" pos="0 0 0.078"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="joint1" joint="joint1" ctrlrange="-176 176"/>
    <motor name="joint2" joint="joint2" ctrlrange="-176 176"/>
    <motor name="joint3" joint="joint3" ctrlrange="-100 100"/>
    <motor name="joint4" joint="joint4" ctrlrange="-100 100"/>
    <motor name="joint5" joint="joint5" ctrlrange="-100 100"/>
    <motor name="joint6" joint="joint6" ctrlrange="-38 38"/>
    <motor name="joint7" joint="joint7" ctrlrange="-38 38"/>
  </actuator>
</mujoco>
