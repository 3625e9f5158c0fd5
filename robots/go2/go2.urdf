<?xml version="1.0"?>
<!--
  Unitree Go2, as gait models it.

  Written for gait from the figures Unitree publishes for the Go2 (masses, centres of mass,
  inertias, joint placements and limits, collision primitives of its description package,
  BSD-3-Clause, (c) Unitree Robotics). It describes the same robot as the URDF Genesis ships
  and the seed trained on; tests/go2_builtin.rs checks that both load to the same model.

  Total mass 15.019 kg: base 6.921; per leg hip 0.678, thigh 1.152, calf 0.154, foot 0.04.
  Joints per leg: hip (abduction, x), thigh (y), calf (knee, y). Thigh and calf 0.213 m.
  Calf torque 35.55 N m as in this description (Unitree's newer figure is 45.43 N m).
  Visuals are primitive shapes: gait does not ship Unitree's meshes.
-->
<robot name="go2">
  <material name="body"><color rgba="0.20 0.21 0.23 1"/></material>
  <material name="joint"><color rgba="0.65 0.66 0.68 1"/></material>
  <material name="limb"><color rgba="0.35 0.36 0.39 1"/></material>
  <material name="foot"><color rgba="0.08 0.08 0.08 1"/></material>

  <!-- Trunk -->
  <link name="base">
    <inertial>
      <origin xyz="0.021112 0 -0.005366"/>
      <mass value="6.921"/>
      <inertia ixx="0.02448" ixy="0.00012166" ixz="0.0014849" iyy="0.098077" iyz="-3.12e-05" izz="0.107"/>
    </inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.3762 0.0935 0.114"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.3762 0.0935 0.114"/></geometry><material name="body"/></visual>
  </link>

  <!-- Head: a cylinder over a sphere, welded to the trunk -->
  <link name="Head_upper">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="9.6e-06" ixy="0" ixz="0" iyy="9.6e-06" iyz="0" izz="9.6e-06"/>
    </inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.09"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.09"/></geometry><material name="body"/></visual>
  </link>
  <joint name="Head_upper_joint" type="fixed">
    <parent link="base"/> <child link="Head_upper"/>
    <origin xyz="0.285 0 0.01" rpy="0 0 0"/>
  </joint>
  <link name="Head_lower">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="9.6e-06" ixy="0" ixz="0" iyy="9.6e-06" iyz="0" izz="9.6e-06"/>
    </inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.047"/></geometry></collision>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.047"/></geometry><material name="body"/></visual>
  </link>
  <joint name="Head_lower_joint" type="fixed">
    <parent link="Head_upper"/> <child link="Head_lower"/>
    <origin xyz="0.008 0 -0.07" rpy="0 0 0"/>
  </joint>

  <!-- Sensor frames (massless) -->
  <link name="imu"/>
  <joint name="imu_joint" type="fixed">
    <parent link="base"/> <child link="imu"/>
    <origin xyz="-0.02557 0 0.04232" rpy="0 0 0"/>
  </joint>
  <link name="radar"/>
  <joint name="radar_joint" type="fixed">
    <parent link="base"/> <child link="radar"/>
    <origin xyz="0.28945 0 -0.046825" rpy="0 2.8782 0"/>
  </joint>

  <!-- FL leg -->
  <link name="FL_hip">
    <inertial>
      <origin xyz="-0.0054 0.00194 -0.000105"/>
      <mass value="0.678"/>
      <inertia ixx="0.00048" ixy="-3.01e-06" ixz="1.11e-06" iyy="0.000884" iyz="-1.42e-06" izz="0.000596"/>
    </inertial>
    <collision><origin xyz="0 0.08 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></collision>
    <visual><origin xyz="0 0.08 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry><material name="joint"/></visual>
  </link>
  <joint name="FL_hip_joint" type="revolute">
    <parent link="base"/> <child link="FL_hip"/>
    <origin xyz="0.1934 0.0465 0"/> <axis xyz="1 0 0"/>
    <limit lower="-1.0472" upper="1.0472" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="FL_thigh">
    <inertial>
      <origin xyz="-0.00374 -0.0223 -0.0327"/>
      <mass value="1.152"/>
      <inertia ixx="0.00584" ixy="8.72e-05" ixz="-0.000289" iyy="0.0058" iyz="0.000808" izz="0.00103"/>
    </inertial>
    <collision><origin xyz="0 0 -0.1065" rpy="0 1.5707963267948966 0"/><geometry><box size="0.11 0.0245 0.034"/></geometry></collision>
    <visual><origin xyz="0 0 -0.1065" rpy="0 1.5707963267948966 0"/><geometry><box size="0.11 0.0245 0.034"/></geometry><material name="limb"/></visual>
  </link>
  <joint name="FL_thigh_joint" type="revolute">
    <parent link="FL_hip"/> <child link="FL_thigh"/>
    <origin xyz="0 0.0955 0"/> <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="3.4907" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="FL_calf">
    <inertial>
      <origin xyz="0.00548 -0.000975 -0.115"/>
      <mass value="0.154"/>
      <inertia ixx="0.00108" ixy="3.4e-07" ixz="1.72e-05" iyy="0.0011" iyz="8.28e-06" izz="3.29e-05"/>
    </inertial>
    <collision><origin xyz="0.008 0 -0.06" rpy="0 -0.21 0"/><geometry><cylinder radius="0.012" length="0.12"/></geometry></collision>
    <visual><origin xyz="0.008 0 -0.06" rpy="0 -0.21 0"/><geometry><cylinder radius="0.012" length="0.12"/></geometry><material name="limb"/></visual>
  </link>
  <joint name="FL_calf_joint" type="revolute">
    <parent link="FL_thigh"/> <child link="FL_calf"/>
    <origin xyz="0 0 -0.213"/> <axis xyz="0 1 0"/>
    <limit lower="-2.7227" upper="-0.83776" effort="35.55" velocity="20.07"/>
  </joint>
  <!-- lower shank: two collision cylinders welded to the calf -->
  <link name="FL_calflower">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.011" length="0.065"/></geometry></collision>
  </link>
  <joint name="FL_calflower_joint" type="fixed">
    <parent link="FL_calf"/> <child link="FL_calflower"/>
    <origin xyz="0.02 0 -0.148" rpy="0 0.05 0"/>
  </joint>
  <link name="FL_calflower1">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.0155" length="0.03"/></geometry></collision>
  </link>
  <joint name="FL_calflower1_joint" type="fixed">
    <parent link="FL_calflower"/> <child link="FL_calflower1"/>
    <origin xyz="-0.01 0 -0.04" rpy="0 0.48 0"/>
  </joint>
  <link name="FL_foot">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="9.6e-06" ixy="0" ixz="0" iyy="9.6e-06" iyz="0" izz="9.6e-06"/>
    </inertial>
    <collision><origin xyz="-0.002 0 0" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry></collision>
    <visual><origin xyz="-0.002 0 0" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry><material name="foot"/></visual>
  </link>
  <joint name="FL_foot_joint" type="fixed">
    <parent link="FL_calf"/> <child link="FL_foot"/>
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
  </joint>

  <!-- FR leg -->
  <link name="FR_hip">
    <inertial>
      <origin xyz="-0.0054 -0.00194 -0.000105"/>
      <mass value="0.678"/>
      <inertia ixx="0.00048" ixy="3.01e-06" ixz="1.11e-06" iyy="0.000884" iyz="1.42e-06" izz="0.000596"/>
    </inertial>
    <collision><origin xyz="0 -0.08 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></collision>
    <visual><origin xyz="0 -0.08 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry><material name="joint"/></visual>
  </link>
  <joint name="FR_hip_joint" type="revolute">
    <parent link="base"/> <child link="FR_hip"/>
    <origin xyz="0.1934 -0.0465 0"/> <axis xyz="1 0 0"/>
    <limit lower="-1.0472" upper="1.0472" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="FR_thigh">
    <inertial>
      <origin xyz="-0.00374 0.0223 -0.0327"/>
      <mass value="1.152"/>
      <inertia ixx="0.00584" ixy="-8.72e-05" ixz="-0.000289" iyy="0.0058" iyz="-0.000808" izz="0.00103"/>
    </inertial>
    <collision><origin xyz="0 0 -0.1065" rpy="0 1.5707963267948966 0"/><geometry><box size="0.11 0.0245 0.034"/></geometry></collision>
    <visual><origin xyz="0 0 -0.1065" rpy="0 1.5707963267948966 0"/><geometry><box size="0.11 0.0245 0.034"/></geometry><material name="limb"/></visual>
  </link>
  <joint name="FR_thigh_joint" type="revolute">
    <parent link="FR_hip"/> <child link="FR_thigh"/>
    <origin xyz="0 -0.0955 0"/> <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="3.4907" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="FR_calf">
    <inertial>
      <origin xyz="0.00548 0.000975 -0.115"/>
      <mass value="0.154"/>
      <inertia ixx="0.00108" ixy="-3.4e-07" ixz="1.72e-05" iyy="0.0011" iyz="-8.28e-06" izz="3.29e-05"/>
    </inertial>
    <collision><origin xyz="0.01 0 -0.06" rpy="0 -0.2 0"/><geometry><cylinder radius="0.013" length="0.12"/></geometry></collision>
    <visual><origin xyz="0.01 0 -0.06" rpy="0 -0.2 0"/><geometry><cylinder radius="0.013" length="0.12"/></geometry><material name="limb"/></visual>
  </link>
  <joint name="FR_calf_joint" type="revolute">
    <parent link="FR_thigh"/> <child link="FR_calf"/>
    <origin xyz="0 0 -0.213"/> <axis xyz="0 1 0"/>
    <limit lower="-2.7227" upper="-0.83776" effort="35.55" velocity="20.07"/>
  </joint>
  <!-- lower shank: two collision cylinders welded to the calf -->
  <link name="FR_calflower">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.011" length="0.065"/></geometry></collision>
  </link>
  <joint name="FR_calflower_joint" type="fixed">
    <parent link="FR_calf"/> <child link="FR_calflower"/>
    <origin xyz="0.02 0 -0.148" rpy="0 0.05 0"/>
  </joint>
  <link name="FR_calflower1">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.0155" length="0.03"/></geometry></collision>
  </link>
  <joint name="FR_calflower1_joint" type="fixed">
    <parent link="FR_calflower"/> <child link="FR_calflower1"/>
    <origin xyz="-0.01 0 -0.04" rpy="0 0.48 0"/>
  </joint>
  <link name="FR_foot">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="9.6e-06" ixy="0" ixz="0" iyy="9.6e-06" iyz="0" izz="9.6e-06"/>
    </inertial>
    <collision><origin xyz="-0.002 0 0" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry></collision>
    <visual><origin xyz="-0.002 0 0" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry><material name="foot"/></visual>
  </link>
  <joint name="FR_foot_joint" type="fixed">
    <parent link="FR_calf"/> <child link="FR_foot"/>
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
  </joint>

  <!-- RL leg -->
  <link name="RL_hip">
    <inertial>
      <origin xyz="0.0054 0.00194 -0.000105"/>
      <mass value="0.678"/>
      <inertia ixx="0.00048" ixy="3.01e-06" ixz="-1.11e-06" iyy="0.000884" iyz="-1.42e-06" izz="0.000596"/>
    </inertial>
    <collision><origin xyz="0 0.08 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></collision>
    <visual><origin xyz="0 0.08 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry><material name="joint"/></visual>
  </link>
  <joint name="RL_hip_joint" type="revolute">
    <parent link="base"/> <child link="RL_hip"/>
    <origin xyz="-0.1934 0.0465 0"/> <axis xyz="1 0 0"/>
    <limit lower="-1.0472" upper="1.0472" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="RL_thigh">
    <inertial>
      <origin xyz="-0.00374 -0.0223 -0.0327"/>
      <mass value="1.152"/>
      <inertia ixx="0.00584" ixy="8.72e-05" ixz="-0.000289" iyy="0.0058" iyz="0.000808" izz="0.00103"/>
    </inertial>
    <collision><origin xyz="0 0 -0.1065" rpy="0 1.5707963267948966 0"/><geometry><box size="0.11 0.0245 0.034"/></geometry></collision>
    <visual><origin xyz="0 0 -0.1065" rpy="0 1.5707963267948966 0"/><geometry><box size="0.11 0.0245 0.034"/></geometry><material name="limb"/></visual>
  </link>
  <joint name="RL_thigh_joint" type="revolute">
    <parent link="RL_hip"/> <child link="RL_thigh"/>
    <origin xyz="0 0.0955 0"/> <axis xyz="0 1 0"/>
    <limit lower="-0.5236" upper="4.5379" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="RL_calf">
    <inertial>
      <origin xyz="0.00548 -0.000975 -0.115"/>
      <mass value="0.154"/>
      <inertia ixx="0.00108" ixy="3.4e-07" ixz="1.72e-05" iyy="0.0011" iyz="8.28e-06" izz="3.29e-05"/>
    </inertial>
    <collision><origin xyz="0.01 0 -0.06" rpy="0 -0.2 0"/><geometry><cylinder radius="0.013" length="0.12"/></geometry></collision>
    <visual><origin xyz="0.01 0 -0.06" rpy="0 -0.2 0"/><geometry><cylinder radius="0.013" length="0.12"/></geometry><material name="limb"/></visual>
  </link>
  <joint name="RL_calf_joint" type="revolute">
    <parent link="RL_thigh"/> <child link="RL_calf"/>
    <origin xyz="0 0 -0.213"/> <axis xyz="0 1 0"/>
    <limit lower="-2.7227" upper="-0.83776" effort="35.55" velocity="20.07"/>
  </joint>
  <!-- lower shank: two collision cylinders welded to the calf -->
  <link name="RL_calflower">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.011" length="0.065"/></geometry></collision>
  </link>
  <joint name="RL_calflower_joint" type="fixed">
    <parent link="RL_calf"/> <child link="RL_calflower"/>
    <origin xyz="0.02 0 -0.148" rpy="0 0.05 0"/>
  </joint>
  <link name="RL_calflower1">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.0155" length="0.03"/></geometry></collision>
  </link>
  <joint name="RL_calflower1_joint" type="fixed">
    <parent link="RL_calflower"/> <child link="RL_calflower1"/>
    <origin xyz="-0.01 0 -0.04" rpy="0 0.48 0"/>
  </joint>
  <link name="RL_foot">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="9.6e-06" ixy="0" ixz="0" iyy="9.6e-06" iyz="0" izz="9.6e-06"/>
    </inertial>
    <collision><origin xyz="-0.002 0 0" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry></collision>
    <visual><origin xyz="-0.002 0 0" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry><material name="foot"/></visual>
  </link>
  <joint name="RL_foot_joint" type="fixed">
    <parent link="RL_calf"/> <child link="RL_foot"/>
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
  </joint>

  <!-- RR leg -->
  <link name="RR_hip">
    <inertial>
      <origin xyz="0.0054 -0.00194 -0.000105"/>
      <mass value="0.678"/>
      <inertia ixx="0.00048" ixy="-3.01e-06" ixz="-1.11e-06" iyy="0.000884" iyz="1.42e-06" izz="0.000596"/>
    </inertial>
    <collision><origin xyz="0 -0.08 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry></collision>
    <visual><origin xyz="0 -0.08 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.046" length="0.04"/></geometry><material name="joint"/></visual>
  </link>
  <joint name="RR_hip_joint" type="revolute">
    <parent link="base"/> <child link="RR_hip"/>
    <origin xyz="-0.1934 -0.0465 0"/> <axis xyz="1 0 0"/>
    <limit lower="-1.0472" upper="1.0472" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="RR_thigh">
    <inertial>
      <origin xyz="-0.00374 0.0223 -0.0327"/>
      <mass value="1.152"/>
      <inertia ixx="0.00584" ixy="-8.72e-05" ixz="-0.000289" iyy="0.0058" iyz="-0.000808" izz="0.00103"/>
    </inertial>
    <collision><origin xyz="0 0 -0.1065" rpy="0 1.5707963267948966 0"/><geometry><box size="0.11 0.0245 0.034"/></geometry></collision>
    <visual><origin xyz="0 0 -0.1065" rpy="0 1.5707963267948966 0"/><geometry><box size="0.11 0.0245 0.034"/></geometry><material name="limb"/></visual>
  </link>
  <joint name="RR_thigh_joint" type="revolute">
    <parent link="RR_hip"/> <child link="RR_thigh"/>
    <origin xyz="0 -0.0955 0"/> <axis xyz="0 1 0"/>
    <limit lower="-0.5236" upper="4.5379" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="RR_calf">
    <inertial>
      <origin xyz="0.00548 0.000975 -0.115"/>
      <mass value="0.154"/>
      <inertia ixx="0.00108" ixy="-3.4e-07" ixz="1.72e-05" iyy="0.0011" iyz="-8.28e-06" izz="3.29e-05"/>
    </inertial>
    <collision><origin xyz="0.01 0 -0.06" rpy="0 -0.2 0"/><geometry><cylinder radius="0.013" length="0.12"/></geometry></collision>
    <visual><origin xyz="0.01 0 -0.06" rpy="0 -0.2 0"/><geometry><cylinder radius="0.013" length="0.12"/></geometry><material name="limb"/></visual>
  </link>
  <joint name="RR_calf_joint" type="revolute">
    <parent link="RR_thigh"/> <child link="RR_calf"/>
    <origin xyz="0 0 -0.213"/> <axis xyz="0 1 0"/>
    <limit lower="-2.7227" upper="-0.83776" effort="35.55" velocity="20.07"/>
  </joint>
  <!-- lower shank: two collision cylinders welded to the calf -->
  <link name="RR_calflower">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.011" length="0.065"/></geometry></collision>
  </link>
  <joint name="RR_calflower_joint" type="fixed">
    <parent link="RR_calf"/> <child link="RR_calflower"/>
    <origin xyz="0.02 0 -0.148" rpy="0 0.05 0"/>
  </joint>
  <link name="RR_calflower1">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.0155" length="0.03"/></geometry></collision>
  </link>
  <joint name="RR_calflower1_joint" type="fixed">
    <parent link="RR_calflower"/> <child link="RR_calflower1"/>
    <origin xyz="-0.01 0 -0.04" rpy="0 0.48 0"/>
  </joint>
  <link name="RR_foot">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="9.6e-06" ixy="0" ixz="0" iyy="9.6e-06" iyz="0" izz="9.6e-06"/>
    </inertial>
    <collision><origin xyz="-0.002 0 0" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry></collision>
    <visual><origin xyz="-0.002 0 0" rpy="0 0 0"/><geometry><sphere radius="0.022"/></geometry><material name="foot"/></visual>
  </link>
  <joint name="RR_foot_joint" type="fixed">
    <parent link="RR_calf"/> <child link="RR_foot"/>
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
  </joint>
</robot>
