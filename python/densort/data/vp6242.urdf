<?xml version="1.0"?>
<!--
  Denso VP6242 — geometry and ESTIMATED inertial parameters (densort; docs/model.md).

  Geometry: all frames parallel to the base at q = 0 (arm straight up), as in the
  public community VP6242 descriptions and Denso's published 280/210/210/75/70 mm.
  Joint angles are the RC7M's native joint angles.

  INERTIAL PARAMETERS ARE ESTIMATES: no manufacturer data is public. Each link is a
  solid cylinder along its z axis, Izz = m r^2/2, Ixx = Iyy = m (3 r^2 + h^2)/12,
  with the masses, centres of mass, radii r and lengths h of docs/model.md,
  "Estimated parameters" (about 13 kg with the 3.8 kg base, which is fixed and so
  carries no inertia here). Replace them with identified values by editing this file (no
  recompilation): every <inertial> is read at start-up.

  Limits here are informative; densort takes limits from vp6242_drive.yaml.
-->
<robot name="vp6242">
  <!-- the base is fixed: its inertia (about 3.8 kg) plays no part in the joint
       torques, and KDL cannot hold one on its root link (kdl_parser warns) -->
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.155" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.792527" upper="2.792527" effort="100" velocity="4"/>
  </joint>
  <link name="link1">
    <!-- estimate: cylinder m=3.0 kg, r=0.06 m, h=0.125 m -->
    <inertial><origin xyz="0 0 0.07" rpy="0 0 0"/><mass value="3.0"/>
      <inertia ixx="0.00660625" iyy="0.00660625" izz="0.0054" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.125" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.094395" upper="2.094395" effort="100" velocity="4"/>
  </joint>
  <link name="link2">
    <!-- estimate: cylinder m=2.5 kg, r=0.045 m, h=0.21 m -->
    <inertial><origin xyz="0 0 0.105" rpy="0 0 0"/><mass value="2.5"/>
      <inertia ixx="0.010453125" iyy="0.010453125" izz="0.00253125" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.21" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.349066" upper="2.792527" effort="100" velocity="4"/>
  </joint>
  <link name="link3">
    <!-- estimate: cylinder m=1.8 kg, r=0.045 m, h=0.1 m -->
    <inertial><origin xyz="-0.04 0 0.03" rpy="0 0 0"/><mass value="1.8"/>
      <inertia ixx="0.00241125" iyy="0.00241125" izz="0.0018225" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="-0.075 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.792527" upper="2.792527" effort="100" velocity="4"/>
  </joint>
  <link name="link4">
    <!-- estimate: cylinder m=1.2 kg, r=0.035 m, h=0.21 m -->
    <inertial><origin xyz="0 0 0.12" rpy="0 0 0"/><mass value="1.2"/>
      <inertia ixx="0.0047775" iyy="0.0047775" izz="0.000735" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0 0.21" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.094395" upper="2.094395" effort="100" velocity="4"/>
  </joint>
  <link name="link5">
    <!-- estimate: cylinder m=0.6 kg, r=0.03 m, h=0.07 m -->
    <inertial><origin xyz="0 0 0.03" rpy="0 0 0"/><mass value="0.6"/>
      <inertia ixx="0.00038" iyy="0.00038" izz="0.00027" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" effort="100" velocity="4"/>
  </joint>
  <link name="link6">
    <!-- estimate: cylinder m=0.1 kg, r=0.02 m, h=0.02 m -->
    <inertial><origin xyz="0 0 0.01" rpy="0 0 0"/><mass value="0.1"/>
      <inertia ixx="1.33333333e-05" iyy="1.33333333e-05" izz="2e-05" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="flange_joint" type="fixed">
    <parent link="link6"/><child link="flange"/><origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="flange"/>
</robot>
