<?xml version="1.0"?>
<!-- A fixed-base six-axis arm in the style of an industrial manipulator: shoulder offsets,
     joint frames rotated by rpy (as xacro-generated arms are), inertial frames rotated too. -->
<robot name="arm6">
  <link name="world"/>
  <link name="base_link">
    <inertial><origin xyz="0 0 0.05"/><mass value="4.0"/>
      <inertia ixx="0.0061" ixy="0" ixz="0" iyy="0.0061" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.08" length="0.1"/></geometry></collision>
  </link>
  <joint name="world_joint" type="fixed"><parent link="world"/><child link="base_link"/>
    <origin xyz="0.1 -0.2 0.8" rpy="0 0 0.5"/></joint>
  <link name="shoulder_link">
    <inertial><origin xyz="0 0.01 0.0"/><mass value="3.7"/>
      <inertia ixx="0.0103" ixy="0" ixz="0" iyy="0.0103" iyz="0" izz="0.0067"/></inertial>
  </link>
  <joint name="shoulder_pan_joint" type="revolute"><parent link="base_link"/><child link="shoulder_link"/>
    <origin xyz="0 0 0.089" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.28" upper="6.28" effort="150" velocity="3.15"/></joint>
  <link name="upper_arm_link">
    <inertial><origin xyz="0 0 0.28" rpy="0 0.1 0"/><mass value="8.39"/>
      <inertia ixx="0.2269" ixy="0.001" ixz="0" iyy="0.2269" iyz="0" izz="0.0151"/></inertial>
  </link>
  <joint name="shoulder_lift_joint" type="revolute"><parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0.136 0" rpy="0 1.5707963267948966 0"/><axis xyz="0 1 0"/>
    <limit lower="-6.28" upper="6.28" effort="150" velocity="3.15"/></joint>
  <link name="forearm_link">
    <inertial><origin xyz="0 0 0.25"/><mass value="2.275"/>
      <inertia ixx="0.0312" ixy="0" ixz="0.0005" iyy="0.0312" iyz="0" izz="0.004"/></inertial>
  </link>
  <joint name="elbow_joint" type="revolute"><parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="0 -0.1197 0.425" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14" effort="150" velocity="3.15"/></joint>
  <link name="wrist_1_link">
    <inertial><origin xyz="0 0.093 0"/><mass value="1.219"/>
      <inertia ixx="0.0022" ixy="0" ixz="0" iyy="0.0022" iyz="0" izz="0.0021"/></inertial>
  </link>
  <joint name="wrist_1_joint" type="revolute"><parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="0 0 0.39225" rpy="0 1.5707963267948966 0"/><axis xyz="0 1 0"/>
    <limit lower="-6.28" upper="6.28" effort="28" velocity="3.2"/></joint>
  <link name="wrist_2_link">
    <inertial><origin xyz="0 0 0.095" rpy="0.2 0 0"/><mass value="1.219"/>
      <inertia ixx="0.0022" ixy="0" ixz="0" iyy="0.0022" iyz="0" izz="0.0021"/></inertial>
  </link>
  <joint name="wrist_2_joint" type="revolute"><parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 0.093 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.28" upper="6.28" effort="28" velocity="3.2"/></joint>
  <link name="wrist_3_link">
    <inertial><origin xyz="0 0.065 0"/><mass value="0.1879"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.00013"/></inertial>
  </link>
  <joint name="wrist_3_joint" type="revolute"><parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0 0.09465" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-6.28" upper="6.28" effort="28" velocity="3.2"/></joint>
  <link name="tool0"><inertial><origin xyz="0 0 0.02"/><mass value="0.5"/>
    <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0002"/></inertial></link>
  <joint name="tool_fixed" type="fixed"><parent link="wrist_3_link"/><child link="tool0"/>
    <origin xyz="0 0.0823 0" rpy="-1.5707963267948966 0 0"/></joint>
</robot>
