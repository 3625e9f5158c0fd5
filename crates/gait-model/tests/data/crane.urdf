<?xml version="1.0"?>
<!-- A test robot unlike the Go2: bolted to the world, a prismatic rail, a continuous turret,
     a branched arm, inertial frames rotated away from the link axes, fixed links with
     rotations in the middle of the chain, meshes found through package://.
     Joint names are chosen so that name order differs from file order. -->
<robot name="crane">
  <material name="steel"><color rgba="0.6 0.6 0.65 1"/></material>
  <link name="world"/>
  <link name="rail">
    <inertial><origin xyz="0.5 0 0.05" rpy="0 0 0"/><mass value="20"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="2.0" iyz="0" izz="2.0"/></inertial>
    <collision><geometry><box size="1.0 0.2 0.1"/></geometry></collision>
  </link>
  <joint name="z_anchor" type="fixed"><parent link="world"/><child link="rail"/>
    <origin xyz="0 0 0.3" rpy="0 0 0.2"/></joint>
  <link name="carriage">
    <inertial><origin xyz="0.01 -0.02 0.03" rpy="0.3 -0.2 0.1"/><mass value="3.5"/>
      <inertia ixx="0.03" ixy="0.001" ixz="-0.002" iyy="0.04" iyz="0.0005" izz="0.05"/></inertial>
    <collision><origin xyz="0 0 0.05"/><geometry><capsule radius="0.05" length="0.1"/></geometry></collision>
    <collision><geometry><mesh filename="package://crane_description/meshes/carriage.stl"/></geometry></collision>
    <visual><geometry><mesh filename="package://crane_description/meshes/carriage.stl" scale="0.001 0.001 0.001"/></geometry>
      <material name="steel"/></visual>
  </link>
  <joint name="m_slide" type="prismatic"><parent link="rail"/><child link="carriage"/>
    <origin xyz="0.1 0 0.1" rpy="0 0 0"/><axis xyz="2 0 0"/>
    <limit lower="0" upper="0.9" effort="200" velocity="1.5"/><dynamics damping="3.0" friction="0.5"/></joint>
  <link name="turret">
    <inertial><origin xyz="0 0 0.1" rpy="0 0.4 0"/><mass value="2.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.06" length="0.2"/></geometry></collision>
  </link>
  <joint name="k_spin" type="continuous"><parent link="carriage"/><child link="turret"/>
    <origin xyz="0 0 0.1" rpy="0.05 0 0"/><axis xyz="0 0 1"/></joint>
  <!-- a fixed bracket with a rotation between two moving joints -->
  <link name="bracket">
    <inertial><origin xyz="0.02 0 0"/><mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial>
    <collision><origin xyz="0.02 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.02" length="0.05"/></geometry></collision>
  </link>
  <joint name="a_bracket" type="fixed"><parent link="turret"/><child link="bracket"/>
    <origin xyz="0 0 0.2" rpy="0.1 -0.3 0.7"/></joint>
  <link name="boom">
    <inertial><origin xyz="0.4 0 0" rpy="0 0 0"/><mass value="4.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.25" iyz="0" izz="0.25"/></inertial>
    <collision><origin xyz="0.4 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.04" length="0.8"/></geometry></collision>
  </link>
  <joint name="c_luff" type="revolute"><parent link="bracket"/><child link="boom"/>
    <origin xyz="0.05 0 0"/><axis xyz="0 1 1"/>
    <limit lower="-1.2" upper="0.8" effort="150" velocity="2"/></joint>
  <link name="jib">
    <inertial><origin xyz="0.2 0.01 0"/><mass value="1.2"/>
      <inertia ixx="0.002" ixy="0.0001" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <collision><origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.025" length="0.4"/></geometry></collision>
  </link>
  <joint name="d_fold" type="revolute"><parent link="boom"/><child link="jib"/>
    <origin xyz="0.8 0 0" rpy="0 0.2 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="80" velocity="3"/></joint>
  <link name="hook"><inertial><mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/></inertial>
    <collision><geometry><sphere radius="0.03"/></geometry></collision></link>
  <joint name="e_hook" type="fixed"><parent link="jib"/><child link="hook"/>
    <origin xyz="0.4 0 -0.05" rpy="0 0 0"/></joint>
  <!-- a counterweight arm on the turret: a branch whose name sorts before the bracket's -->
  <link name="counter">
    <inertial><origin xyz="-0.15 0 0"/><mass value="6.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>
    <collision><origin xyz="-0.15 0 0"/><geometry><box size="0.3 0.15 0.15"/></geometry></collision>
  </link>
  <joint name="B_counter" type="prismatic"><parent link="turret"/><child link="counter"/>
    <origin xyz="-0.05 0 0.15"/><axis xyz="-1 0 0"/>
    <limit lower="-0.1" upper="0.3" effort="50" velocity="0.5"/></joint>
</robot>
